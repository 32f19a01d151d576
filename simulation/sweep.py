"""`iwp sweep`: a Monte-Carlo robustness study of the controllers, on local cores or a Dask cluster.

    from simulation import sweep, sweep_spec
    study = sweep_spec.load_sweep("configs/sweeps/robustness.toml", runs=1000)
    dataset = sweep.run_sweep(study, "results/sweep")     # the dataset results/sweep/runs/

What a run is: sample i of the sweep's design (simulation.sweep_design, from the sweep's seed)
applied to its base config, on one controller; every sample runs on every controller of the sweep
(paired: the same plant, encoders and V for each). One row per run: `run` (the sample),
`controller`, the sampled inputs (one column per input, the value the run used), the outcomes of
simulation.experiment.metrics (e1 RMS and max over 5-10 s, tau RMS, the share of periods
saturated, the peak wheel speed, the number of faulted periods, whether every signal stayed
finite) and the verdict (sweep_spec.VERDICTS, thresholds from the sweep file).

Where it runs: the samples are cut into chunks of `chunk` samples (one task, one part file).
A task carries only its run range: run_range draws the chunk's samples, builds its params, runs
them (simulation.batch.run_many) and writes its own part into DIR/runs/ (on a cluster the output
folder must be one the workers see, e.g. a shared file system). Locally the chunks run one after
another, each on every core; with a scheduler address each chunk is one Dask task
(dask.distributed, the `[cluster]` extra) on one worker thread, which loads the library the task
names (library_location: its own checkout's build, or the client's kit) and refuses to run when
its sources hash is not the client's. The parts go to DIR/runs or to the `dataset` folder or
fsspec URL (simulation.sweep_table). The client keeps a bounded
window of tasks in flight (WINDOW_PER_THREAD per worker thread), lets go of each future as soon as
its part is written, and so holds O(window) state whatever the number of runs; a lost worker costs
only the tasks it had in flight. Task keys name everything a part depends on (the sweep's
settings, inputs and verdict, the base config's values, the library's sources hash, the precision,
the format, the output folder and the run range): two sweeps on one scheduler never share a task.
A run depends only on its own inputs, so the rows are the same wherever and in whatever order
they ran.

Files in the output folder: sweep.json (what the sweep is: file hash, base config hash, runs,
seed, sampling, chunk, library hash; when finished also `complete`, the dashboard address of a
cluster and per worker its chunks, runs and seconds), chunks.csv (one line per finished chunk:
run range, worker, wall, CPU and C seconds) and runs/ (simulation.sweep_table: the part files, a
Parquet or CSV dataset); `iwp sweep` (simulation.sweep_study) adds the boundaries and the report.
An interrupted sweep resumes:
the same command finds sweep.json and the finished parts and runs only the rest; a larger --runs
extends a finished sweep (its first samples are kept: samplings "sobol" and "random"); a
finished sweep runs nothing; a folder holding another sweep is refused.
"""
from __future__ import annotations

import collections
import functools
import hashlib
import json
import math
import os
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np

from . import batch, binding, experiment, sweep_design, sweep_table
from .kit_files import REPO_BUILD, REPO_KIT
from .sweep_spec import OUTCOMES, Sweep, SweepError

FORMATS = sweep_table.FORMATS
CONNECT_TIMEOUT = 20.0  # s to reach a Dask scheduler
WINDOW_PER_THREAD = 2   # tasks in flight per worker thread: one running, one queued behind it
CHUNK_LOG = "chunks.csv"
LOW_LEVEL_LOG = 10      # messages a Dask client keeps of what it sent (its default 1000: each task's pickled args)


# --- Runs ------------------------------------------------------------------------------------

_BASE_FIELDS = {}  # a worker's cache: (base config's values, library sources, precision, controllers) -> fields


def _base_fields(study, lib):
    """Every params field of each controller, from the base config (lib's layout); built once per
    worker and base config (every chunk of a sweep needs the same; nothing mutates them)."""
    cfg = study.base
    if hasattr(lib, "config_fields"):  # a model plant's library (simulation/plant_sweep.py)
        return {c: lib.config_fields(cfg, c) for c in study.settings.controllers}
    key = (json.dumps(cfg.to_dict(include_source=False), sort_keys=True, default=repr), lib.sources_hash,
           lib.precision, tuple(study.settings.controllers))  # the values, not the file's hash: a base may be edited
    if key not in _BASE_FIELDS:
        if len(_BASE_FIELDS) > 8:
            _BASE_FIELDS.clear()
        _BASE_FIELDS[key] = {c: binding.struct_to_dict(experiment.config_params(lib, cfg, c))
                             for c in study.settings.controllers}
    return _BASE_FIELDS[key]


