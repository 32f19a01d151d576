"""The options of a simulation run (iwp_sim_options) from a config or a dict, and their checks:
one run's (make_sim_options) and a batch's, column by column (sim_options_array), with the
same rules (_REAL_OPTIONS), the plant's (the config's rules, the RK4 sub-step's stability) and the
float time range of a build's portable sin. Every rejection is a ValueError naming the option.
"""
import functools
import math
import numbers
from pathlib import Path

import numpy as np

from codegen import run_protocol as runs_module, sim_abi

from . import validate
from .structs import OPTIONS_DTYPE, SimOptions

OPTION_DEFAULTS = {"substeps": runs_module.SUBSTEPS, "encoder_phase": (0.0, 0.0), "t0": 0.0,
                   "pendulum_counts": 0.0, "wheel_counts": 0.0, "coulomb": (0.0, 0.0),
                   "pendulum_noise": 0.0, "wheel_noise": 0.0, "delay": 0.0, "jitter": 0.0, "seed": 0}
OPTION_KEYS = ("theta", "gravity", "x0", "period", "substeps", "ideal_measurement", "pendulum_counts",
               "wheel_counts", "encoder_phase", "t0", "coulomb", "pendulum_noise", "wheel_noise", "delay", "jitter",
               "seed")


def load_cfg(cfg):
    if isinstance(cfg, (str, Path)):
        from codegen import config as config_module
        return config_module.load_config(cfg)
    return cfg


def sim_options_from_config(cfg, ideal=None, substeps=runs_module.SUBSTEPS, phase=(0, 0)):
    """The options dict of lib.run for a config (a Config or a path): its plant, initial state,
    period and encoders; ideal=None takes measurement.ideal from the config."""
    cfg = load_cfg(cfg)
    init, meas = cfg.initial, cfg.measurement
    return {"theta": tuple(float(v) for v in cfg.plant.theta), "gravity": float(cfg.plant.gravity),
            "x0": (float(init.q1), float(init.q2), float(init.dq1), float(init.dq2)),
            "period": float(cfg.timing.period), "substeps": int(substeps),
            "ideal_measurement": bool(meas.ideal if ideal is None else ideal),
            "pendulum_counts": float(meas.pendulum_counts_per_rev), "wheel_counts": float(meas.wheel_counts_per_rev),
            "encoder_phase": (float(phase[0]), float(phase[1])), "t0": 0.0,
            "coulomb": tuple(float(v) for v in cfg.plant.coulomb)}


def steps_from_config(cfg):
    """The number of periods of the config's duration."""
    return load_cfg(cfg).timing.steps


