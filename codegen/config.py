"""Experiment configuration: TOML files -> validated, frozen pydantic dataclasses.

A config file (configs/paper.toml is the paper's experiment of section 6) names a plant, the
reference trajectory (69), the initial state, the sampling, the gains of every controller and
the measurement chain. Each section is a frozen pydantic v2 dataclass whose fields are the
TOML keys; ``load_config`` validates every section, then the bounds between sections, and
reports *all* problems in one ``ConfigError``, one line each, in the form

    configs/x.toml: gains.kp: expected a positive gain in (0, 100000] V/rad, got -1.0

(an unknown key also gets a "did you mean" suggestion; the field types and the messages are
codegen/config_fields.py's). The valid ranges are not written here: they are
codegen/param_ranges.py's intervals and constraints, the same ones the generated check_params
enforces; every value that reaches C must also be an f32.

The plant is given in exactly one of four ways: a named set from configs/plants.toml (or the
file ``plants_file`` names), theta, phi, or the physical parameters of Table 1: that section is
codegen/config_plant.py's (re-exported here: Plant, plant_sets), reading the TOML file
codegen/config_toml.py's; this module holds the other sections, the bounds between them and
loading. Loading a config imports no SymPy and runs no solver.
"""
import dataclasses
import hashlib
from functools import lru_cache
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Annotated, Optional, Union

from pydantic import Field, PlainValidator
from pydantic.dataclasses import dataclass as model

from codegen import config_toml, param_ranges as ranges
from codegen import param_sources
from codegen.config_fields import (SECTION, Boolean, ConfigError, Number, Problems, String, Vector, did_you_mean,
                                   fail, scalar_check, validate, vector_check)
from codegen.config_plant import (DEFAULT_GRAVITY, IWP_C_PREFIX, IWP_CHANNELS, IWP_MODEL, PLANTS_FILE, Plant,
                                  Text, _read_plant, channel_names, plant_declaration, plant_sets)
from codegen.value_rules import Spec, describe, fmt, is_number

__all__ = [
    "ConfigError", "Config", "Meta", "Plant", "Trajectory", "Initial", "Timing", "Gains",
    "ModelBased", "RAC", "NNC", "Actuator", "Measurement",
    "load_config", "load_config_text", "plant_sets", "PLANTS_FILE", "DEFAULT_GRAVITY",
]

DURATION_TOLERANCE = 1e-9  # relative tolerance of "duration is an integer number of periods"


# ---------------------------------------------------------------------------------------------
# The field types of the sections
# ---------------------------------------------------------------------------------------------

_GAMMA = Spec("a positive number (Gamma must be positive definite)", "gamma")
_THETA_HAT = Spec("a number", "theta_hat0")


def _box_check(raw):
    """theta_hat_box: four [low, high] pairs with low < high."""
    expected = "a list of 4 pairs [low, high] (a box for theta_hat1..theta_hat4)"
    if not isinstance(raw, list) or len(raw) != 4:
        raise fail(expected)
    out = []
    for i, pair in enumerate(raw):
        label = f"box {i + 1} (theta_hat{i + 1})"
        if not isinstance(pair, list) or len(pair) != 2:
            raise fail(f"{label} to be a pair [low, high]", f"{label} = {describe(pair)}")
        for x in pair:
            problem = _THETA_HAT.problem(x)
            if problem is not None:
                raise fail(f"{label} to hold two of {problem}", f"{label} = {describe(pair)}")
        if not pair[0] < pair[1]:
            raise fail(f"{label} to have low < high", f"{label} = {describe(pair)}")
        out.append((float(pair[0]), float(pair[1])))
    return tuple(out)


_N_GAIN = Spec("a positive number (diagonal of N)", "n_gain")


def _n_gain_check(raw):
    expected = "a positive number or a list of L = nnc.neurons positive numbers (diagonal of N)"
    if isinstance(raw, list):
        if len(raw) > ranges.MAX_NEURONS:
            raise fail(f"a list of at most MAX_NEURONS = {ranges.MAX_NEURONS} entries", describe(raw))
        return vector_check([_N_GAIN] * len(raw), lambda i: f"entry {i + 1}",
                             f"a list of {len(raw)} numbers")(raw)
    if not is_number(raw):
        raise fail(expected)
    return scalar_check(_N_GAIN)(raw)


_COUNTS = "an integer number of counts per revolution"
_SPEED = "a speed (encoder steps above speed x period are faults)"


