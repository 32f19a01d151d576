"""The simulator of any plant through ctypes (c_runtime/plant_sim.hpp, plant_runner.cpp), sized by
the plant's plant.spec.json: open loops and closed loops, one C call per run or per batch.

    sim = plant_sim.load(kit)                        # kit/plant.spec.json, kit/build/lib<prefix>f64.so
    opt = sim.options(theta=..., x0=(0, 0, 0, 0), period=1e-3, counts=None)   # None: ideal angles
    out = sim.open_loop(opt, tau)                    # t (n,), q, dq (n, NQ), qm (n, NENC)
    many = sim.open_loop_many([opt, ...], taus)      # (runs, n, ...): one C call for the batch
    log = sim.run("pid", opt, n_steps, params)       # closed loop (a kit with controllers)
    logs = sim.run_many("pid", [opt, ...], n_steps, [params, ...])

The structs come from codegen/sim_abi.py's declaration resolved for the plant (sim_abi.sim_structs),
the option rules from the same table (checked here before the call and again in C), the
controllers' params from their spec JSON (simulation/structs.structures). No SymPy, no CasADi.
The IWP's binding (simulation/binding.py) keeps its own module: its ABI predates this one.
"""
import ctypes
import json
import math
from pathlib import Path

import numpy as np

from codegen import sim_abi

from . import structs
from .kit_files import LibraryError
from .sim_options import _holds

PD = ctypes.POINTER(ctypes.c_double)
PL = ctypes.POINTER(ctypes.c_long)
_CTYPES = structs.SIM_CTYPES  # the C types of sim_abi's fields, one table with the IWP binding's
_RULES = {name: _holds(rule) for name, rule in sim_abi.OPTION_RULES.items()}


def _ctype(ctype, count):
    base = ctype.removesuffix(" *")
    t = _CTYPES[base] if base == ctype else ctypes.POINTER(_CTYPES[base])
    return t * count if count > 1 else t


def structures(shape):
    """{struct C name: ctypes structure} of the plant's simulator ABI (sim_abi.sim_structs)."""
    return {name: type(name, (ctypes.Structure,), {"_fields_": [(f, _ctype(t, n)) for f, t, n in fields]})
            for name, fields in sim_abi.sim_structs(shape)}


def library_name(plant_spec):
    return f"lib{plant_spec['c_prefix']}f64.so"