# the options whose effect draws random numbers from the run's seed (iwp_sim.hpp)
RANDOM_OPTIONS = ("pendulum_noise", "wheel_noise", "jitter")


def _set(target, key, index, value):
    """target[key] = value, or its entry `index` (a tuple becomes a list, then a tuple again)."""
    if index is None:
        target[key] = value
        return
    entries = list(target[key])
    entries[index] = value
    target[key] = tuple(entries) if isinstance(target[key], tuple) else np.array(entries)


def _v_of_seed(cfg, seed):
    """params.v for V drawn with `seed` (experiment.input_weights(cfg, i) draws with nnc.seed + i - 1)."""
    return np.array(experiment.flatten_v(experiment.input_weights(cfg, int(seed) - cfg.nnc.seed + 1)))


def jobs(study: Sweep, lib, runs):
    """The settings of every (sample, controller) of the samples `runs` (a range), as plain
    dicts: run, controller, options (lib.run's), fields (every params field: a mapping), base (the
    base config's fields, one dict per controller), changed (the names of the fields an input moved
    off base) and inputs (the sample). Each input goes where its sweep_spec.Input says: an option of
    the run or a params field."""
    study = study.for_library(lib)
    return jobs_from_values(study, lib, runs, sweep_design.sample(study, runs.start, runs.stop))