# What each key must be (the intervals are param_ranges').
Name = String("a non-empty string", bool)
SignArgument = String('"s" or "y" (the argument of sgn() in (22))', lambda s: s in ("s", "y"))
Flag = Boolean()
Amplitude = Number("an amplitude", "ref_amplitude")
Frequency = Number("a frequency", "ref_frequency")
Offset = Number("an offset", "ref_offset")
Angle = Number("an angle", "initial_angle")
Speed = Number("a speed", "initial_speed")
Period = Number("a sampling period", "period")
Duration = Number("a positive number of seconds", "duration")
Kp = Number("a positive gain", "kp")
Kd = Number("a positive gain", "kd")
Ki = Number("a non-negative gain", "ki")
Alpha = Number("a positive number", "alpha")
Delta = Number("a positive number", "delta")
GammaDiagonal = Vector([_GAMMA] * 4)
ThetaHat0 = Vector([_THETA_HAT] * 4)
ThetaHatBox = Annotated[tuple[tuple[float, float], ...], PlainValidator(_box_check),
                        Field(description="a list of 4 pairs [low, high]")]
Neurons = Number("a positive integer number of neurons L", "neurons", integer=True)
Seed = Number("a non-negative integer seed", "seed", integer=True)
VBound = Number("a positive number", "v_bound")
NGain = Annotated[Union[float, tuple[float, ...]], PlainValidator(_n_gain_check),
                Field(description="a positive number or a list of L = nnc.neurons positive "
                                  "numbers (diagonal of N)")]
Kappa = Number("a positive number", "kappa")
EpsBar = Number("a non-negative number", "eps_bar")
Mu = Number("a positive number", "mu")
WHatBound = Number("a positive bound", "w_hat_bound")
Saturation = Number("a positive voltage", "saturation")
Counts = Number(_COUNTS, "counts_per_rev", integer=True)
ZeroCount = Number("an integer count", "pendulum_zero_count", integer=True)
CounterBits = Number("an integer number of bits", "counter_bits", integer=True)
ReprimeAfterFaults = Number("an integer number of periods", "reprime_after_faults", integer=True)
Cutoff = Number("a frequency", "velocity_cutoff_hz")
MaxPendulumSpeed = Number(_SPEED, "max_pendulum_speed")
MaxWheelSpeed = Number(_SPEED, "max_wheel_speed")


# ---------------------------------------------------------------------------------------------
# The other sections
# ---------------------------------------------------------------------------------------------

@model(frozen=True, config=SECTION)
class Meta:
    name: Name
    description: Text


@model(frozen=True, config=SECTION)
class Trajectory:
    """(69): qd = amplitude sin(frequency t) + offset."""
    amplitude: Amplitude
    frequency: Frequency
    offset: Offset


@model(frozen=True, config=SECTION)
class Initial:
    q1: Angle
    q2: Angle
    dq1: Speed
    dq2: Speed


@model(frozen=True, config=SECTION)
class Timing:
    period: Period
    duration: Duration

    @property
    def steps(self) -> int:
        """Number of sampling periods in the run."""
        return int(round(self.duration / self.period))


@model(frozen=True, config=SECTION)
class Gains:
    kp: Kp
    kd: Kd
    ki: Ki
    alpha: Alpha
    delta: Delta
    # PID anti-windup (beyond the paper, off by default so the PID is (67) exactly): freeze the
    # integral while saturated and integrating would drive it further into saturation.
    conditional_integration: Flag = False


@model(frozen=True, config=SECTION)
class ModelBased:
    sign_argument: SignArgument
    # Beyond the paper, off by default: feed forward the plant's Coulomb friction ([plant] coulomb,
    # e.g. identified), derive.control_laws.coulomb_compensation
    friction_compensation: Flag = False


@model(frozen=True, config=SECTION)
class RAC:
    gamma: GammaDiagonal                 # diagonal of Gamma
    theta_hat0: ThetaHat0
    # Beyond the paper, off by default: feed forward the plant's Coulomb friction ([plant] coulomb),
    # derive.control_laws.eq51_rac_control_compensated
    friction_compensation: Flag = False
    # Projection (not in the paper, off by default): clip each theta_hat_i to its box after
    # every forward-Euler step.
    projection: Flag = False
    theta_hat_box: Optional[ThetaHatBox] = None

    @property
    def theta_hat_min(self) -> tuple[float, ...] | None:
        """The lower ends of theta_hat_box (the C field theta_hat_min), None without a box."""
        return None if self.theta_hat_box is None else tuple(lo for lo, _ in self.theta_hat_box)

    @property
    def theta_hat_max(self) -> tuple[float, ...] | None:
        return None if self.theta_hat_box is None else tuple(hi for _, hi in self.theta_hat_box)


