"""The experiment of section 6 of the paper, through the generated C: `iwp experiment`.

PID (67), the model-based controller (22), the RAC (51)+(63) and the NNC (39)+(43) each run the
config's 10 s tracking task `runs` times (five in the paper), one `lib.run` (one C call) per run,
on the shared library of the chosen precision. What differs between the runs of a controller:

* the encoder phase offsets (pendulum, wheel), in [0, 1) counts, drawn from
  numpy.random.default_rng(phase_seed) as one (runs, 2) array: run i has row i, the same row for
  every controller (paired runs), and the first rows do not depend on `runs`;
* for the NNC, the draw of V: run i (from 1) uses the config's draw function
  (codegen.config.NNC.input_weights) with seed nnc.seed + i - 1, uniform in [-v_bound, v_bound],
  shape (5, L), flattened row-major into params.v exactly as the default V (the spec's layout).
  Run 1 is therefore the generated default V.

Metrics per run (Table 2 of the paper): RMS of e1 = y = qd - q1 (true q1) and of the applied
voltage tau over the samples t_k with 5 <= t_k <= 10 s, max |e1| over the same window, the peak
wheel speed |q2'| over the whole run, the largest |estimate| of each adaptive state, the share of
saturated periods and the number of faulted periods. The best run of a controller is the one
with the lowest e1 RMS (the paper's "best performance").

The library's parameter structs are filled from the experiment's config (every field from the
config key its spec names, as the generated defaults), so a config with another plant or other
gains runs on the libraries as built, as long as its struct layout (L) is the same.

    from simulation import experiment, experiment_results
    exp = experiment.run_experiment("configs/paper.toml", runs=5, precision="f64")
    exp.best("rac").e1_rms
    experiment_results.write_results(exp, "results")   # results.md, results.csv, fig5..fig10 (PNG, SVG)

This module runs the experiment; simulation/experiment_results.py writes its tables and results.md,
simulation/experiment_figures.py its figures.
"""
from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field

import numpy as np

from codegen import config as config_module, run_protocol as runs_module, stability

from . import binding



def __getattr__(name):
    """CONTROLLERS: this checkout's kit's controllers (generated/manifest.json, read on first use);
    a run on another kit takes lib.controllers."""
    if name == "CONTROLLERS":
        return binding.CONTROLLERS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# The short labels of the paper's controllers in tables and legends; another controller (one a
# user added, docs/extending.md) is labelled by its name (title()).
TITLES = {"pid": "PID (67)", "model_based": "model-based (22)", "rac": "RAC (51)", "nnc": "NNC (39)"}
# Table 2 of the paper: RMS over 5 <= t <= 10 s of the best of five runs: (e1 in rad, tau in V).
PAPER_TABLE2 = {"pid": (0.0809, 2.6321), "rac": (0.0116, 3.7409), "nnc": (0.0105, 4.2025)}
WINDOW = runs_module.WINDOW  # s, the RMS window of Table 2
PHASE_SEED = runs_module.PHASE_SEED
FIGURES = ("fig5_position.png", "fig6_error.png", "fig7_voltage.png", "fig8_nnc_weights.png",
           "fig9_rac_parameters.png", "fig10_rms_per_run.png")


def title(controller):
    """The label of a controller in tables and legends."""
    return TITLES.get(controller, controller)


class ExperimentError(RuntimeError):
    """The experiment cannot run on the libraries as built (layout of another config)."""


@dataclass(frozen=True)
class Run:
    """One closed-loop run of one controller and its metrics."""
    controller: str
    index: int                      # 1..runs
    encoder_phase: tuple            # (pendulum, wheel), counts in [0, 1)
    v_seed: int | None              # NNC only: the seed of V's draw
    e1_rms: float                   # rad, over the window
    tau_rms: float                  # V, over the window
    e1_max: float                   # rad, max |e1| over the window
    wheel_speed_peak: float         # rad/s, max |q2'| over the whole run
    adaptive_peak: tuple            # max |estimate| of each adaptive state over the run
    saturated_fraction: float       # share of periods with |tau| at the limit
    faults: int                     # periods with a fault bit set
    finite: bool                    # every logged signal is finite
    log: dict = field(repr=False, compare=False)  # lib.run's arrays