def run_seed(sweep_seed, run):
    """The seed of run `run`'s random disturbances (encoder noise, jitter: iwp_sim_options.seed): a
    function of the sweep's seed and the run's index only, so a run draws the same noise on any
    worker, in any chunk, and for every controller of its sample (paired)."""
    digest = hashlib.sha256(f"iwp-sweep-run-seed:{int(sweep_seed)}:{int(run)}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def jobs_from_values(study: Sweep, lib, runs, samples):
    """jobs() of given input values: samples[column][k] is the value of run runs[k]."""
    study = study.for_library(lib)
    cfg = study.base
    base_options = lib.base_options(cfg) if hasattr(lib, "base_options") else binding.sim_options_from_config(cfg)
    base_fields = _base_fields(study, lib)
    drawn = any(item.option in RANDOM_OPTIONS for item, _ in study.inputs)  # runs that need their own seed
    out = []
    untouched = {c: not any(item.field is not None and item.controller in (None, c) for item, _ in study.inputs)
                 for c in study.settings.controllers}  # these controllers' runs share one fields dict
    for k, i in enumerate(runs):
        value = {item.column: samples[item.column][k] for item, _ in study.inputs}
        options = dict(base_options)
        for item, _ in study.inputs:
            if item.option is not None:
                _set(options, item.option, item.index, float(value[item.column]))
        if drawn:
            options["seed"] = run_seed(study.settings.seed, i)
        for controller in study.settings.controllers:
            base = base_fields[controller]
            if untouched[controller]:
                out.append({"run": int(i), "controller": controller, "options": options,
                            "fields": base, "base": base, "changed": (), "inputs": value})
                continue
            fields = collections.ChainMap({}, base)  # reads fall through to base, writes stay in the run's own
            for item, _ in study.inputs:
                if item.field is None or item.controller not in (None, controller):
                    continue
                x = value[item.column]
                if item.key == "nnc.v_seed":
                    fields["v"] = _v_of_seed(cfg, x)
                else:
                    _set(fields, item.field, item.index, float(x))
            out.append({"run": int(i), "controller": controller, "options": options, "fields": fields,
                        "base": base, "changed": tuple(fields.maps[0]), "inputs": value})
    return out


@functools.lru_cache(maxsize=4)
def _library(precision, where=None):
    """A worker's library: this checkout's build (where None) or (kit folder, build folder) of
    library_location."""
    if where is None:
        return binding.load(precision)
    kit, build = where
    return binding.load(precision, build, kit=kit)


def library_location(lib):
    """What a task names for a worker to load the client's library: None for this checkout's build
    (each worker loads its own checkout's, wherever it is), else the client's kit and build folders
    (`iwp sweep --kit DIR --scheduler ...`: the workers load that kit's library, so the kit must be
    on a file system they see, as the output folder)."""
    path = getattr(lib, "path", None)  # a model plant's library (plant_sweep) has none: the workers' own
    if lib.kit is None or path is None or (Path(lib.kit).resolve() == REPO_KIT
                                           and path.parent.resolve() == REPO_BUILD):
        return None
    return str(Path(lib.kit).resolve()), str(path.parent.resolve())


class _TimedLibrary:
    """A library whose run_batch calls add up their CPU time (thread_time: the C's own time, per
    calling thread) into c_seconds (run_chunk adds the CPU time inside batch.run_many, the C and
    run_many's own Python, into batch_seconds); every other attribute is the library's."""

    def __init__(self, lib):
        self._lib, self.c_seconds, self.batch_seconds, self._lock = lib, 0.0, 0.0, threading.Lock()

    def __getattr__(self, name):
        return getattr(self._lib, name)

    def run_batch(self, *args, **kwargs):
        start = time.thread_time()
        try:
            return self._lib.run_batch(*args, **kwargs)
        finally:
            with self._lock:
                self.c_seconds += time.thread_time() - start


def _params(lib, controller, job, made):
    """The params struct of a job: a copy of the base config's struct (built and checked once per
    chunk, kept in `made` by the base dict's id) with only the changed fields checked and replaced
    (checking every field of every run was most of a chunk's Python)."""
    base = job.get("base")
    if base is None or base is job["fields"]:
        return lib.params(controller, **job["fields"])
    if id(base) not in made:
        made[id(base)] = lib.params(controller, **base)
    checked = lib.params(controller, **{name: job["fields"][name] for name in job["changed"]})
    params = type(made[id(base)]).from_buffer_copy(made[id(base)])
    for name in job["changed"]:
        setattr(params, name, getattr(checked, name))
    return params


def run_chunk(precision, chunk_jobs, n_steps, workers=None, progress=None, lib=None):
    """Run jobs (of jobs()) on `lib` (default: the library of `precision`); returns (outcome rows
    in job order, the library's sources hash)."""
    lib = lib if lib is not None else _library(precision)
    rows = [None] * len(chunk_jobs)
    by_controller = {}
    for k, job in enumerate(chunk_jobs):
        by_controller.setdefault(job["controller"], []).append(k)
    for controller, ks in by_controller.items():
        made = {}  # one params struct per distinct fields dict (jobs() shares the untouched ones)
        params = []
        for k in ks:
            job = chunk_jobs[k]
            fields = job["fields"]
            if id(fields) not in made:
                made[id(fields)] = _params(lib, controller, job, made)
            params.append(made[id(fields)])
        if len(made) == 1:
            params = params[0]  # run_many: one params struct for every run
        options = [chunk_jobs[k]["options"] for k in ks]
        cpu = time.thread_time() if workers == 1 else time.process_time()
        if hasattr(lib, "run_outcomes"):  # a model plant's library: one C call per controller
            out = lib.run_outcomes(controller, params, options, n_steps)
        else:
            out = batch.run_many(lib, controller, params, options, n_steps, workers=workers, progress=progress)
        if isinstance(lib, _TimedLibrary):
            lib.batch_seconds += (time.thread_time() if workers == 1 else time.process_time()) - cpu
        for j, k in enumerate(ks):
            rows[k] = {name: out[name][j].item() for name in OUTCOMES}
    return rows, lib.sources_hash


def verdict(outcome, thresholds):
    """tracked / degraded / lost for one run's outcomes."""
    if (not outcome["finite"] or outcome["faults"] > 0 or not math.isfinite(outcome["e1_rms"])
            or outcome["e1_rms"] > thresholds.lost_e1_rms or outcome["e1_max"] > thresholds.lost_e1_max
            or over_speed(outcome, thresholds)):
        return "lost"
    return "tracked" if outcome["e1_rms"] <= thresholds.tracked_e1_rms else "degraded"


def over_speed(outcome, thresholds):
    """Whether the run's peak wheel speed is above the sweep's wheel_speed_limit (none: never)."""
    limit = thresholds.wheel_speed_limit
    return limit is not None and not outcome["wheel_speed_peak"] <= limit


def _table(study, chunk_jobs, rows):
    """Columns (schema order) of finished jobs."""
    cols = {name: [] for name, _ in sweep_table.schema(study)}
    for job, row in zip(chunk_jobs, rows):
        cols["run"].append(job["run"])
        cols["controller"].append(job["controller"])
        for item, _ in study.inputs:
            cols[item.column].append(job["inputs"][item.column].item())
        for k in OUTCOMES:
            cols[k].append(row[k])
        cols["verdict"].append(verdict(row, study.verdict))
    return cols


def _worker_name():
    """The Dask worker's name (its address unless `dask worker --name` gave one), else host:pid."""
    try:
        from distributed import get_worker
        worker = get_worker()
        return str(worker.name if worker.name is not None else worker.address)
    except (ImportError, ValueError):
        return f"local {socket.gethostname()}:{os.getpid()}"


def run_range(study: Sweep, start, stop, dataset, fmt, sources_hash, workers=1, lib=None, progress=None,
              library=None):
    """The unit of work of a local chunk and of a Dask task: draw samples start..stop-1, run them
    on every controller (`workers` threads), write their part into the folder `dataset`; returns
    what the chunk log records (run range, rows, worker, wall/CPU/C seconds, the sources hash).
    lib: the library (a task: None, the worker loads library_location's `library`). Raises
    SweepError, writing nothing, when the library is not built from sources_hash."""
    wall, cpu = time.perf_counter(), (time.thread_time() if workers == 1 else time.process_time())
    timed = _TimedLibrary(lib if lib is not None else _library(study.settings.precision, library))
    chunk_jobs = jobs(study, timed, range(start, stop))
    rows, sources = run_chunk(study.settings.precision, chunk_jobs, study.base.timing.steps, workers=workers,
                              progress=progress, lib=timed)
    if sources != sources_hash:
        raise SweepError(f"a worker ({_worker_name()}) ran a library built from other sources (sha256 {sources}, "
                         f"the client's {sources_hash}): build the same sources on every worker")
    kinds = sweep_table.schema(study)
    sweep_table.write_table(_table(study, chunk_jobs, rows), sweep_table.join(dataset, sweep_table.part_name(start, stop, fmt)),
                            fmt, kinds)
    return {"start": start, "stop": stop, "rows": len(rows), "worker": _worker_name(),
            "seconds": time.perf_counter() - wall,
            "cpu_seconds": (time.thread_time() if workers == 1 else time.process_time()) - cpu,
            "c_seconds": timed.c_seconds, "batch_seconds": timed.batch_seconds, "sources": sources}


# --- Files -----------------------------------------------------------------------------------

def _manifest(study, fmt, sources_hash):
    s = study.settings
    return {"sweep_file": str(study.source), "sweep_sha256": study.content_hash,
            "base_config": os.path.normpath(study.base.source), "base_sha256": study.base.content_hash,
            "runs": s.runs, "seed": s.seed, "sampling": s.sampling, "chunk": s.chunk,
            "controllers": list(s.controllers), "precision": s.precision, "format": fmt,
            "library_sources_sha256": sources_hash, "complete": False}


_NOT_COMPARED = ("sweep_file", "base_config", "runs", "complete", "workers", "dashboard", "dataset", "chunk_log")


def _check_resume(path, manifest):
    """The manifest found in the folder; SweepError when it is another sweep, or this one with
    fewer runs, or with more runs of a design that depends on the total."""
    try:
        found = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise SweepError(f"{path}: unreadable ({error}): delete the folder or choose another --out") from None
    differ = [k for k in manifest if k not in _NOT_COMPARED and found.get(k) != manifest[k]]
    if differ:
        what = "; ".join(f"{k}: {found.get(k)!r} there, {manifest[k]!r} now" for k in differ)
        raise SweepError(f"{path.parent} holds another sweep ({what}): choose another --out or delete it")
    had, want = found.get("runs"), manifest["runs"]
    if not isinstance(had, int) or want < had:
        raise SweepError(f"{path.parent} holds {had!r} runs of this sweep, --runs asks for {want}: a sweep only "
                         "grows (its first runs are kept); choose another --out for fewer")
    if want > had and manifest["sampling"] not in sweep_design.EXTENDABLE:
        raise SweepError(f"{path.parent} holds {had} runs of this sweep; {want} cannot extend it: sampling "
                         f"{manifest['sampling']!r} draws every sample from the total (use one of "
                         f"{', '.join(sweep_design.EXTENDABLE)}) or choose another --out")
    return found


def _todo(done, runs, chunk):
    """The (start, stop) ranges of samples 0..runs-1 not in the finished parts `done` (sorted
    (start, stop) pairs), cut at multiples of chunk: a generator (no list of every chunk)."""
    edge = 0
    for start, stop in [*done, (runs, runs)]:
        a = edge
        while a < min(start, runs):
            b = min((a // chunk + 1) * chunk, start, runs)
            yield a, b
            a = b
        edge = max(edge, stop)


def task_digest(study, sources_hash, fmt, dataset):
    """sha256 of everything a chunk's part depends on, but its run range: the task key's content."""
    settings = study.spec.model_dump(mode="json")
    if study.settings.sampling in sweep_design.EXTENDABLE:  # sample i does not depend on the total
        settings["sweep"].pop("runs")
    settings["sweep"].pop("chunk")
    content = {"sweep": settings, "base": study.base.to_dict(include_source=False), "sources": sources_hash,
               "precision": study.settings.precision, "format": fmt,
               "dataset": str(dataset) if sweep_table.is_url(dataset) else str(Path(dataset).resolve())}
    return hashlib.sha256(json.dumps(content, sort_keys=True, default=repr).encode()).hexdigest()


class _ChunkLog:
    """chunks.csv (one line per finished chunk, appended and flushed as it finishes) and the
    per-worker totals of sweep.json: O(workers) in memory."""
    COLUMNS = ("start", "stop", "rows", "worker", "seconds", "cpu_seconds", "batch_seconds", "c_seconds")

    def __init__(self, path, workers):
        new = not path.exists()
        self.file = open(path, "a", newline="")
        if new:
            self.file.write(",".join(self.COLUMNS) + "\n")
        self.workers = workers

    def add(self, meta):
        self.file.write(",".join(str(meta[k]) if k != "worker" else json.dumps(meta[k]) for k in self.COLUMNS) + "\n")
        self.file.flush()
        w = self.workers.setdefault(meta["worker"], {"chunks": 0, "rows": 0, "seconds": 0.0, "cpu_seconds": 0.0,
                                                     "batch_seconds": 0.0, "c_seconds": 0.0,
                                                     "slowest_chunk_seconds": 0.0})
        w["chunks"] += 1
        w["rows"] += meta["rows"]
        for k in ("seconds", "cpu_seconds", "batch_seconds", "c_seconds"):
            w[k] = round(w[k] + meta[k], 3)
        w["slowest_chunk_seconds"] = round(max(w["slowest_chunk_seconds"], meta["seconds"]), 3)
        w["mean_chunk_seconds"] = round(w["seconds"] / w["chunks"], 3)

    def close(self):
        self.file.close()


# --- The sweep -------------------------------------------------------------------------------

class _Progress:
    """tqdm bar over the runs (rows) with an ETA; silent when disabled."""

    def __init__(self, total, initial, enabled, label):
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=initial, unit="run", desc=label, file=sys.stderr,
                            smoothing=0.1, dynamic_ncols=True)

    def __call__(self, k):
        if self.bar is not None:
            self.bar.update(k)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def write_json(path, data):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


def run_sweep(study: Sweep, out_dir, *, scheduler=None, workers=None, progress=True, fmt=None, lib=None,
              window=None, dataset=None):
    """Run (or resume, or extend) the sweep into out_dir; returns the dataset folder of every row
    (DIR/runs). See the module docstring; the report is simulation.sweep_study's. scheduler: a
    Dask scheduler address (or a dask.distributed Client); workers: local threads (default every core); fmt: "parquet" or "csv"
    (default parquet when pyarrow is installed); window: tasks in flight on a cluster (default
    WINDOW_PER_THREAD per worker thread); dataset: where the parts go (default out_dir/runs; a folder
    or an fsspec URL, e.g. file:///shared/sweep or s3://bucket/sweep: simulation.sweep_table).
    Raises SweepError for a folder of another sweep or a worker of another build."""
    fmt = fmt or sweep_table.default_format()
    if fmt not in FORMATS:
        raise SweepError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    lib = lib if lib is not None else binding.load(study.settings.precision)
    if lib.precision != study.settings.precision:
        raise SweepError(f"the sweep asks for {study.settings.precision} controllers, the library is {lib.precision}")
    study = study.for_library(lib)
    s = study.settings
    out = Path(out_dir)
    dataset = sweep_table.location(dataset) if dataset is not None else out / sweep_table.DATASET
    manifest = _manifest(study, fmt, lib.sources_hash)
    manifest_path = out / "sweep.json"
    found = _check_resume(manifest_path, manifest) if manifest_path.exists() else {}
    out.mkdir(parents=True, exist_ok=True)
    sweep_table.make_folder(dataset)
    finished = found.get("complete") and found.get("runs") == s.runs
    manifest["workers"] = found.get("workers", {})
    manifest["dataset"] = str(dataset)
    manifest["chunk_log"] = CHUNK_LOG  # every chunk's run range, worker and seconds; "workers" sums them
    if not finished:
        write_json(manifest_path, {**manifest, "runs": max(s.runs, found.get("runs", 0))})
        done = [(a, b) for a, b, _ in sweep_table.parts(dataset, fmt)]
        per_sample = len(s.controllers)
        bar = _Progress(s.runs * per_sample, sum(b - a for a, b in done) * per_sample, progress,
                        f"sweep {study.source.stem}")
        log = _ChunkLog(out / CHUNK_LOG, manifest["workers"])

        def finish(meta):
            log.add(meta)
            bar(meta["rows"])

        todo = _todo(done, s.runs, s.chunk)
        try:
            if scheduler is None:
                for a, b in todo:
                    meta = run_range(study, a, b, dataset, fmt, lib.sources_hash, workers=workers or
                                     batch.default_workers(), lib=lib, progress=bar)
                    log.add(meta)
            else:
                manifest["dashboard"] = _run_on_cluster(scheduler, study, todo, dataset, fmt, lib.sources_hash,
                                                        finish, window, progress, library_location(lib))
        except KeyboardInterrupt:
            bar.close()
            print(f"iwp sweep: interrupted with {len(sweep_table.parts(dataset, fmt))} chunks in {dataset}: run the "
                  "same command again to resume", file=sys.stderr)
            raise
        finally:
            log.close()
            write_json(manifest_path, {**manifest, "complete": False})
        bar.close()
        manifest["complete"] = True
        write_json(manifest_path, manifest)
    return dataset


def _run_on_cluster(scheduler, study, todo, dataset, fmt, sources_hash, finish, window, progress, library):
    """One Dask task per chunk (run_range on one worker thread, which writes its part); at most
    `window` in flight; each future is let go of once its part is written. The dashboard's address."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise SweepError("--scheduler needs dask.distributed: pip install 'iwp-codegen[cluster]'") from None
    import dask
    own = not hasattr(scheduler, "submit")
    try:
        with dask.config.set({"distributed.admin.low-level-log-length": LOW_LEVEL_LOG}):
            client = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False) if own else scheduler
    except (OSError, TimeoutError, ValueError) as error:
        raise SweepError(f"cannot reach the Dask scheduler {scheduler!r}: {error}") from None
    try:
        dashboard = getattr(client, "dashboard_link", None)
        if progress and dashboard:
            print(f"iwp sweep: the Dask dashboard is at {dashboard}", file=sys.stderr)
        digest = task_digest(study, sources_hash, fmt, dataset)[:32]
        window = window or WINDOW_PER_THREAD * max(1, sum(client.nthreads().values()))
        running = as_completed(loop=client.loop)  # not default_client()'s: another sweep may run beside

        def submit_next():
            chunk = next(todo, None)
            if chunk is not None:
                a, b = chunk
                running.add(client.submit(run_range, study, a, b, str(dataset), fmt, sources_hash, 1,
                                          library=library, key=f"iwp-sweep-{digest}-{a}-{b}", pure=False))

        for _ in range(window):
            submit_next()
        for future in running:
            meta = future.result()
            future.release()
            del future
            finish(meta)
            submit_next()
        return dashboard
    finally:
        if own:
            client.close()
