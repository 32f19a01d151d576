"""Many closed-loop runs on every core: `run_many`.

    from simulation import batch, binding
    lib = binding.load("f64")
    opts = binding.sim_options_from_config("configs/paper.toml")
    params = [lib.params("rac", kp=kp) for kp in (8.0, 10.0, 12.0)]
    out = batch.run_many(lib, "rac", params, opts, 10_000, seeds=[0, 1, 2])
    out["e1_rms"]                      # (3,) numpy array, one entry per run

Each run is one `lib.run` (one C call, which ctypes makes with the GIL released), so Python
threads run the C side by side: a ThreadPoolExecutor with one thread per core hands out runs, and
every result lands at its run's index, so the arrays do not depend on the number of threads or on
the order the runs finish in. Threads rather than processes: the runs share the loaded library and
nothing is pickled; the Python left per run (checking the inputs, reducing the log) is a few
percent of the C run.

Per run i: params[i] (or the one params for every run), options[i] (or the one options dict), and,
when seeds are given, encoder phases drawn from numpy.random.default_rng(seeds[i]) (two uniforms
in [0, 1): pendulum, wheel) in place of options' encoder_phase. `reduce(log) -> dict of numbers`
turns each log into a row (default: simulation.experiment.metrics, the Table 2 metrics:
e1_rms, tau_rms, e1_max, wheel_speed_peak, saturated_fraction, faults, finite); the result is a
dict of (N,) arrays. reduce=None keeps whole logs instead: a dict of (N, n_steps, ...) arrays.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor, as_completed

import numpy as np


def default_workers():
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def phases_from_seed(seed):
    """Encoder phase offsets (pendulum, wheel) in [0, 1) counts for one run's seed."""
    u = np.random.default_rng(int(seed)).uniform(0.0, 1.0, size=2)
    return float(u[0]), float(u[1])


def table_metrics(log):
    """The per-run Table 2 metrics of simulation.experiment (scalars only)."""
    from . import experiment
    m = experiment.metrics(log)
    m.pop("adaptive_peak")
    return m


def _per_run(value, n, name, single):
    """value as a list of n entries: `single(value)` tells one shared value from a sequence."""
    if single(value):
        return [value] * n
    values = list(value)
    if len(values) != n:
        raise ValueError(f"run_many: {name}: expected one value or {n}, got {len(values)}")
    return values


def run_many(lib, controller, params, options, n_steps, *, seeds=None, reduce=table_metrics,
             workers=None, progress=None):
    """N closed-loop runs of `controller` on lib, on `workers` threads (default: every core).

    params: one params struct of lib for controller (or None: the defaults) or a sequence of N;
    options: one options dict of lib.run or a sequence of N; seeds: None or N integers (each run's
    encoder phases, see the module docstring); N is the length of whichever is a sequence (they
    must agree). progress: None or progress(k), called after every k finished runs (from the
    calling thread). Returns a dict of numpy arrays indexed by run (see the module docstring).
    Invalid inputs raise ValueError from lib.run naming the run."""
    kind = lib.kind(controller)
    lengths = {}
    if seeds is not None:
        lengths["seeds"] = len(seeds)
    if not (params is None or isinstance(params, kind.Params)):
        lengths["params"] = len(params)
    if not isinstance(options, dict):
        lengths["options"] = len(options)
    if not lengths:
        raise ValueError("run_many: give a sequence of params, options or seeds (one entry per run)")
    if len(set(lengths.values())) > 1:
        raise ValueError(f"run_many: the sequences have different lengths: {lengths}")
    n = next(iter(lengths.values()))
    params = _per_run(params, n, "params", lambda v: v is None or isinstance(v, kind.Params))
    options = _per_run(options, n, "options", lambda v: isinstance(v, dict))
    if seeds is not None:
        options = [{**o, "encoder_phase": phases_from_seed(s)} for o, s in zip(options, seeds)]
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"run_many: workers: expected an integer >= 1, got {workers}")
    rows = [None] * n

    def one(i):
        try:
            log = lib.run(controller, options[i], n_steps, params[i])
        except ValueError as error:
            raise ValueError(f"run_many: run {i}: {error}") from None
        rows[i] = reduce(log) if reduce is not None else log

    if workers == 1 or n <= 1:
        for i in range(n):
            one(i)
            if progress is not None:
                progress(1)
    else:
        _threaded(one, n, min(workers, n), progress)
    return _stack(rows)


def _threaded(one, n, workers, progress):
    """one(i) for every i < n on `workers` threads; the first error cancels what has not started."""
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(one, i) for i in range(n)]
        try:
            for future in as_completed(futures):
                future.result()
                if progress is not None:
                    progress(1)
        except BaseException:
            for future in futures:
                future.cancel()
            raise


def _stack(rows):
    if not rows:
        return {}
    keys = list(rows[0])
    return {k: np.array([r[k] for r in rows]) for k in keys}