@model(frozen=True, config=SECTION)
class NNC:
    neurons: Neurons
    seed: Seed
    v_bound: VBound
    n_gain: NGain
    kappa: Kappa
    eps_bar: EpsBar
    mu: Mu
    # Projection (not in the paper, off by default): clip each W_hat_i to [-w_hat_bound,
    # w_hat_bound] after every forward-Euler step.
    projection: Flag = False
    w_hat_bound: Optional[WHatBound] = None

    @property
    def n_diag(self) -> tuple[float, ...]:
        """Diagonal of N, L entries."""
        if isinstance(self.n_gain, tuple):
            return self.n_gain
        return (float(self.n_gain),) * self.neurons

    def input_weights(self):
        """V in R^{5 x L}, uniform in [-v_bound, v_bound] from the recorded seed; row 0 holds
        the thresholds v0i (NOTES: the paper's 4 x L V is this without its first row)."""
        import numpy as np  # only here: loading a config needs no numpy
        rng = np.random.default_rng(self.seed)
        return rng.uniform(-self.v_bound, self.v_bound, size=(5, self.neurons))


@model(frozen=True, config=SECTION)
class Actuator:
    saturation: Saturation  # V


@model(frozen=True, config=SECTION)
class Measurement:
    ideal: Flag
    pendulum_counts_per_rev: Counts
    wheel_counts_per_rev: Counts
    velocity_cutoff_hz: Cutoff
    max_pendulum_speed: MaxPendulumSpeed  # rad/s
    max_wheel_speed: MaxWheelSpeed        # rad/s
    pendulum_zero_count: ZeroCount = 0    # the pendulum counter's reading at q1 = 0 (upright)
    counter_bits: CounterBits = 32        # the hardware counters wrap at 2^counter_bits
    # K of the plausibility policy: after K consecutive faulted steps the next reading re-primes
    reprime_after_faults: ReprimeAfterFaults = 3


def measurement_section(channels=IWP_CHANNELS):
    """The [measurement] section's model for a plant's encoder channels: the IWP's Measurement, or
    the same fields with each channel's keys named after it (<channel>_counts_per_rev,
    max_<channel>_speed; <first channel>_zero_count for the passive coordinate's counter)."""
    channels = tuple(channels)
    if channels == IWP_CHANNELS:
        return Measurement
    return _measurement_section(channels)


@lru_cache(maxsize=None)
def _measurement_section(channels):
    speeds = (MaxPendulumSpeed, *([MaxWheelSpeed] * (len(channels) - 1)))  # their intervals: passive, actuated
    fields_ = [("ideal", Flag),
               *((f"{c}_counts_per_rev", Counts) for c in channels),
               ("velocity_cutoff_hz", Cutoff),
               *((f"max_{c}_speed", speed) for c, speed in zip(channels, speeds)),
               (f"{channels[0]}_zero_count", ZeroCount, dataclasses.field(default=0)),
               ("counter_bits", CounterBits, dataclasses.field(default=32)),
               ("reprime_after_faults", ReprimeAfterFaults, dataclasses.field(default=3))]
    cls = dataclasses.make_dataclass("Measurement_" + "_".join(channels), fields_, frozen=True)
    cls.__doc__ = f"[measurement] for the encoder channels {', '.join(channels)}."
    return model(frozen=True, config=SECTION)(cls)


MATH_LIBRARIES = ("portable", "libm")
MathLibrary = String('"portable" (the generated C99 sin, cos, tanh, exp: the same bits on every IEEE-754 '
                     'target) or "libm" (the C library\'s)', lambda s: s in MATH_LIBRARIES)


@model(frozen=True, config=SECTION)
class Codegen:
    """How the C is generated (optional section): which elementary functions it calls."""
    math: MathLibrary = "portable"


