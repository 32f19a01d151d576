"""ctypes + numpy binding of the simulation libraries build/libiwp_f32.so and build/libiwp_f64.so.

    from simulation import binding
    lib = binding.load("f64")                        # checks precision and sources hash
    params = lib.default_params("rac")               # ctypes struct, the generated defaults
    ctl = lib.controller("rac", params)              # one controller instance, initialised
    tau, status, out = ctl.step(q1, q2, t)
    opts = binding.sim_options_from_config("configs/paper.toml")
    log = lib.run("rac", opts, 10_000)               # one C call: dict of numpy arrays
    out = lib.batch_step_full("rac", X, A)           # one C call: one step per row of X (n, 6)
    out = lib.batch_step_measured("rac", M, A)       # estimator + law per row of M (n, 9)
    params = lib.params_from_config("rac", "configs/heavy-wheel.toml")

The ctypes structures are not typed by hand: the parameter struct of each controller is built
from codegen.controllers (the same Param list the templates render, for the config recorded in
generated/manifest.json), the state and output structs from the templates' fixed layout. At load
the binding checks that the library is of the precision asked for, that it was built from the
current sources (sha256 of manifest.json's "hashed_sources", as the Makefile computes it), that
its struct sizes equal the ctypes ones and that its default parameters are the config's.
"""
import ctypes
import functools
import hashlib
import json
import math
import numbers
from pathlib import Path

import numpy as np

from codegen import c_printer, controllers as controllers_module

from . import validate

REPO_ROOT = Path(__file__).resolve().parents[1]
PRECISIONS = {p.name: p for p in c_printer.PRECISIONS}
CONTROLLERS = controllers_module.CONTROLLER_NAMES

# Status bits of the generated controllers, the same for every controller (codegen.controllers).
_BITS = {name: value for name, value, _ in controllers_module.STATUS_BITS}
STATUS_OK, STATUS_SATURATED = _BITS["STATUS_OK"], _BITS["STATUS_SATURATED"]
FAULT_NONFINITE_INPUT, FAULT_ENCODER_JUMP = _BITS["FAULT_NONFINITE_INPUT"], _BITS["FAULT_ENCODER_JUMP"]
FAULT_NONFINITE_OUTPUT, FAULT_BAD_PARAMS = _BITS["FAULT_NONFINITE_OUTPUT"], _BITS["FAULT_BAD_PARAMS"]
FAULT_NOT_INITIALISED = _BITS["FAULT_NOT_INITIALISED"]
FAULT_MASK = controllers_module.FAULT_MASK

RUN_BAD_OPTIONS = -1
RUN_BAD_PARAMS = -2

_C_REAL = {"float": ctypes.c_float, "double": ctypes.c_double}
_NP_REAL = {"float": np.float32, "double": np.float64}


class LibraryError(RuntimeError):
    """The library is missing, stale, of the wrong precision or does not match the binding."""


# --- Struct layouts --------------------------------------------------------------------------

def _field(name, ctype, size):
    return (name, ctype * size) if size > 1 else (name, ctype)


def params_struct(controller, precision):
    """The ctypes struct of <prefix>_params: one field per Param, in order (controller.h.j2)."""
    real = _C_REAL[precision.ctype]
    fields = [_field(p.name, real, p.size) for p in controller.params]
    return type(f"iwp_{controller.name}_{precision.name}_params", (ctypes.Structure,), {"_fields_": fields})


def state_struct(controller, precision):
    """The ctypes struct of <prefix>_state, the fixed layout of controller.h.j2."""
    real = _C_REAL[precision.ctype]
    fields = [("initialised", ctypes.c_int), ("primed", ctypes.c_int), ("consecutive_faults", ctypes.c_uint),
              ("q_prev", real * 2), ("dq_est", real * 2), ("lowpass_gain", real)]
    na = controller.n_adaptive
    if na:
        fields.append(("adaptive", real * na))
        if precision.ctype == "float":  # compensated (Neumaier) adaptation in float, as generate.py
            fields.append(("adaptive_comp", real * na))
    return type(f"iwp_{controller.name}_{precision.name}_state", (ctypes.Structure,), {"_fields_": fields})