@dataclass(frozen=True)
class Experiment:
    config: config_module.Config
    config_path: str                # as shown (relative to the repository when inside it)
    precision: str
    runs: int
    phase_seed: int
    ideal: bool                     # the measurement chain was ideal (true state, no encoders)
    sources_hash: str               # of the library the runs used
    results: dict                   # controller -> tuple of Run, in run order
    # the NNC's runs with one V for all (seed nnc.seed, the generated default): only the encoder
    # phases differ, the paper's reading of "five runs" of one network (Fig. 10); () without the NNC
    nnc_fixed_v: tuple = ()

    @property
    def controllers(self):
        return tuple(self.results)

    def best(self, controller) -> Run:
        """The run with the lowest e1 RMS (the paper's best run)."""
        return min(self.results[controller], key=lambda r: r.e1_rms)

    def mean(self, controller, metric) -> float:
        return float(np.mean([getattr(r, metric) for r in self.results[controller]]))

    def max(self, controller, metric) -> float:
        return float(np.max([getattr(r, metric) for r in self.results[controller]]))

    @property
    def provenance(self) -> str:
        plant = self.config.plant
        return f"plant '{plant.name}': {plant.provenance}"

    @property
    def fitted(self) -> bool:
        """The plant was fitted to published data, not measured (its set's fitted_to: paper-fit,
        heavy-wheel)."""
        return bool(self.config.plant.fitted_to)

    @property
    def provenance_short(self) -> str:
        """One line for the figures: where the plant parameters come from (fitted, not measured)."""
        plant = self.config.plant
        what = f"parameters FITTED to {plant.fitted_to}, NOT measured" if self.fitted else plant.provenance
        return f"Simulation, plant '{plant.name}' ({what}); {self.precision} controllers, best of {self.runs} runs."


# --- Running -----------------------------------------------------------------------------------

encoder_phases = runs_module.encoder_phases


def input_weights(cfg, run_index):
    """V (5 x L) of NNC run run_index (from 1): the config's draw with seed nnc.seed + run_index - 1."""
    return dataclasses.replace(cfg.nnc, seed=cfg.nnc.seed + run_index - 1).input_weights()


def flatten_v(v):
    """V (5 x L) -> params.v: row-major, row 0 = thresholds (the layout the spec's v documents)."""
    return tuple(float(x) for x in np.ravel(np.asarray(v, dtype=float)))


def config_params(lib, cfg, name, **overrides):
    """A params struct of lib for controller `name` with every field from the experiment config
    (then overrides): the library may have been generated from another config."""
    try:
        return lib.params_from_config(name, cfg, **overrides)
    except ValueError as error:
        raise ExperimentError(str(error)) from None


def compatibility_problems(cfg, lib, names, precision):
    """Why the runs of `names` for cfg cannot use lib, one line each (empty: they can): the
    precision, the controllers the library holds, and the config values each controller's
    generated code depends on (its spec's code_keys: the NNC's L, model_based.sign_argument)."""
    problems = []
    if lib.precision != precision:
        problems.append(f"the library is {lib.precision}, the experiment asks for {precision}")
    for name in names:
        try:
            spec = lib.spec(name)
        except ValueError:
            problems.append(f"{name}: not in the library {lib.path}")
            continue
        for key in spec["code_keys"]:
            theirs = binding.config_value(cfg, key["key"])
            if theirs != key["value"]:
                what = "another layout" if key["fixes"] == "layout" else "other kernels"
                problems.append(f"{name}: {cfg.source} needs {what}: {key['key']} = {theirs!r} "
                                f"(library: {key['value']!r})")
    return problems


_window_mask = runs_module.in_window


def rms_rows(x):
    """The RMS of each row of a 2-D array: numpy's pairwise sum along the row, so a row gives the
    same bits alone as in a batch (simulation.batch takes a batch's RMS values from here)."""
    return np.sqrt(np.mean(np.square(x), axis=-1))


def _rms(x):
    return float(rms_rows(x[None, :])[0]) if x.size else float("nan")


def metrics(log, spec=None):
    """The metrics of Run from one lib.run log; the status bits are those of `spec` (the run's
    controller's spec_schema.Spec, default this checkout's kit's)."""
    saturated = binding.STATUS_SATURATED if spec is None else _bit(spec, "STATUS_SATURATED")
    fault_mask = binding.FAULT_MASK if spec is None else spec.fault_mask
    mask = _window_mask(log["t"])
    y, tau = log["y"][mask], log["tau"][mask]
    adaptive = log["adaptive"]
    finite = all(bool(np.all(np.isfinite(log[k]))) for k in ("t", "q", "dq", "qd", "y", "tau", "adaptive"))
    return dict(e1_rms=_rms(y), tau_rms=_rms(tau), e1_max=float(np.max(np.abs(y))) if y.size else float("nan"),
                wheel_speed_peak=float(np.max(np.abs(log["dq"][:, 1]))) if len(log["dq"]) else float("nan"),
                adaptive_peak=tuple(float(v) for v in np.max(np.abs(adaptive), axis=0)) if adaptive.size else (),
                saturated_fraction=float(np.mean((log["status"] & saturated) != 0)),
                faults=int(np.count_nonzero(log["status"] & fault_mask)), finite=finite)