def _is_real(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _finite_float(v):
    """float(v) for a real number (numpy's included) a double holds finite, else None (no complex
    value loses its imaginary part, no 10**400 raises OverflowError)."""
    if isinstance(v, np.generic):
        v = v.item()
    if not _is_real(v):
        return None
    try:
        number = float(v)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _finite_vector(options, key, n):
    value = options[key]
    try:
        values = [_finite_float(v) for v in value] if not isinstance(value, (str, bytes)) else None
    except TypeError:
        values = None
    if values is None or len(values) != n or None in values:
        raise ValueError(f"run: options[{key!r}]: expected {n} finite numbers, got {validate.describe(value)}")
    return values


# The real-valued options and their rules are codegen/sim_abi.py's (which the C++ simulator checks
# too): make_sim_options checks one run with them, _options_fast the columns of a batch. key:
# (length, or None for a number; rule). A rule's predicate holds(values, encoders) takes Python
# floats and a bool (one run: no numpy per scalar) or float64 arrays and a bool array (a batch's
# columns) alike, hence the operators only (`e ^ True`: not e, for both); the encoder rules bind
# only runs with encoders (ideal_measurement false).
def _finite_values(v):
    return (v == v) & (abs(v) < math.inf)


def _holds(rule):
    """holds(values, encoders) of a sim_abi.OptionRule."""
    def within(v):
        ok = _finite_values(v)
        if rule.low is not None:
            ok = ok & ((v >= rule.low) if rule.low_inclusive else (v > rule.low))
        if rule.high is not None:
            ok = ok & ((v <= rule.high) if rule.high_inclusive else (v < rule.high))
        return ok

    def holds(v, e):
        binding = ((e ^ True) | within(v)) if rule.encoders_only else within(v)
        return (_finite_values(v) & binding) if rule.finite else binding
    return holds


_RULES = {name: (_holds(rule), rule.what) for name, rule in sim_abi.OPTION_RULES.items()}
_REAL_OPTIONS = {key: (length, rule) for key, length, rule in sim_abi.REAL_OPTIONS}


def _real_option(options, key, encoders):
    """An option's value(s) as floats, checked by its rule in _REAL_OPTIONS (a ValueError naming
    it otherwise); an encoder count of a run without encoders is 0 unless it is a finite number."""
    length, rule = _REAL_OPTIONS[key]
    holds, want = _RULES[rule]
    value = options[key]
    if rule == "count" and not encoders:
        number = _finite_float(value)
        return 0.0 if number is None else number
    if length:
        values = _finite_vector(options, key, length)
        for i, v in enumerate(values):
            if not holds(v, encoders):
                raise ValueError(f"run: options[{key!r}][{i}]: expected {want}, got {v!r}")
        return values
    number = _finite_float(value)
    if number is None or not holds(number, encoders):
        raise ValueError(f"run: options[{key!r}]: expected {want}, got {validate.describe(value)}")
    return number


@functools.lru_cache(maxsize=4096)
def _check_plant(theta, gravity):
    """The config's rules for the plant of a run (a pure function of its values: a batch of runs on
    one plant, or the same run again, checks it once)."""
    validate.plant("run: options['theta'], options['gravity']", theta, gravity)


@functools.lru_cache(maxsize=4096)
def _check_integrable(theta, gravity, period, substeps, coulomb=(0.0, 0.0)):
    validate.integrable("run: options['theta'], options['coulomb'], options['period'], options['substeps']", theta,
                        gravity, period, substeps, coulomb)


def last_time(t0, period, n_steps):
    """The farthest float time from 0 of a run of n_steps periods from t0 (numbers or arrays)."""
    return np.maximum(np.abs(t0), np.abs(t0 + (n_steps - 1) * period))


def time_beyond(kind, omega, t0, period, n_steps):
    """Whether |omega t| of a run passes the trig_range of kind's portable sin (None with libm)."""
    limit = kind.spec["math"].get("trig_range")
    if limit is None or n_steps == 0:
        return np.zeros(np.shape(t0), dtype=bool)
    return omega * last_time(t0, period, n_steps) > limit


def make_sim_options(options):
    """Validate an options dict (see sim_options_from_config for the keys) into SimOptions; every
    rejection is a ValueError naming the option. Defaults: substeps runs.SUBSTEPS, encoder_phase (0, 0), t0 0;
    the encoder counts are needed only when ideal_measurement is false."""
    if not isinstance(options, dict):
        raise ValueError(f"run: options: expected a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise ValueError(f"run: unknown option(s) {', '.join(map(repr, unknown))}; known: {', '.join(OPTION_KEYS)}")
    merged = {**OPTION_DEFAULTS, **options}
    missing = [k for k in OPTION_KEYS if k not in merged]
    if missing:
        raise ValueError(f"run: missing option(s) {', '.join(map(repr, missing))}")
    ideal = merged["ideal_measurement"]
    if not (isinstance(ideal, (bool, np.bool_)) or (_is_real(ideal) and ideal in (0, 1))):
        raise ValueError(f"run: options['ideal_measurement']: expected a bool, got {validate.describe(ideal)}")
    substeps = merged["substeps"]
    if (not isinstance(substeps, numbers.Integral) or isinstance(substeps, bool)
            or not sim_abi.SUBSTEPS_MIN <= substeps <= 2**31 - 1):
        raise ValueError(f"run: options['substeps']: expected an integer >= {sim_abi.SUBSTEPS_MIN}, "
                         f"got {validate.describe(substeps)}")
    seed = merged["seed"]
    if not _is_seed(seed):
        raise ValueError(f"run: options['seed']: expected an integer in [0, 2**64), got {validate.describe(seed)}")
    opt = SimOptions()
    real = {key: _real_option(merged, key, not ideal) for key in _REAL_OPTIONS}
    if not real["delay"] + 2.0 * real["jitter"] <= 1.0:
        raise ValueError(f"run: options['delay'], options['jitter']: expected {sim_abi.DISTURBANCE_RULE}, "
                         f"got delay {real['delay']!r}, jitter {real['jitter']!r}")
    _check_plant(tuple(real["theta"]), real["gravity"])
    _check_integrable(tuple(real["theta"]), real["gravity"], real["period"], int(substeps), tuple(real["coulomb"]))
    for key, value in real.items():
        if _REAL_OPTIONS[key][0]:
            getattr(opt, key)[:] = value
        else:
            setattr(opt, key, value)
    opt.substeps = int(substeps)
    opt.ideal_measurement = 1 if ideal else 0
    opt.seed = int(seed)
    return opt


def _is_seed(v):
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_)) and 0 <= v <= sim_abi.SEED_MAX


_VECTOR_OPTIONS = tuple(k for k, (length, _) in _REAL_OPTIONS.items() if length)  # sequences of numbers


def _column(options, key):
    """The values of one option over a batch of option dicts (defaults filled in), as numpy makes
    them; None if a number option holds a bool (numpy would make it 0 or 1, _is_real refuses it)."""
    default = OPTION_DEFAULTS.get(key)
    values = [o.get(key, default) for o in options]
    if key not in _VECTOR_OPTIONS + ("ideal_measurement",) and not {bool, np.bool_}.isdisjoint(map(type, values)):
        return None
    return np.asarray(values)


