"""The sweep file of `iwp sweep`: which config to start from, what to vary and how, the verdicts.

A sweep file is TOML (configs/sweeps/robustness.toml is the worked study):

    [sweep]
    base = "../paper.toml"          # the config every run starts from, relative to this file
    controllers = ["pid", "model_based", "rac", "nnc"]   # each sample runs on each (paired)
    runs = 1000                     # samples (--runs overrides); rows = runs x controllers
    seed = 2016                     # the whole design follows from it
    sampling = "sobol"              # or "random", "latin-hypercube" (simulation.sweep_design)
    precision = "f64"               # the controllers' precision
    chunk = 50                      # samples per task (a Dask task, a part file)

    [verdict]                       # on the outcomes of one run (e1 over 5 <= t <= 10 s)
    tracked_e1_rms = 0.02           # rad: e1 RMS at most this -> tracked
    lost_e1_rms = 0.1               # rad: above -> lost; so is a fault or a non-finite signal
    lost_e1_max = 1.5708            # rad: max |e1| above -> lost
    wheel_speed_limit = 500.0       # rad/s: a peak |q2'| above -> lost (optional: no limit)

    [inputs.plant]                  # theta of the simulated plant
    theta = { uniform = [-0.2, 0.2], relative = true }   # theta1..theta5, each drawn alone
    [inputs.model]                  # theta1..theta4 the model-based controller is given
    theta3 = { normal = [0.0, 0.1], clip = [-0.3, 0.3], relative = true }
    [inputs.encoder]
    pendulum_phase = { uniform = [0.0, 1.0] }
    [inputs.nnc]
    v_seed = { integers = [0, 1000000] }
    [inputs.timing]                 # in periods T (docs/sweep.md): delay + 2 jitter <= 1
    delay = { uniform = [0.0, 1.0] }     # computation delay: tau applied delay T after its sample
    jitter = { value = 0.0 }             # sampling jitter: each sample up to jitter T early or late
    # and in [inputs.encoder]: pendulum_noise, wheel_noise (Gaussian reading error, std in counts)

A run with encoder noise or jitter draws them from its own seed, a function of the sweep's seed
and the run's index only (simulation.sweep.run_seed): the same rows for any --workers.

An input is one of INPUTS (its group and name); its distribution is exactly one of
`uniform = [low, high]`, `normal = [mean, std]` (with optional `clip = [low, high]`: a normal
truncated to it), `integers = [low, high]` (inclusive) or `value = x` (fixed); `relative = true`
applies the draw x as nominal * (1 + x), the nominal being the base config's value. Inputs not
given keep the base config's value. Every draw must stay inside the input's domain (theta1 > 0,
phases in [0, 1), ...): checked when the file is loaded, for a normal distribution through its
clip. The models are pydantic; every problem is reported as `FILE: key: message`.
"""
from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from codegen import config as config_module, sim_abi

from . import experiment

# what one run of a sweep measures (e1 over the window of codegen/run_protocol.py) and the verdicts
# [verdict] grades it with: the columns of the table (simulation/sweep.py) and of the report
# (simulation/sweep_report.py), declared here so that neither imports the other for them
OUTCOMES = ("e1_rms", "e1_max", "tau_rms", "saturated_fraction", "wheel_speed_peak", "faults", "finite")
VERDICTS = ("tracked", "degraded", "lost")


class SweepError(ValueError):
    """A sweep file that cannot be used; one line per problem."""

    def __init__(self, problems):
        self.problems = tuple([problems] if isinstance(problems, str) else problems)
        super().__init__("\n".join(self.problems))


@dataclass(frozen=True)
class Input:
    """One quantity a sweep can vary."""
    group: str
    name: str
    doc: str
    low: float = -math.inf       # the domain: low < x (or <= when closed_low), x < high
    high: float = math.inf
    closed_low: bool = False
    integer: bool = False        # drawn values are rounded to integers (counts, seeds)
    relative_ok: bool = True     # the base config has a nominal value to scale
    ordered: bool = True         # False for a seed: its values have no order (no rank correlation)
    # where a run takes it: lib.run's option `option` or the params field `field` (of `controller`
    # only, when given), entry `index` of it when it is a vector (simulation.sweep.jobs)
    option: str | None = None
    field: str | None = None
    index: int | None = None
    controller: str | None = None

    @property
    def key(self):
        return f"{self.group}.{self.name}"

    @property
    def column(self):
        return f"{self.group}_{self.name}"

    def domain_text(self):
        lo = "" if self.low == -math.inf else f"{self.low:g} {'<=' if self.closed_low else '<'} "
        hi = "" if self.high == math.inf else f" < {self.high:g}"
        return f"{lo}{self.key}{hi}" if (lo or hi) else "any finite value"

    def contains(self, x):
        above = x >= self.low if self.closed_low else x > self.low
        return math.isfinite(x) and above and x < self.high