def _bit(spec, name):
    return next(b.value for b in spec.status_bits if b.name == name)


def run_experiment(config_path, runs=5, precision="f64", progress=None, *, controllers=None,
                   ideal=None, phase_seed=PHASE_SEED, allow_unstable=False, lib=None, kit=None) -> Experiment:
    """Run every controller `runs` times on the generated C (one lib.run per run).

    config_path: a config file (or a loaded Config); precision: "f32" or "f64"; progress: None or
    progress(done, total, label) called after each run; ideal: None takes measurement.ideal from
    the config, True gives the controllers the true state (no encoders); controllers: some of the
    kit's (default all of them, in its manifest's order); lib: a loaded
    binding.Library (default binding.load(precision, kit=kit)); kit: a kit folder (or its
    manifest.json) written by `iwp generate --out DIR`, default this checkout's generated/. Raises ConfigError for a bad config,
    StabilityError if the config breaks the paper's conditions (unless allow_unstable),
    binding.LibraryError if the library is missing or stale, ExperimentError if its layout does
    not fit the config."""
    cfg = config_path if isinstance(config_path, config_module.Config) else config_module.load_config(config_path)
    if not isinstance(runs, int) or isinstance(runs, bool) or runs < 1:
        raise ValueError(f"runs: expected an integer >= 1, got {runs!r}")
    if lib is None:
        lib = binding.load(precision, kit=kit)
    controllers = lib.controllers if controllers is None else tuple(controllers)
    unknown = [c for c in controllers if c not in lib.controllers]
    if unknown or not controllers:
        raise ValueError(f"controllers: expected some of {', '.join(lib.controllers)}, got {list(controllers)!r}")
    stability.require_stable(cfg, allow_unstable=allow_unstable, controllers=controllers)
    problems = compatibility_problems(cfg, lib, controllers, precision)
    if problems:
        raise ExperimentError("the library was generated for another layout than this config needs:\n"
                              + "\n".join(f"  {p}" for p in problems)
                              + f"\n  run make generate CONFIG={stability.display_path(cfg.source)} first")
    n_steps = cfg.timing.steps
    ideal = bool(cfg.measurement.ideal if ideal is None else ideal)
    phases = encoder_phases(runs, phase_seed)
    results = {}
    series = [(name, name, False) for name in controllers] + ([("nnc", "nnc_fixed_v", True)] if "nnc" in controllers
                                                               else [])
    total, done = runs * len(series), 0
    for name, key, fixed_v in series:
        out = []
        for i in range(1, runs + 1):
            phase = (float(phases[i - 1, 0]), float(phases[i - 1, 1]))
            overrides, v_seed = {}, None
            if name == "nnc":
                run_of_v = 1 if fixed_v else i  # V fixed: run 1's draw (seed nnc.seed) for every run
                v_seed = cfg.nnc.seed + run_of_v - 1
                overrides["v"] = flatten_v(input_weights(cfg, run_of_v))
            params = config_params(lib, cfg, name, **overrides)
            options = binding.sim_options_from_config(cfg, ideal=ideal, phase=phase)
            log = lib.run(name, options, n_steps, params)
            out.append(Run(controller=name, index=i, encoder_phase=phase, v_seed=v_seed, log=log, **metrics(log, lib.spec(name))))
            done += 1
            if progress is not None:
                progress(done, total, f"{name}{' (V fixed)' if fixed_v else ''} run {i}")
        results[key] = tuple(out)
    fixed = results.pop("nnc_fixed_v", ())
    return Experiment(config=cfg, config_path=stability.display_path(cfg.source), precision=precision, runs=runs,
                      phase_seed=phase_seed, ideal=ideal, sources_hash=lib.sources_hash, results=results,
                      nnc_fixed_v=fixed)


class TqdmProgress:
    """progress(done, total, label) as a tqdm bar on a stream (stderr); closed once done."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self._bar = None

    def __call__(self, done, total, label=""):
        from tqdm import tqdm
        if self._bar is None:
            self._bar = tqdm(total=total, file=self.stream, unit="run", desc="iwp experiment", leave=True,
                             dynamic_ncols=True)
        self._bar.set_postfix_str(label, refresh=False)
        self._bar.update(done - self._bar.n)
        if done >= total:
            self._bar.close()
            self._bar = None