def _numeric(array, shape):
    return array.dtype.kind in "fiu" and array.shape == shape


def _options_fast(options):
    """The (n,) OPTIONS_DTYPE array of n option dicts checked column by column, or None when some
    run needs the per-run checks (make_sim_options): the columns accept exactly what it accepts, for
    the plain values a batch holds (numbers, tuples of numbers, bools); anything else takes that path."""
    n = len(options)
    keys, required = set(OPTION_KEYS), set(OPTION_KEYS) - set(OPTION_DEFAULTS)
    if not all(isinstance(o, dict) and o.keys() <= keys and required <= o.keys() for o in options):
        return None
    try:
        cols = {k: _column(options, k) for k in OPTION_KEYS}
    except (TypeError, ValueError):  # ragged or odd values: the per-run checks say which
        return None
    if any(c is None for c in cols.values()):
        return None
    shapes = {k: (n, length) for k, (length, _) in _REAL_OPTIONS.items() if length}
    if not all(_numeric(cols[k], shapes.get(k, (n,))) for k in OPTION_KEYS if k not in ("ideal_measurement", "seed")):
        return None
    ideal, substeps, seed = cols["ideal_measurement"], cols["substeps"], cols["seed"]
    if seed.shape != (n,) or seed.dtype.kind not in "iu" or (seed.dtype.kind == "i" and np.any(seed < 0)):
        return None  # a seed past int64 is an object array: the per-run checks take it
    flag = ideal.dtype.kind == "b" or (ideal.dtype.kind in "fiu" and np.all((ideal == 0) | (ideal == 1)))
    if ideal.shape != (n,) or not flag:
        return None
    if substeps.dtype.kind not in "iu" or not np.all((substeps >= 1) & (substeps <= 2**31 - 1)):
        return None
    ideal = ideal.astype(bool)
    real = {k: cols[k].astype(np.float64) for k in _REAL_OPTIONS}
    encoders = ~ideal
    for key, (length, rule) in _REAL_OPTIONS.items():
        if not np.all(_RULES[rule][0](real[key], encoders[:, None] if length else encoders)):
            return None
    if not np.all(real["delay"] + 2.0 * real["jitter"] <= 1.0):
        return None
    runs = np.unique(np.column_stack([real["theta"], real["gravity"], real["period"], substeps, real["coulomb"]]),
                     axis=0)
    try:
        for row in runs:
            _check_plant(tuple(float(v) for v in row[:5]), float(row[5]))
            _check_integrable(tuple(float(v) for v in row[:5]), float(row[5]), float(row[6]), int(row[7]),
                              (float(row[8]), float(row[9])))
    except ValueError:
        return None
    out = np.zeros(n, OPTIONS_DTYPE)
    for key in ("theta", "gravity", "x0", "period", "t0", "encoder_phase", "coulomb", "pendulum_noise",
                "wheel_noise", "delay", "jitter"):
        out[key] = real[key]
    out["seed"] = seed.astype(np.uint64)
    out["substeps"] = substeps
    out["ideal_measurement"] = ideal
    for key in ("pendulum_counts", "wheel_counts"):
        out[key] = np.where(np.isfinite(real[key]), real[key], 0.0)
    return out


def sim_options_array(options, n, phases=None):
    """The options of n runs as one (n,) OPTIONS_DTYPE array, checked once for the batch.

    options: one options dict (every run) or a sequence of n; phases: None or (n, 2) encoder phases
    in place of the options' encoder_phase. A rejected run is a ValueError "run i: <what
    make_sim_options says of it>"; the checks and the numbers are make_sim_options'."""
    if isinstance(options, dict):
        one = make_sim_options(options)
        out = np.frombuffer(bytes(one), OPTIONS_DTYPE).repeat(n)
    else:
        options = list(options)
        out = _options_fast(options) if len(options) == n else None
        if out is None:
            out = np.zeros(n, OPTIONS_DTYPE)
            for i, o in enumerate(options):
                try:
                    out[i] = np.frombuffer(bytes(make_sim_options(o)), OPTIONS_DTYPE)[0]
                except ValueError as error:
                    raise ValueError(f"run {i}: {error}") from None
    if phases is not None:
        phases = np.asarray(phases, dtype=np.float64)
        if phases.shape != (n, 2):
            raise ValueError(f"encoder phases: expected shape ({n}, 2), got {phases.shape}")
        inside = np.all(np.isfinite(phases), axis=1) & (
            np.all((phases >= 0.0) & (phases < 1.0), axis=1) | (out["ideal_measurement"] != 0))
        if not np.all(inside):
            bad = int(np.flatnonzero(~inside)[0])
            raise ValueError(f"run {bad}: run: encoder phases: expected two numbers in [0, 1), got {phases[bad].tolist()}")
        out["encoder_phase"] = phases
    return out