def _theta_inputs(group, count, doc, nonnegative, **where):
    out = []
    for i in range(1, count + 1):
        positive = not (nonnegative or i == 2)   # theta2 (friction phi4) may be 0
        out.append(Input(group, f"theta{i}", f"{doc} theta{i}", low=0.0, closed_low=not positive, index=i - 1,
                         **where))
    return out


INPUTS = {i.key: i for i in (
    *_theta_inputs("plant", 5, "the simulated plant's", nonnegative=False, option="theta"),
    *(Input("plant", f"coulomb{i + 1}", f"the simulated plant's {joint} Coulomb level (V; derive/friction.py)",
            low=0.0, closed_low=True, option="coulomb", index=i) for i, joint in enumerate(("pendulum", "wheel"))),
    *_theta_inputs("model", 4, "the model-based controller's model", nonnegative=True, field="theta",
                   controller="model_based"),
    *(Input("rac", f"theta_hat0_{i}", f"the RAC's theta_hat{i}(0)", field="theta_hat0", index=i - 1,
            controller="rac") for i in range(1, 5)),
    Input("encoder", "pendulum_counts", "pendulum encoder counts per revolution", low=1.0, closed_low=True,
          integer=True, option="pendulum_counts"),
    Input("encoder", "wheel_counts", "wheel encoder counts per revolution", low=1.0, closed_low=True, integer=True,
          option="wheel_counts"),
    Input("encoder", "pendulum_phase", "pendulum encoder count-edge offset (counts)", low=0.0, high=1.0,
          closed_low=True, relative_ok=False, option="encoder_phase", index=0),
    Input("encoder", "wheel_phase", "wheel encoder count-edge offset (counts)", low=0.0, high=1.0,
          closed_low=True, relative_ok=False, option="encoder_phase", index=1),
    *(Input("encoder", f"{joint}_noise", f"{joint} encoder noise: the standard deviation of a Gaussian error of "
            "each reading (counts; iwp_sim_options)", low=0.0, closed_low=True, relative_ok=False,
            option=f"{joint}_noise") for joint in ("pendulum", "wheel")),
    # the timing disturbances of iwp_sim_options (in periods T; DISTURBANCE_RULE binds the pair)
    Input("timing", "delay", "computation delay: tau_k reaches the plant delay T after sample k (periods)",
          low=0.0, high=math.nextafter(1.0, 2.0), closed_low=True, relative_ok=False, option="delay"),
    Input("timing", "jitter", "sampling jitter: each sample up to jitter T early or late, uniformly (periods)",
          low=0.0, high=0.5, closed_low=True, relative_ok=False, option="jitter"),
    Input("measurement", "velocity_cutoff_hz", "velocity low-pass cutoff (Hz), below 1/(2T)", low=0.0,
          field="velocity_cutoff_hz"),
    Input("actuator", "saturation", "output limit (V)", low=0.0, field="saturation"),
    Input("trajectory", "amplitude", "a of (69) (rad)", field="ref_amplitude"),
    Input("trajectory", "frequency", "omega of (69) (rad/s)", field="ref_frequency"),
    # the seed becomes V (5 x L) by the config's draw: simulation.sweep.jobs
    Input("nnc", "v_seed", "the seed of the NNC's V draw", low=0.0, closed_low=True, integer=True,
          relative_ok=False, ordered=False, field="v", controller="nnc"),
)}
# `theta = {...}` in [inputs.plant] / [inputs.model] / `theta_hat0` in [inputs.rac]: every entry
GROUP_SHORTHANDS = {("plant", "theta"): [f"theta{i}" for i in range(1, 6)],
                    ("model", "theta"): [f"theta{i}" for i in range(1, 5)],
                    ("rac", "theta_hat0"): [f"theta_hat0_{i}" for i in range(1, 5)]}