@dataclass(frozen=True)
class Config:
    meta: Meta
    plant: Plant
    trajectory: Trajectory
    initial: Initial
    timing: Timing
    gains: Gains
    model_based: ModelBased
    rac: RAC
    nnc: NNC
    actuator: Actuator
    measurement: Measurement
    codegen: Codegen
    source: Path = field(compare=False)
    content_hash: str = field(compare=False)  # sha256 of the file's bytes

    SECTIONS = ("meta", "plant", "trajectory", "initial", "timing", "gains", "model_based",
                "rac", "nnc", "actuator", "measurement", "codegen")
    OPTIONAL_SECTIONS = ("codegen",)  # a missing one takes its defaults

    @property
    def channels(self) -> tuple[str, ...]:
        """The plant's encoder channels in order (the IWP's pendulum and wheel)."""
        return channel_names(self.plant.model)

    @property
    def c_prefix(self) -> str:
        """The plant's C prefix (its PlantModel's): every generated symbol, file and macro starts with it."""
        return IWP_C_PREFIX if self.plant.model == IWP_MODEL else plant_declaration(self.plant.model)["c_prefix"]

    def to_dict(self, *, include_source: bool = True) -> dict:
        """Plain dict (lists, floats, strings): every section, the plant with theta AND phi,
        and, unless include_source=False, the file path and content hash."""
        out = {name: _plain(getattr(self, name)) for name in self.SECTIONS}
        out["timing"]["steps"] = self.timing.steps
        out["nnc"]["n_diag"] = list(self.nnc.n_diag)
        if include_source:
            out["source"] = str(self.source)
            out["content_hash"] = self.content_hash
        return out

    def parameter_values(self) -> dict:
        """The values of every generated C parameter field (param_ranges' names) this config
        gives, plus the config-only names CONFIG_CONSTRAINTS read."""
        return _field_values(self)


def _plain(obj):
    if is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


_SECTION_MODELS = {"meta": Meta, "trajectory": Trajectory, "initial": Initial, "timing": Timing,
                   "gains": Gains, "model_based": ModelBased, "rac": RAC, "nnc": NNC,
                   "actuator": Actuator, "measurement": Measurement, "codegen": Codegen}

PARAMETER_SOURCES, value_at, MISSING = param_sources.PARAMETER_SOURCES, param_sources.value_at, param_sources.MISSING
FIELD_KEYS = {name: source.shown for name, source in PARAMETER_SOURCES.items()}


def _field_values(s) -> dict:
    """C field name -> value, from sections (a Config or a dict of sections): every
    PARAMETER_SOURCES row the config holds but the drawn ones and those it checks itself; the
    NNC's only when its n_gain list matches its neurons (_check_nnc reports that)."""
    nnc = value_at(s, "nnc")
    skip_nnc = nnc is not MISSING and isinstance(nnc.n_gain, tuple) and len(nnc.n_gain) != nnc.neurons
    out = {}
    for name, source in PARAMETER_SOURCES.items():
        if (source.path.endswith("()") or not source.in_constraints
                or (skip_nnc and source.path.startswith("nnc."))):
            continue
        value = value_at(s, source.path)
        if value is not MISSING:
            out[name] = list(value) if isinstance(value, tuple) else value
    return out


def _show(name, values) -> str:
    v = values[name]
    key = FIELD_KEYS.get(name, name)
    if isinstance(v, list):
        shown = ", ".join(fmt(float(x)) for x in v[:6]) + (", ..." if len(v) > 6 else "")
        return f"{key} = [{shown}]"
    return f"{key} = {fmt(v)}"


def _check_constraints(values: dict, problems: Problems):
    """Every constraint of param_ranges whose names this config gives."""
    for c in (*ranges.CONSTRAINTS, *ranges.CONFIG_CONSTRAINTS):
        if not all(n in values for n in c.names) or ranges.evaluate(c.expr, values):
            continue
        key = FIELD_KEYS.get(c.names[0], c.names[0])
        problems.add(key, f"{c.expr} ({c.why})", ", ".join(_show(n, values) for n in c.names))


def _check_timing(timing: Timing, problems: Problems):
    n = timing.duration / timing.period
    steps = ranges.CONFIG_INTERVALS["steps"]
    if n < 1 - DURATION_TOLERANCE:
        problems.add("timing.duration", f"at least one period (timing.period = {fmt(timing.period)} s)",
                     describe(timing.duration))
    elif abs(n - round(n)) > DURATION_TOLERANCE * n:
        problems.add("timing.duration",
                     f"an integer number of periods (timing.period = {fmt(timing.period)} s)",
                     f"{describe(timing.duration)} ({n:.6g} periods)")
    elif not steps.contains(round(n)):
        problems.add("timing.duration", f"at most {steps.high:.0f} periods of timing.period = "
                     f"{fmt(timing.period)} s ({steps.why})",
                     f"{describe(timing.duration)} ({n:.6g} periods)")


def _check_nnc(nnc: NNC, problems: Problems):
    if isinstance(nnc.n_gain, tuple) and len(nnc.n_gain) != nnc.neurons:
        problems.add("nnc.n_gain", f"a list of L = nnc.neurons = {nnc.neurons} positive numbers",
                     f"a list of {len(nnc.n_gain)} items")
    v = ranges.PARAMETER_INTERVALS["v"]
    if not v.contains(nnc.v_bound):
        problems.add("nnc.v_bound", f"a bound within the interval of V, {v}", describe(nnc.v_bound))
    _check_projection(problems, "nnc", nnc.projection, "w_hat_bound", nnc.w_hat_bound)