def output_struct(controller, precision):
    """The ctypes struct of <prefix>_output (controller.h.j2)."""
    real = _C_REAL[precision.ctype]
    fields = [("tau", real), ("tau_unsaturated", real), ("y", real), ("dy", real), ("s", real), ("x", real * 6)]
    return type(f"iwp_{controller.name}_{precision.name}_output", (ctypes.Structure,), {"_fields_": fields})


class SimOptions(ctypes.Structure):
    """iwp_sim_options of c_runtime/iwp_runtime.h."""
    _fields_ = [("theta", ctypes.c_double * 5), ("gravity", ctypes.c_double), ("x0", ctypes.c_double * 4),
                ("period", ctypes.c_double), ("substeps", ctypes.c_int), ("ideal_measurement", ctypes.c_int),
                ("pendulum_counts", ctypes.c_double), ("wheel_counts", ctypes.c_double),
                ("encoder_phase", ctypes.c_double * 2), ("t0", ctypes.c_double)]


_PD = ctypes.POINTER(ctypes.c_double)


class SimLog(ctypes.Structure):
    """iwp_sim_log of c_runtime/iwp_runtime.h."""
    _fields_ = [("t", _PD), ("q", _PD), ("dq", _PD), ("qd", _PD), ("y", _PD), ("tau", _PD),
                ("adaptive", _PD), ("status", ctypes.POINTER(ctypes.c_uint))]


def struct_to_dict(struct):
    """A ctypes struct as {field: float or numpy array}."""
    out = {}
    for name, ctype in struct._fields_:
        value = getattr(struct, name)
        out[name] = np.array(value[:]) if isinstance(value, ctypes.Array) else value
    return out


# --- Simulation options ----------------------------------------------------------------------

OPTION_DEFAULTS = {"substeps": 10, "encoder_phase": (0.0, 0.0), "t0": 0.0,
                   "pendulum_counts": 0.0, "wheel_counts": 0.0}
OPTION_KEYS = ("theta", "gravity", "x0", "period", "substeps", "ideal_measurement", "pendulum_counts",
               "wheel_counts", "encoder_phase", "t0")


def _load_cfg(cfg):
    if isinstance(cfg, (str, Path)):
        from codegen import config as config_module
        return config_module.load_config(cfg)
    return cfg


def sim_options_from_config(cfg, ideal=None, substeps=10, phase=(0, 0)):
    """The options dict of lib.run for a config (a Config or a path): its plant, initial state,
    period and encoders; ideal=None takes measurement.ideal from the config."""
    cfg = _load_cfg(cfg)
    init, meas = cfg.initial, cfg.measurement
    return {"theta": tuple(float(v) for v in cfg.plant.theta), "gravity": float(cfg.plant.gravity),
            "x0": (float(init.q1), float(init.q2), float(init.dq1), float(init.dq2)),
            "period": float(cfg.timing.period), "substeps": int(substeps),
            "ideal_measurement": bool(meas.ideal if ideal is None else ideal),
            "pendulum_counts": float(meas.pendulum_counts_per_rev), "wheel_counts": float(meas.wheel_counts_per_rev),
            "encoder_phase": (float(phase[0]), float(phase[1])), "t0": 0.0}


def steps_from_config(cfg):
    """The number of periods of the config's duration."""
    return _load_cfg(cfg).timing.steps