def model_plant_inputs(cfg):
    """(INPUTS, GROUP_SHORTHANDS) of a base config on a plant model other than the IWP
    (cfg.plant.model, derive/plants): its NTHETA theta (the simulated plant's, and the
    model-based controller's model), its channels' counts and phases, the measurement, actuator
    and trajectory entries the IWP's table has; its sweep runs on simulation/plant_sweep.py."""
    channels = config_module.channel_names(cfg.plant.model)
    n = len(cfg.plant.theta)
    items = (
        *_theta_inputs("plant", n, "the simulated plant's", nonnegative=False, option="theta"),
        *_theta_inputs("model", n, "the model-based controller's model", nonnegative=True, field="theta",
                       controller="model_based"),
        *(Input("encoder", f"{c}_counts", f"{c} encoder counts per revolution", low=1.0, closed_low=True,
                integer=True, option=f"{c}_counts") for c in channels),
        *(Input("encoder", f"{c}_phase", f"{c} encoder count-edge offset (counts)", low=0.0, high=1.0,
                closed_low=True, relative_ok=False, option="encoder_phase", index=i) for i, c in enumerate(channels)),
        *(i for i in INPUTS.values() if i.group in ("measurement", "actuator", "trajectory")),
    )
    shorthands = {("plant", "theta"): [f"theta{i}" for i in range(1, n + 1)],
                  ("model", "theta"): [f"theta{i}" for i in range(1, n + 1)]}
    return {i.key: i for i in items}, shorthands


def inputs_of(cfg):
    """(INPUTS, GROUP_SHORTHANDS) a sweep on the base config cfg may vary."""
    if getattr(cfg.plant, "model", "iwp") == "iwp":
        return INPUTS, GROUP_SHORTHANDS
    return model_plant_inputs(cfg)

def _optional(what):
    return Field(default=None, description=what)