class PlantSimulator:
    """One loaded plant simulator library and its plant.spec.json."""

    def __init__(self, dll, path, plant_spec, controller_specs=()):
        self.path = Path(path)
        self.plant = plant_spec
        self.shape = sim_abi.PlantShape.of_spec(plant_spec)
        self.dims = dict(plant_spec["dims"])
        p = self.shape.c_prefix
        types = structures(self.shape)
        self.Options, self.Log, self.Summary = (types[f"{p}{s}"] for s in ("sim_options", "sim_log", "sim_summary"))
        self._dll = dll
        self._open = self._bind(f"{p}open_loop_run", [ctypes.POINTER(self.Options), PD, ctypes.c_long, PD, PD, PD])
        self._open_batch = self._bind(f"{p}open_loop_batch", [ctypes.POINTER(self.Options), ctypes.c_long, PD,
                                                              ctypes.c_long, PD, PD, PD, PL])
        self._mass = getattr(dll, f"{p}plant_f64_mass_matrix", None)
        if self._mass is not None:
            self._mass.restype, self._mass.argtypes = None, [PD, PD, PD]
        self._mass_grid = _configuration_grid(plant_spec)
        self.controllers = {}
        for spec in controller_specs:
            Params, _state, _output = structs.structures(spec)
            tag = f"{p}{spec['precision']}"
            run = self._bind(f"{tag}_run_{spec['controller']}", [ctypes.POINTER(self.Options),
                                                                  ctypes.POINTER(Params), ctypes.c_long,
                                                                  ctypes.POINTER(self.Log)])
            batch = self._bind(f"{tag}_run_batch_{spec['controller']}",
                               [ctypes.POINTER(self.Options), ctypes.POINTER(Params), ctypes.c_long, ctypes.c_long,
                                ctypes.c_long, ctypes.POINTER(self.Log), ctypes.POINTER(self.Summary), PL])
            self.controllers[(spec["controller"], spec["precision"])] = (spec, Params, run, batch)

    def _bind(self, name, argtypes):
        try:
            fn = getattr(self._dll, name)
        except AttributeError:
            raise LibraryError(f"{self.path} has no symbol {name}: rebuild the plant's simulator") from None
        fn.restype, fn.argtypes = ctypes.c_long, argtypes
        return fn

    # --- options ------------------------------------------------------------------------------
    def options(self, *, theta, x0, period, counts=None, phase=None, substeps=1, t0=0.0, coulomb=None,
                **constants):
        """The run's options as the plant's sim_options, checked by codegen/sim_abi.py's rules and the
        plant's theta intervals (a ValueError naming the option). counts: {channel: counts per
        revolution (or metre)}, None for ideal measurement; constants: the plant's (e.g. gravity),
        default their declared values."""
        s, nq, nenc = self.shape, self.dims["NQ"], self.dims["NENC"]
        ideal = counts is None
        if not ideal and set(counts) != set(s.channels):
            raise ValueError(f"options: counts: expected one entry per channel {list(s.channels)}, got {sorted(counts)}")
        unknown = set(constants) - set(s.constants)
        if unknown:
            raise ValueError(f"options: unknown option(s) {sorted(unknown)}; the plant's constants: {list(s.constants)}")
        values = {"theta": theta, "x0": x0, "period": period, "t0": t0,
                  "encoder_phase": (0.0,) * nenc if phase is None else phase,
                  "coulomb": (0.0,) * nq if coulomb is None else coulomb}
        for k in self.plant["constants"]:
            name = k["config_key"].rsplit(".", 1)[-1]
            values[name] = constants.get(name, k["value"])
        values.update(delay=0.0, jitter=0.0)  # the disturbances: iwp_sim.hpp's only (sim_abi.DISTURBANCES)
        for c in s.channels:
            values[f"{c}_counts"] = 0.0 if ideal else counts[c]
            values[f"{c}_noise"] = 0.0
        opt = self.Options()
        for key, entries, rule in sim_abi.real_options(s):
            value = np.asarray(values[key], dtype=float)
            if value.shape != ((entries,) if entries else ()):
                raise ValueError(f"options: {key}: expected {entries or 'one'} number(s), got {values[key]!r}")
            ok = _RULES[rule](value, not ideal)
            if not np.all(ok):
                raise ValueError(f"options: {key}: expected {sim_abi.OPTION_RULES[rule].what}, got {values[key]!r}")
            if entries:
                getattr(opt, key)[:] = [float(v) for v in value]
            else:
                setattr(opt, key, float(value))
        for t, value in zip(self.plant["theta"], opt.theta):
            low, high = t["interval"]
            if not low <= value <= high:
                raise ValueError(f"options: theta {t['symbol']['name']} = {value!r}: expected in [{low}, {high}] "
                                 f"{t['unit']} ({t['config_key']} of plant.spec.json)")
        self._check_mass(opt.theta)
        if not isinstance(substeps, int) or isinstance(substeps, bool) or substeps < sim_abi.SUBSTEPS_MIN:
            raise ValueError(f"options: substeps: expected an integer >= {sim_abi.SUBSTEPS_MIN}, got {substeps!r}")
        opt.substeps, opt.ideal_measurement = substeps, 1 if ideal else 0
        return opt

    def _check_mass(self, theta):
        """ValueError unless M(q) is positive definite (Cholesky) at every q of the configuration
        grid: else the plant's accelerations are not those of a mechanical system (theta6^2 >=
        theta1 theta5 for the Furuta pendulum), and the LDL^T of the kernel divides by a pivot <= 0."""
        if self._mass is None:
            return
        nq = self.dims["NQ"]
        th = np.ascontiguousarray(theta[:], dtype=np.float64)
        mass = np.zeros(nq * nq)
        for q in self._mass_grid:
            self._mass(th.ctypes.data_as(PD), q.ctypes.data_as(PD), mass.ctypes.data_as(PD))
            try:
                np.linalg.cholesky(mass.reshape(nq, nq))
            except np.linalg.LinAlgError:
                raise ValueError(f"options: theta = {list(th)}: M(q) is not positive definite at q = {list(q)} "
                                 f"(M = {mass.reshape(nq, nq).tolist()}): not a mechanical plant") from None

    # --- open loop ----------------------------------------------------------------------------
    def open_loop(self, opt, tau):
        """The plant from opt.x0 under the held inputs tau (one C call): t, q, dq, qm."""
        out = self.open_loop_many([opt], np.asarray(tau, dtype=float).reshape(1, -1))
        return {k: v[0] for k, v in out.items()}

    def open_loop_many(self, opts, tau):
        """Runs i = 0 .. len(opts)-1 under tau[i] (runs x n), in one C call: arrays (runs, n, ...)."""
        tau = np.ascontiguousarray(tau, dtype=np.float64)
        runs = len(opts)
        if tau.ndim != 2 or tau.shape[0] != runs:
            raise ValueError(f"open_loop_many: tau: expected ({runs}, n_steps) inputs, got shape {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise ValueError("open_loop_many: tau: expected finite inputs")
        n, nq, nenc = tau.shape[1], self.dims["NQ"], self.dims["NENC"]
        options = (self.Options * runs)(*opts)
        out = {"q": np.zeros((runs, n, nq)), "dq": np.zeros((runs, n, nq)), "qm": np.zeros((runs, n, nenc))}
        codes = np.zeros(runs, dtype=np.int64)
        self._open_batch(options, runs, tau.ctypes.data_as(PD), n, *(out[k].ctypes.data_as(PD) for k in ("q", "dq", "qm")),
                         codes.ctypes.data_as(PL))
        if np.any(codes != n):
            bad = int(np.flatnonzero(codes != n)[0])
            raise ValueError(f"open_loop_many: run {bad}: the simulator rejected its options (returned {codes[bad]})")
        out["t"] = np.array([o.t0 + o.period * np.arange(n) for o in opts])
        return out

    # --- closed loop --------------------------------------------------------------------------
    def _controller(self, controller, precision):
        try:
            return self.controllers[(controller, precision)]
        except KeyError:
            raise ValueError(f"no closed loop for {controller!r} in {precision}; the library has "
                             f"{sorted(self.controllers)}") from None

    def default_params(self, controller, precision="f64"):
        spec, Params, _run, _batch = self._controller(controller, precision)
        params = Params()
        fn = getattr(self._dll, f"{spec['prefix']}_default_params")
        fn.restype, fn.argtypes = None, [ctypes.POINTER(Params)]
        fn(ctypes.byref(params))
        return params

    def run(self, controller, opt, n_steps, params=None, precision="f64"):
        """One closed loop of n_steps periods in one C call: t, q, dq (n, NQ), qd, y, tau, status."""
        out = self.run_many(controller, [opt], n_steps, None if params is None else [params], precision, logs=True)
        return {k: v[0] for k, v in out.items() if k != "codes"}

    def run_many(self, controller, opts, n_steps, params=None, precision="f64", logs=True, window=(0.0, math.inf)):
        """len(opts) closed loops in one C call (params: one per run, or None for the defaults);
        logs: the per-period arrays (runs, n, ...), else the summary only (e1_max, window RMS)."""
        spec, Params, _run, batch = self._controller(controller, precision)
        runs, n, nq = len(opts), int(n_steps), self.dims["NQ"]
        params = [self.default_params(controller, precision)] * runs if params is None else list(params)
        if len(params) != runs:
            raise ValueError(f"run_many: params: expected {runs} (one per run), got {len(params)}")
        options, param_array = (self.Options * runs)(*opts), (Params * runs)(*params)
        out, log = {}, None
        if logs:
            out = {"t": np.zeros((runs, n)), "q": np.zeros((runs, n, nq)), "dq": np.zeros((runs, n, nq)),
                   "qd": np.zeros((runs, n)), "y": np.zeros((runs, n)), "tau": np.zeros((runs, n)),
                   "status": np.zeros((runs, n), dtype=np.uint32)}
            log = self.Log()
            for name in ("t", "q", "dq", "qd", "y", "tau"):
                setattr(log, name, out[name].ctypes.data_as(PD))
            log.status = out["status"].ctypes.data_as(ctypes.POINTER(ctypes.c_uint32))
        summary = self.Summary()
        summary.window[:] = [float(window[0]), min(float(window[1]), 1e300)]
        y_window, tau_window = np.zeros((runs, n)), np.zeros((runs, n))
        counts, e1_max = np.zeros(runs, dtype=np.int64), np.zeros(runs)
        peak, saturated, faults = np.zeros(runs), np.zeros(runs, dtype=np.int64), np.zeros(runs, dtype=np.int64)
        finite = np.zeros(runs, dtype=np.uint8)
        summary.y_window, summary.tau_window = y_window.ctypes.data_as(PD), tau_window.ctypes.data_as(PD)
        summary.window_count, summary.e1_max = counts.ctypes.data_as(PL), e1_max.ctypes.data_as(PD)
        setattr(summary, f"{self.shape.actuated_channel}_speed_peak", peak.ctypes.data_as(PD))
        summary.saturated, summary.faults = saturated.ctypes.data_as(PL), faults.ctypes.data_as(PL)
        summary.finite = finite.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8))
        codes = np.zeros(runs, dtype=np.int64)
        batch(options, param_array, 1, runs, n, None if log is None else ctypes.byref(log), ctypes.byref(summary),
              codes.ctypes.data_as(PL))
        if np.any(codes != n):
            bad = int(np.flatnonzero(codes != n)[0])
            what = "parameters" if codes[bad] == structs.RUN_BAD_PARAMS else "options"
            raise ValueError(f"run_many: run {bad}: the simulator rejected its {what} (returned {codes[bad]})")
        rms = np.array([math.sqrt(float(np.mean(y_window[i, :counts[i]] ** 2))) if counts[i] else math.nan
                        for i in range(runs)])
        tau_rms = np.array([math.sqrt(float(np.mean(tau_window[i, :counts[i]] ** 2))) if counts[i] else math.nan
                            for i in range(runs)])
        out.update(codes=codes, e1_rms=rms, tau_rms=tau_rms, e1_max=e1_max, actuated_speed_peak=peak,
                   saturated=saturated, faults=faults, finite=finite.astype(bool))
        return out