def _check_rac(rac: RAC, theta, problems: Problems):
    _check_projection(problems, "rac", rac.projection, "theta_hat_box", rac.theta_hat_box)
    if not (rac.projection and rac.theta_hat_box is not None):
        return
    # theta_hat0 in the box (the C checks it too: param_ranges' constraint), and the plant's theta,
    # which only config loading knows: the projection keeps the Lyapunov argument of (63) only then
    checks = (("rac.theta_hat0", "theta_hat{}(0)", rac.theta_hat0, ""),
              ("rac.theta_hat_box", "the plant's theta{}", theta,
               " (the projection keeps the Lyapunov argument of (63) only for a theta inside)"))
    for key, label, values, why in checks:
        outside = [i for i, (x, (lo, hi)) in enumerate(zip(values, rac.theta_hat_box)) if not lo <= x <= hi]
        if outside:
            i = outside[0]
            lo, hi = rac.theta_hat_box[i]
            problems.add(key, f"{label.format(i + 1)} inside its rac.theta_hat_box [{fmt(lo)}, {fmt(hi)}]{why}",
                         f"{label.format(i + 1)} = {fmt(values[i])}")


def _check_projection(problems, section, on, key, bound):
    if on and bound is None:
        problems.add(f"{section}.{key}", f"the projection's bound ({section}.projection = true)",
                     "nothing (missing key)")
    elif not on and bound is not None:
        problems.add(f"{section}.{key}", f"{section}.projection = true (the bound is only used "
                     "by the projection, off by default)", f"{section}.projection = false")


def _read_sections(data: dict, problems: Problems, base_dir: Path) -> dict:
    for name in data:
        if name not in Config.SECTIONS:
            problems.add(name, f"one of the sections {', '.join(Config.SECTIONS)}",
                         "an unknown section" + did_you_mean(name, Config.SECTIONS))
    out = {}
    plant_table = data.get("plant") if isinstance(data.get("plant"), dict) else {}
    plant_model = plant_table.get("model", IWP_MODEL)
    try:
        models = {**_SECTION_MODELS, "measurement": measurement_section(channel_names(plant_model))}
    except KeyError:  # an unknown plant.model: _read_plant names it; the IWP's keys meanwhile
        models = _SECTION_MODELS
    for name in Config.SECTIONS:
        if name not in data and name in Config.OPTIONAL_SECTIONS:
            out[name] = _SECTION_MODELS[name]()
        elif name not in data:
            problems.add(name, f"the section [{name}]", "nothing (missing section)")
            out[name] = None
        elif not isinstance(data[name], dict):
            problems.add(name, f"the section [{name}] (a table)", describe(data[name]))
            out[name] = None
        elif name != "plant":
            out[name] = validate(models[name], data[name], name, problems)
    if isinstance(data.get("plant"), dict):
        meta = out.get("meta")
        out["plant"] = _read_plant(data["plant"], problems, meta.name if meta else None, base_dir)
    if out["timing"] is not None:
        _check_timing(out["timing"], problems)
    if out["nnc"] is not None:
        _check_nnc(out["nnc"], problems)
    if out["rac"] is not None:
        _check_rac(out["rac"], out["plant"].theta[:4] if out.get("plant") is not None else (), problems)
    _check_constraints(_field_values(out), problems)
    return out


def _config_from_data(data: dict, source: str, content_hash: str, base_dir: Path) -> Config:
    problems = Problems(source)
    sections = _read_sections(data, problems, base_dir)
    problems.raise_if_any()
    return Config(**sections, source=Path(source), content_hash=content_hash)


def load_config(path) -> Config:
    """Read, validate and freeze one experiment config; every problem found is reported."""
    source = str(path)
    raw = config_toml.read_bytes(Path(path), source)
    data = config_toml.parse_toml(config_toml.decode(raw, source), source)
    return _config_from_data(data, source, hashlib.sha256(raw).hexdigest(), Path(path).parent)


def load_config_text(text: str, source: str = "<string>", base_dir=None) -> Config:
    """As load_config, from a string (content_hash = sha256 of its UTF-8 encoding); a
    plant.plants_file is relative to base_dir (default: the current directory)."""
    data = config_toml.parse_toml(text, source)
    return _config_from_data(data, source, hashlib.sha256(text.encode("utf-8")).hexdigest(),
                             Path(base_dir) if base_dir is not None else Path.cwd())