class Distribution(BaseModel):
    """One input's distribution (exactly one of uniform, normal, integers, value)."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    uniform: tuple[float, float] | None = _optional("[low, high]")
    normal: tuple[float, float] | None = _optional("[mean, std]")
    integers: tuple[int, int] | None = _optional("[low, high], inclusive")
    value: float | None = None
    clip: tuple[float, float] | None = _optional("[low, high]: truncates a normal")
    relative: bool = False

    @model_validator(mode="after")
    def _one_kind(self):
        kinds = [k for k in ("uniform", "normal", "integers", "value") if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError(f"expected exactly one of uniform, normal, integers, value; got "
                             f"{', '.join(kinds) if kinds else 'none'}")
        if self.uniform is not None and not self.uniform[0] < self.uniform[1]:
            raise ValueError(f"uniform = [low, high] needs low < high, got {list(self.uniform)}")
        if self.integers is not None and not self.integers[0] <= self.integers[1]:
            raise ValueError(f"integers = [low, high] needs low <= high, got {list(self.integers)}")
        if self.normal is not None and not self.normal[1] > 0:
            raise ValueError(f"normal = [mean, std] needs std > 0, got {list(self.normal)}")
        if self.clip is not None:
            if self.normal is None:
                raise ValueError("clip applies to a normal distribution only")
            if not self.clip[0] < self.clip[1]:
                raise ValueError(f"clip = [low, high] needs low < high, got {list(self.clip)}")
        if self.relative and self.integers is not None:
            raise ValueError("relative = true does not apply to integers")
        for k in ("uniform", "normal", "clip"):
            v = getattr(self, k)
            if v is not None and not all(math.isfinite(x) for x in v):
                raise ValueError(f"{k}: expected finite numbers, got {list(v)}")
        if self.value is not None and not math.isfinite(self.value):
            raise ValueError(f"value: expected a finite number, got {self.value}")
        return self

    @property
    def kind(self):
        return next(k for k in ("uniform", "normal", "integers", "value") if getattr(self, k) is not None)

    def draw_range(self):
        """The smallest interval that holds every draw (before relative scaling)."""
        if self.uniform is not None:
            return self.uniform
        if self.integers is not None:
            return self.integers
        if self.value is not None:
            return (self.value, self.value)
        return self.clip if self.clip is not None else (-math.inf, math.inf)


class Verdict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    tracked_e1_rms: float = Field(0.02, gt=0, description="rad: e1 RMS at most this -> tracked")
    lost_e1_rms: float = Field(0.1, gt=0, description="rad: e1 RMS above this -> lost")
    lost_e1_max: float = Field(math.pi / 2, gt=0, description="rad: max |e1| above this -> lost")
    wheel_speed_limit: float | None = Field(None, gt=0, description="rad/s: a peak |q2'| above this -> lost "
                                                                   "(the wheel's motor cannot follow); None: no limit")

    @model_validator(mode="after")
    def _ordered(self):
        if not self.tracked_e1_rms < self.lost_e1_rms:
            raise ValueError(f"tracked_e1_rms = {self.tracked_e1_rms:g} must be below lost_e1_rms = "
                             f"{self.lost_e1_rms:g}")
        return self


class SweepSection(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    base: str = Field(description="the config every run starts from, relative to the sweep file")
    # None: every controller of the kit the sweep runs on (its manifest's list, Sweep.for_library)
    controllers: tuple[str, ...] | None = None
    runs: int = Field(100, ge=1)
    seed: int = Field(0, ge=0)
    sampling: Literal["sobol", "random", "latin-hypercube"] = "sobol"
    precision: Literal["f32", "f64"] = "f64"
    chunk: int = Field(50, ge=1, description="samples per task / part file")

    @model_validator(mode="after")
    def _distinct(self):
        if self.controllers is not None and (not self.controllers
                                             or len(set(self.controllers)) != len(self.controllers)):
            raise ValueError(f"controllers: expected distinct names of controllers, got {list(self.controllers)}")
        return self


class SweepFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    sweep: SweepSection
    verdict: Verdict = Verdict()
    inputs: dict[str, dict[str, Distribution]] = {}


@dataclass(frozen=True)
class Sweep:
    """A loaded sweep: the file's models, its base config and the expanded inputs (in file order)."""
    spec: SweepFile
    source: Path
    content_hash: str            # sha256 of the sweep file's bytes
    base: config_module.Config
    inputs: tuple                # ((Input, Distribution), ...)

    @property
    def settings(self):
        return self.spec.sweep

    def replace(self, **settings):
        """The same sweep with some [sweep] settings changed (runs, seed, chunk, sampling, ...), checked."""
        data = self.spec.model_dump()
        data["sweep"].update(settings)
        try:
            spec = SweepFile.model_validate(data)
        except ValidationError as error:
            raise SweepError(_pydantic_problems(error, str(self.source))) from None
        return Sweep(spec=spec, source=self.source, content_hash=self.content_hash, base=self.base,
                     inputs=self.inputs)

    def for_library(self, lib):
        """The sweep on `lib`'s kit: no controllers given means every controller of the kit (its
        manifest's, in its order); a name the kit does not have is a SweepError."""
        chosen = self.settings.controllers
        if chosen is None:
            return self.replace(controllers=tuple(lib.controllers))
        unknown = [c for c in chosen if c not in lib.controllers]
        if unknown:
            raise SweepError(f"{self.source}: sweep.controllers: expected names of the kit's controllers "
                             f"({', '.join(lib.controllers)}), got {', '.join(map(repr, unknown))}")
        return self

    @property
    def verdict(self):
        return self.spec.verdict

    def nominal(self, item: Input):
        """The base config's value of an input (None where there is none)."""
        cfg = self.base
        if item.group == "plant" and item.name.startswith("coulomb"):
            return float(cfg.plant.coulomb[int(item.name[7:]) - 1])
        if item.group in ("plant", "model"):
            return float(cfg.plant.theta[int(item.name[5:]) - 1])
        if item.group == "rac":
            return float(cfg.rac.theta_hat0[int(item.name.rsplit("_", 1)[1]) - 1])
        if item.group == "encoder":
            meas = cfg.measurement
            counts = getattr(meas, item.name.removesuffix("_counts") + "_counts_per_rev", None)
            return float(counts) if item.name.endswith("_counts") and counts is not None else None
        if item.key == "measurement.velocity_cutoff_hz":
            return float(cfg.measurement.velocity_cutoff_hz)
        if item.key == "actuator.saturation":
            return float(cfg.actuator.saturation)
        if item.group == "trajectory":
            return float(getattr(cfg.trajectory, item.name))
        return None


def _pydantic_problems(error: ValidationError, source):
    out = []
    for e in error.errors():
        loc = ".".join(str(p) for p in e["loc"])
        msg = e["msg"].removeprefix("Value error, ")
        found = "" if e["type"] in ("missing",) or isinstance(e.get("input"), dict) else f" (got {e.get('input')!r})"
        out.append(f"{source}: {loc}: {msg}{found}")
    return out