GRID_POINTS = 48  # per coordinate M depends on, over one revolution


def _configuration_grid(plant_spec):
    """q at which the options' check evaluates M: GRID_POINTS angles over [-pi, pi) for each
    coordinate whose symbol M's entries name (read from plant.spec.json's text), 0 for the others."""
    import itertools
    import re
    names = [c["q"]["name"] for c in plant_spec["coordinates"]]
    text = " ".join(e for row in plant_spec["dynamics"]["mass_matrix"] for e in row)
    used = [i for i, n in enumerate(names) if re.search(rf"\b{re.escape(n)}\b", text)]
    angles = -math.pi + 2 * math.pi * np.arange(GRID_POINTS) / GRID_POINTS
    grid = []
    for values in itertools.product(angles, repeat=len(used)):
        q = np.zeros(len(names))
        q[used] = values
        grid.append(q)
    return grid or [np.zeros(len(names))]


def load(library, plant_spec, controller_specs=()):
    """The PlantSimulator of the shared library at `library` for the plant.spec.json at
    `plant_spec` (a path or its parsed dict); controller_specs: the <ctrl>.spec.json (paths or
    dicts) whose closed loops the library exports."""
    spec = plant_spec if isinstance(plant_spec, dict) else json.loads(Path(plant_spec).read_text())
    controllers = [c if isinstance(c, dict) else json.loads(Path(c).read_text()) for c in controller_specs]
    path = Path(library)
    if not path.is_file():
        raise LibraryError(f"{path} not found: build the plant's simulator ({library_name(spec)})")
    try:
        dll = ctypes.CDLL(str(path))
    except OSError as error:
        raise LibraryError(f"{path} cannot be loaded ({error})") from None
    return PlantSimulator(dll, path, spec, controllers)