def _is_real(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _finite_vector(options, key, n):
    value = options[key]
    try:
        values = [float(v) for v in value] if not isinstance(value, (str, bytes)) else None
    except (TypeError, ValueError):
        values = None
    if values is None or len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError(f"run: options[{key!r}]: expected {n} finite numbers, got {value!r}")
    return values


def _finite_number(options, key, *, positive=False, at_least=None):
    value = options[key]
    ok = _is_real(value) and math.isfinite(float(value))
    ok = ok and (not positive or float(value) > 0) and (at_least is None or float(value) >= at_least)
    if not ok:
        want = ("a positive finite number" if positive else
                f"a finite number >= {at_least:g}" if at_least is not None else "a finite number")
        raise ValueError(f"run: options[{key!r}]: expected {want}, got {value!r}")
    return float(value)


def make_sim_options(options):
    """Validate an options dict (see sim_options_from_config for the keys) into SimOptions; every
    rejection is a ValueError naming the option. Defaults: substeps 10, encoder_phase (0, 0), t0 0;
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
    if not isinstance(ideal, (bool, np.bool_)) and ideal not in (0, 1):
        raise ValueError(f"run: options['ideal_measurement']: expected a bool, got {ideal!r}")
    substeps = merged["substeps"]
    if not isinstance(substeps, numbers.Integral) or isinstance(substeps, bool) or not 1 <= substeps <= 2**31 - 1:
        raise ValueError(f"run: options['substeps']: expected an integer >= 1, got {substeps!r}")
    opt = SimOptions()
    opt.theta[:] = _finite_vector(merged, "theta", 5)
    opt.gravity = _finite_number(merged, "gravity")
    validate.plant("run: options['theta'], options['gravity']", opt.theta[:], opt.gravity)
    opt.x0[:] = _finite_vector(merged, "x0", 4)
    opt.period = _finite_number(merged, "period", positive=True)
    opt.substeps = int(substeps)
    opt.ideal_measurement = 1 if ideal else 0
    opt.t0 = _finite_number(merged, "t0")
    phase = _finite_vector(merged, "encoder_phase", 2)
    if not ideal:
        opt.pendulum_counts = _finite_number(merged, "pendulum_counts", at_least=1)
        opt.wheel_counts = _finite_number(merged, "wheel_counts", at_least=1)
        for i, v in enumerate(phase):
            if not 0.0 <= v < 1.0:
                raise ValueError(f"run: options['encoder_phase'][{i}]: expected a number in [0, 1), got {v!r}")
    else:
        for key in ("pendulum_counts", "wheel_counts"):
            value = merged[key]
            setattr(opt, key, float(value) if _is_real(value) and math.isfinite(float(value)) else 0.0)
    opt.encoder_phase[:] = phase
    return opt


# --- Hashes, manifest, config ----------------------------------------------------------------

def sources_hash(root, hashed_sources):
    """sha256 of the concatenated bytes of the files (paths relative to root), in order: what the
    Makefile's `cat $(HASHED) | sha256sum` gives."""
    digest = hashlib.sha256()
    for name in hashed_sources:
        path = Path(root) / name
        try:
            digest.update(path.read_bytes())
        except FileNotFoundError:
            raise LibraryError(f"{path} (listed in generated/manifest.json) is missing: run make generate") from None
    return digest.hexdigest()


def read_manifest(root):
    path = Path(root) / "generated" / "manifest.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise LibraryError(f"{path} not found: run make generate") from None


@functools.lru_cache(maxsize=8)
def _controllers_for(config_path, config_hash):
    from codegen import config as config_module
    cfg = config_module.load_config(config_path)
    if cfg.content_hash != config_hash:
        raise LibraryError(f"{config_path} changed since it was loaded: reload")
    return {c.name: c for c in controllers_module.all_controllers(cfg)}


def _resolve_config(root, manifest, config):
    """The controllers of the config the generated sources were made from."""
    recorded = manifest.get("config") or {}
    if config is None:
        if "path" not in recorded:
            raise LibraryError("generated/manifest.json records no config: run make generate")
        config = Path(root) / recorded["path"]
    config = Path(config)
    try:
        digest = hashlib.sha256(config.read_bytes()).hexdigest()
    except FileNotFoundError:
        raise LibraryError(f"config {config} (that generated/ was made from) not found; pass config=") from None
    if recorded.get("sha256") and digest != recorded["sha256"]:
        raise LibraryError(f"{config} changed since generated/ was made from it (sha256 {digest}, manifest "
                           f"{recorded['sha256']}): run make generate")
    return _controllers_for(str(config.resolve()), digest)


# --- The library -----------------------------------------------------------------------------

class _Kind:
    """One controller in one precision: its structs and C functions."""

    def __init__(self, dll, controller, precision):
        self.controller = controller
        self.name = controller.name
        self.precision = precision
        self.prefix = f"iwp_{controller.name}_{precision.name}"
        self.n_adaptive = controller.n_adaptive
        self.real = _C_REAL[precision.ctype]
        self.np_real = _NP_REAL[precision.ctype]
        self.Params = params_struct(controller, precision)
        self.State = state_struct(controller, precision)
        self.Output = output_struct(controller, precision)
        P, S, O, R = (ctypes.POINTER(self.Params), ctypes.POINTER(self.State), ctypes.POINTER(self.Output),
                      ctypes.POINTER(self.real))
        u, r = ctypes.c_uint, self.real
        self.fn = {}
        signatures = {
            "default_params": (None, [P]),
            "check_params": (u, [P]),
            "init": (u, [S, P]),
            "step": (u, [S, P, r, r, r, O]),
            "step_reference": (u, [S, P, r, r, R, O]),
            "step_full": (u, [S, P, R, O]),
            "reference": (None, [P, r, R]),
        }
        if self.n_adaptive:
            signatures["adaptive"] = (None, [S, R])
        for short, (restype, argtypes) in signatures.items():
            self.fn[short] = _bind(dll, f"{self.prefix}_{short}", restype, argtypes)
        self.run = _bind(dll, f"iwp_{precision.name}_run_{controller.name}", ctypes.c_long,
                         [ctypes.POINTER(SimOptions), P, ctypes.c_long, ctypes.POINTER(SimLog)])
        self.batch_full = _bind(dll, f"iwp_{precision.name}_batch_step_full_{controller.name}", ctypes.c_long,
                                [P, ctypes.c_long, R, R, R, R, R, ctypes.POINTER(ctypes.c_uint)])
        self.batch_measured = _bind(dll, f"iwp_{precision.name}_batch_step_measured_{controller.name}",
                                    ctypes.c_long,
                                    [P, ctypes.c_long, R, R, R, R, R, R, ctypes.POINTER(ctypes.c_uint)])
        self.sizes = _bind(dll, f"iwp_{precision.name}_struct_sizes_{controller.name}", None,
                           [ctypes.POINTER(ctypes.c_size_t)])


def _bind(dll, name, restype, argtypes):
    try:
        fn = getattr(dll, name)
    except AttributeError:
        raise LibraryError(f"{dll._name} has no symbol {name}: run make generate") from None
    fn.restype = restype
    fn.argtypes = argtypes
    return fn


def _fmt(v):
    return f"{v:.9g}"


class Controller:
    """One controller instance (params + state) driven period by period from Python."""

    def __init__(self, kind, params):
        self._kind = kind
        self.name = kind.name
        self.params = params
        self.state = kind.State()
        self.init()

    def init(self):
        """Reset the state; ValueError (naming the failed checks) if _init rejects the params."""
        status = self._kind.fn["init"](ctypes.byref(self.state), ctypes.byref(self.params))
        if status != STATUS_OK:
            raise ValueError(f"{self._kind.prefix}_init rejected the parameters (status {status}): "
                             + "; ".join(param_problems(self._kind, self.params) or ["see check_params"]))
        return status

    def _vector(self, values, n, what):
        checked = validate.param_values(f"{self._kind.prefix}: {what}", values, n, self._kind.precision.ctype,
                                        broadcast=False)
        return np.ascontiguousarray(checked, dtype=self._kind.np_real)

    def _result(self, status, out):
        return float(out.tau), int(status), struct_to_dict(out)

    def step(self, q1, q2, t):
        """One period from the encoder angles and the time: (tau, status, output dict)."""
        q1, q2, t = validate.step_inputs(f"{self._kind.prefix}_step", self._kind.precision.ctype, q1=q1, q2=q2, t=t)
        out = self._kind.Output()
        status = self._kind.fn["step"](ctypes.byref(self.state), ctypes.byref(self.params), q1, q2, t,
                                       ctypes.byref(out))
        return self._result(status, out)

    def step_reference(self, q1, q2, ref):
        q1, q2 = validate.step_inputs(f"{self._kind.prefix}_step_reference", self._kind.precision.ctype, q1=q1, q2=q2)
        ref = self._vector(ref, 3, "ref")
        out = self._kind.Output()
        status = self._kind.fn["step_reference"](ctypes.byref(self.state), ctypes.byref(self.params), q1, q2,
                                                 ref.ctypes.data_as(ctypes.POINTER(self._kind.real)),
                                                 ctypes.byref(out))
        return self._result(status, out)

    def step_full(self, x):
        """One period from x = [q1, q1', q2', qd, qd', qd'']: (tau, status, output dict)."""
        x = self._vector(x, 6, "x")
        out = self._kind.Output()
        status = self._kind.fn["step_full"](ctypes.byref(self.state), ctypes.byref(self.params),
                                            x.ctypes.data_as(ctypes.POINTER(self._kind.real)), ctypes.byref(out))
        return self._result(status, out)

    def reference(self, t):
        ref = np.zeros(3, dtype=self._kind.np_real)
        self._kind.fn["reference"](ctypes.byref(self.params), t, ref.ctypes.data_as(ctypes.POINTER(self._kind.real)))
        return ref

    def adaptive(self):
        """The current adaptive estimates (empty for model_based)."""
        estimate = np.zeros(self._kind.n_adaptive, dtype=self._kind.np_real)
        if self._kind.n_adaptive:
            self._kind.fn["adaptive"](ctypes.byref(self.state), estimate.ctypes.data_as(ctypes.POINTER(self._kind.real)))
        return estimate


def param_problems(kind, params):
    """Why check_params would reject params, from the same Param flags the template checks."""
    problems = []
    for p in kind.controller.params:
        value = getattr(params, p.name)
        values = list(value) if p.size > 1 else [value]
        for i, v in enumerate(values):
            name = p.name if p.size == 1 else f"{p.name}[{i}]"
            if not math.isfinite(v):
                problems.append(f"{name} = {v!r} is not finite")
            elif p.positive and not v > 0:
                problems.append(f"{name} = {_fmt(v)} must be > 0")
            elif not p.positive and p.nonnegative and not v >= 0:
                problems.append(f"{name} = {_fmt(v)} must be >= 0")
    if hasattr(params, "velocity_cutoff_hz") and hasattr(params, "period"):
        product = params.velocity_cutoff_hz * params.period
        if math.isfinite(product) and not product < 0.5:
            problems.append(f"velocity_cutoff_hz x period = {_fmt(product)} must be < 0.5 (Nyquist)")
    return problems


class Library:
    """One loaded libiwp_<precision>.so; see the module docstring."""

    def __init__(self, dll, path, precision, controllers, sources_hash_value):
        self.path = Path(path)
        self.precision = precision
        self.precision_bits = 32 if precision == "f32" else 64
        self.sources_hash = sources_hash_value
        self._dll = dll
        self._kinds = {name: _Kind(self._dll, controllers[name], PRECISIONS[precision]) for name in CONTROLLERS}
        self.derivative_fn = _bind(self._dll, "iwp_plant_f64_derivative", None,
                                   [_PD, ctypes.c_double, _PD, ctypes.c_double, _PD])
        self.encoder_fn = _bind(self._dll, "iwp_plant_f64_encoder", ctypes.c_double,
                                [ctypes.c_double, ctypes.c_double, ctypes.c_double])
        self._check_layouts()

    def _check_layouts(self):
        for kind in self._kinds.values():
            sizes = (ctypes.c_size_t * 3)()
            kind.sizes(sizes)
            ours = (ctypes.sizeof(kind.Params), ctypes.sizeof(kind.State), ctypes.sizeof(kind.Output))
            if tuple(sizes) != ours:
                raise LibraryError(f"{self.path}: {kind.prefix} params/state/output are {tuple(sizes)} bytes in C, "
                                   f"{ours} in the binding: the templates and simulation/binding.py disagree")
            params = self.default_params(kind.name)
            precision = PRECISIONS[self.precision]
            for p in kind.controller.params:
                got = list(getattr(params, p.name)) if p.size > 1 else [getattr(params, p.name)]
                want = [_as_real(v, precision) for v in p.default]
                if got != want:
                    raise LibraryError(f"{self.path}: {kind.prefix}_default_params gives {p.name} = {got}, the "
                                       f"config {want}: the library was generated from another config or layout: "
                                       "run make generate")

    # structs and defaults
    def kind(self, controller):
        try:
            return self._kinds[controller]
        except KeyError:
            raise ValueError(f"unknown controller {controller!r}; known: {', '.join(CONTROLLERS)}") from None

    def num_adaptive(self, controller):
        return self.kind(controller).n_adaptive

    def params_type(self, controller):
        return self.kind(controller).Params

    def default_params(self, controller):
        kind = self.kind(controller)
        params = kind.Params()
        kind.fn["default_params"](ctypes.byref(params))
        return params

    def params(self, controller, **overrides):
        """The default params with some fields replaced (scalars or sequences of the field's size)."""
        kind = self.kind(controller)
        params = self.default_params(controller)
        fields = {p.name: p for p in kind.controller.params}
        for name, value in overrides.items():
            if name not in fields:
                raise ValueError(f"{kind.prefix}_params has no field {name!r}; fields: {', '.join(fields)}")
            param = fields[name]
            values = validate.param_values(f"{kind.prefix}_params.{name}", value, param.size,
                                           kind.precision.ctype, validate.param_rule(param))
            if param.size == 1:
                setattr(params, name, values[0])
            else:
                getattr(params, name)[:] = values
        return params

    def check_params(self, controller, params):
        kind = self.kind(controller)
        return int(kind.fn["check_params"](ctypes.byref(self._own(kind, params))))

    def _own(self, kind, params):
        if params is None:
            return self.default_params(kind.name)
        if not isinstance(params, kind.Params):
            raise TypeError(f"params: expected {kind.Params.__name__} (lib.default_params({kind.name!r})), "
                            f"got {type(params).__name__}")
        return params

    # running
    def controller(self, controller, params=None):
        kind = self.kind(controller)
        return Controller(kind, self._own(kind, params))

    def run(self, controller, options, n_steps, params=None):
        """A closed-loop run of n_steps periods in one C call (iwp_<precision>_run_<controller>):
        dict of numpy arrays t, q (n, 2), dq (n, 2), qd, y, tau, adaptive (n, NUM_ADAPTIVE), status."""
        kind = self.kind(controller)
        params = self._own(kind, params)
        if not isinstance(n_steps, numbers.Integral) or isinstance(n_steps, bool) or n_steps < 0:
            raise ValueError(f"run: n_steps: expected an integer >= 0, got {n_steps!r}")
        n = int(n_steps)
        opt = make_sim_options(options)
        problems = param_problems(kind, params)
        if problems:
            raise ValueError(f"run: {kind.prefix} params rejected: " + "; ".join(problems))
        result = {"t": np.zeros(n), "q": np.zeros((n, 2)), "dq": np.zeros((n, 2)), "qd": np.zeros(n),
                  "y": np.zeros(n), "tau": np.zeros(n), "adaptive": np.zeros((n, kind.n_adaptive)),
                  "status": np.zeros(n, dtype=np.uint32)}
        log = SimLog()
        for name in ("t", "q", "dq", "qd", "y", "tau"):
            setattr(log, name, result[name].ctypes.data_as(_PD))
        log.adaptive = result["adaptive"].ctypes.data_as(_PD) if kind.n_adaptive else None
        log.status = result["status"].ctypes.data_as(ctypes.POINTER(ctypes.c_uint))
        code = kind.run(ctypes.byref(opt), ctypes.byref(params), n, ctypes.byref(log))
        if code == RUN_BAD_OPTIONS:
            raise ValueError(f"run: iwp_{self.precision}_run_{kind.name} rejected the options")
        if code == RUN_BAD_PARAMS:
            raise ValueError(f"run: {kind.prefix}_init rejected the parameters")
        if code != n:
            raise RuntimeError(f"run: iwp_{self.precision}_run_{kind.name} returned {code}, expected {n}")
        return result

    # one-step batches
    def _batch_inputs(self, kind, name, rows, width, adaptive):
        real = kind.np_real
        rows = np.asarray(rows)
        if rows.ndim != 2 or rows.shape[1] != width:
            raise ValueError(f"{name}: expected an (n, {width}) array, got shape {rows.shape}")
        rows = np.ascontiguousarray(rows, dtype=real)
        n, na = rows.shape[0], kind.n_adaptive
        if adaptive is None:
            if na:
                raise ValueError(f"{name}: {kind.name} has {na} adaptive states: pass A of shape ({n}, {na})")
            adaptive = np.zeros((n, 0), dtype=real)
        adaptive = np.asarray(adaptive)
        if adaptive.shape != (n, na):
            raise ValueError(f"{name}: A: expected shape ({n}, {na}), got {adaptive.shape}")
        adaptive = np.ascontiguousarray(adaptive, dtype=real)
        out = {"tau_unsat": np.zeros(n, dtype=real), "tau": np.zeros(n, dtype=real),
               "A_next": np.zeros((n, na), dtype=real), "status": np.zeros(n, dtype=np.uint32)}
        return rows, adaptive, out

    @staticmethod
    def _ptr(kind, array):
        return array.ctypes.data_as(ctypes.POINTER(kind.real)) if array.size else None

    def _batch_call(self, kind, fn, name, params, rows, adaptive, out, extra=()):
        code = fn(ctypes.byref(params), rows.shape[0], self._ptr(kind, rows), self._ptr(kind, adaptive),
                  self._ptr(kind, out["tau_unsat"]), self._ptr(kind, out["tau"]), self._ptr(kind, out["A_next"]),
                  *extra, out["status"].ctypes.data_as(ctypes.POINTER(ctypes.c_uint)))
        if code == RUN_BAD_PARAMS:
            raise ValueError(f"{name}: {kind.prefix}_init rejected the parameters: "
                             + "; ".join(param_problems(kind, params) or ["see check_params"]))
        if code != rows.shape[0]:
            raise RuntimeError(f"{name}: iwp_{self.precision}_{name}_{kind.name} returned {code}, "
                               f"expected {rows.shape[0]}")
        return out

    def batch_step_full(self, controller, X, A=None, params=None):
        """One _step_full per row, in one C call (iwp_<precision>_batch_step_full_<controller>): for
        each row a fresh state with adaptive estimate A[i], X[i] = [q1, q1', q2', qd, qd', qd''].
        X (n, 6), A (n, NUM_ADAPTIVE) (None when NUM_ADAPTIVE = 0), converted to the library's real
        type. Returns a dict of numpy arrays in that type: tau_unsat (n,), tau (n,), A_next (n, NA)
        the estimate after the step, and status (n,) uint32."""
        kind = self.kind(controller)
        params = self._own(kind, params)
        X, A, out = self._batch_inputs(kind, "batch_step_full", X, 6, A)
        return self._batch_call(kind, kind.batch_full, "batch_step_full", params, X, A, out)

    def batch_step_measured(self, controller, M, A=None, params=None):
        """One _step_reference per row, in one C call (iwp_<precision>_batch_step_measured_<controller>):
        for each row a fresh state primed with q_prev = M[i, 0:2] and velocity estimates M[i, 2:4],
        adaptive estimate A[i], then step_reference(q1 = M[i, 4], q2 = M[i, 5], ref = M[i, 6:9]).
        Returns the dict of batch_step_full plus V (n, 2), the velocity estimates after the step."""
        kind = self.kind(controller)
        params = self._own(kind, params)
        M, A, out = self._batch_inputs(kind, "batch_step_measured", M, 9, A)
        out["V"] = np.zeros((M.shape[0], 2), dtype=kind.np_real)
        return self._batch_call(kind, kind.batch_measured, "batch_step_measured", params, M, A, out,
                                extra=(self._ptr(kind, out["V"]),))

    def params_from_config(self, controller, cfg, *, controllers=None, **overrides):
        """The params of controller for another config (a Config or a path) than the one the library
        was generated from: every field from that config's defaults (codegen.controllers), then
        overrides. `controllers` (name -> Controller of that config) saves building them again. The
        struct layout and the kernels must be the same (the same number of NNC neurons, the same
        model_based.sign_argument), else ValueError."""
        cfg = _load_cfg(cfg)
        kind = self.kind(controller)
        if controllers is None:
            controllers = {c.name: c for c in controllers_module.all_controllers(cfg)}
        theirs = controllers[controller]
        ours = [(p.name, p.size) for p in kind.controller.params]
        if [(p.name, p.size) for p in theirs.params] != ours:
            raise ValueError(f"params_from_config: {kind.prefix}_params of {cfg.source} "
                             f"have another layout than the library's ({ours}): run make generate "
                             "CONFIG=<that config>")
        if theirs is not kind.controller and theirs.kernels != kind.controller.kernels:
            raise ValueError(f"params_from_config: {kind.prefix} of {cfg.source} has other kernels than the "
                             "library's (e.g. another model_based.sign_argument): run make generate "
                             "CONFIG=<that config>")
        values = {p.name: (p.default[0] if p.size == 1 else p.default) for p in theirs.params}
        values.update(overrides)
        return self.params(controller, **values)

    # the plant
    def plant_derivative(self, theta, gravity, x, tau):
        """x' = f(x, tau) for x = [q1, q2, q1', q2'], from iwp_plant_f64_derivative."""
        theta = np.ascontiguousarray(theta, dtype=np.float64)
        x = np.ascontiguousarray(x, dtype=np.float64)
        if theta.shape != (5,) or x.shape != (4,):
            raise ValueError("plant_derivative: theta must have 5 entries and x 4")
        xdot = np.zeros(4)
        self.derivative_fn(theta.ctypes.data_as(_PD), float(gravity), x.ctypes.data_as(_PD), float(tau),
                           xdot.ctypes.data_as(_PD))
        return xdot

    def encoder(self, angle, counts, phase=0.0):
        """The angle an encoder with `counts` counts per revolution reports (iwp_plant_f64_encoder)."""
        return float(self.encoder_fn(*validate.encoder(angle, counts, phase)))


def _as_real(value, precision):
    return float(np.float32(value)) if precision.ctype == "float" else float(value)


def load(precision="f64", build_dir=None, *, root=None, config=None):
    """Load build/libiwp_<precision>.so (or <build_dir>/libiwp_<precision>.so) and check it.

    root: the repository (default: this checkout) whose generated/manifest.json lists the hashed
    sources; config: the config generated/ was made from (default: the one the manifest records)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision: expected one of {', '.join(PRECISIONS)}, got {precision!r}")
    root = Path(root) if root is not None else REPO_ROOT
    manifest = read_manifest(root)
    if build_dir is not None:
        path = Path(build_dir) / f"libiwp_{precision}.so"
    else:
        path = root / manifest["libraries"][precision]["shared"]
    if not path.is_file():
        raise LibraryError(f"{path} not found: run make generate (it builds the libraries with make -C generated)")
    expected = sources_hash(root, manifest["hashed_sources"])
    controllers = _resolve_config(root, manifest, config)
    try:
        dll = ctypes.CDLL(str(path))
    except OSError as error:
        raise LibraryError(f"{path} cannot be loaded ({error}): run make generate") from None
    bits_name = f"iwp_{precision}_precision_bits"
    if not hasattr(dll, bits_name):
        other = [p for p in PRECISIONS if p != precision and hasattr(dll, f"iwp_{p}_precision_bits")]
        found = f"it is a {other[0]} library" if other else "it is not an iwp library"
        raise LibraryError(f"{path}: expected a {precision} library but it has no {bits_name} ({found})")
    bits = getattr(dll, bits_name)
    bits.restype, bits.argtypes = ctypes.c_int, []
    want_bits = 32 if precision == "f32" else 64
    if bits() != want_bits:
        raise LibraryError(f"{path}: {bits_name}() is {bits()}, expected {want_bits}: wrong precision")
    hash_fn = getattr(dll, f"iwp_{precision}_sources_hash", None)
    if hash_fn is None:
        raise LibraryError(f"{path} has no iwp_{precision}_sources_hash: run make generate")
    hash_fn.restype, hash_fn.argtypes = ctypes.c_char_p, []
    built = hash_fn().decode("ascii")
    if built != expected:
        raise LibraryError(f"{path} is stale: built from sources with sha256 {built}, the current sources have "
                           f"sha256 {expected}: run make generate")
    return Library(dll, path, precision, controllers, built)