def _expand(spec: SweepFile, source, base=None):
    """(Input, Distribution) pairs in file order, shorthands expanded; unknown names are problems.
    base: the base config, whose plant decides the inputs (inputs_of; None: the IWP's)."""
    INPUTS, GROUP_SHORTHANDS = inputs_of(base) if base is not None else (globals()["INPUTS"],
                                                                          globals()["GROUP_SHORTHANDS"])
    pairs, problems, seen = [], [], set()
    for group, entries in spec.inputs.items():
        for name, dist in entries.items():
            names = GROUP_SHORTHANDS.get((group, name), [name])
            for n in names:
                key = f"{group}.{n}"
                if key not in INPUTS:
                    known = ", ".join(sorted({*INPUTS, *(f"{g}.{s}" for g, s in GROUP_SHORTHANDS)}))
                    problems.append(f"{source}: inputs.{group}.{name}: unknown input; known: {known}")
                    break
                if key in seen:
                    problems.append(f"{source}: inputs.{group}.{name}: {key} is given twice")
                    continue
                seen.add(key)
                pairs.append((INPUTS[key], dist))
    return pairs, problems


def _check_domains(sweep: Sweep, source):
    problems = []
    period = sweep.base.timing.period
    for item, dist in sweep.inputs:
        where = f"{source}: inputs.{item.key}"
        if dist.relative and not item.relative_ok:
            problems.append(f"{where}: relative = true needs a nominal value; {item.key} has none")
            continue
        lo, hi = dist.draw_range()
        if dist.relative:
            nominal = sweep.nominal(item)
            lo, hi = sorted((nominal * (1 + lo), nominal * (1 + hi)))
        if item.key == "measurement.velocity_cutoff_hz":
            item = Input(item.group, item.name, item.doc, low=0.0, high=0.5 / period)
        unbounded = item.low == -math.inf and item.high == math.inf
        # a uniform draw never reaches its high end, so [0, 1] is fine for a phase in [0, 1)
        top_ok = item.contains(hi) or (dist.uniform is not None and hi == item.high)
        if not unbounded and not (item.contains(lo) and top_ok):
            how = ("a normal distribution is unbounded: give clip = [low, high] inside it"
                   if dist.normal is not None and dist.clip is None else f"draws span [{lo:g}, {hi:g}]")
            problems.append(f"{where}: every draw must satisfy {item.domain_text()}; {how}")
    timing = {item.key: dist.draw_range()[1] for item, dist in sweep.inputs if item.group == "timing"}
    if timing and not timing.get("timing.delay", 0.0) + 2.0 * timing.get("timing.jitter", 0.0) <= 1.0:
        problems.append(f"{source}: inputs.timing: every draw must satisfy {sim_abi.DISTURBANCE_RULE}; the largest "
                        f"draws give delay {timing.get('timing.delay', 0.0):g}, jitter {timing.get('timing.jitter', 0.0):g}")
    return problems


def load_sweep(path, runs=None) -> Sweep:
    """Read and check a sweep file and its base config; `runs` overrides sweep.runs."""
    path = Path(path)
    source = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise SweepError(f"{source}: no such sweep file") from None
    except OSError as error:
        raise SweepError(f"{source}: cannot be read ({error.strerror})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise SweepError(f"{source}: not a valid TOML file: {error}") from None
    if "sweep" not in data:
        hint = " (it looks like an experiment config: give a sweep file naming it as [sweep] base)" \
            if "plant" in data else ""
        raise SweepError(f"{source}: sweep: expected a [sweep] table with base = \"<config file>\"{hint}")
    if runs is not None:
        data.setdefault("sweep", {})
        if isinstance(data["sweep"], dict):
            data["sweep"]["runs"] = runs
    try:
        spec = SweepFile.model_validate(data)
    except ValidationError as error:
        raise SweepError(_pydantic_problems(error, source)) from None
    base_path = (path.parent / spec.sweep.base)
    try:
        base = config_module.load_config(base_path)
    except config_module.ConfigError as error:
        raise SweepError([f"{source}: sweep.base = {spec.sweep.base!r}: the base config is not usable:",
                          *error.problems]) from None
    pairs, problems = _expand(spec, source, base)
    window = experiment.WINDOW
    if not base.timing.duration > window[0]:
        problems.append(f"{source}: sweep.base: the base config runs {base.timing.duration:g} s; the outcomes are "
                        f"taken over {window[0]:g} <= t <= {window[1]:g} s, so it must run longer than {window[0]:g} s")
    sweep = Sweep(spec=spec, source=path, content_hash=hashlib.sha256(raw).hexdigest(), base=base,
                  inputs=tuple(pairs))
    problems += _check_domains(sweep, source)
    if problems:
        raise SweepError(problems)
    return sweep
