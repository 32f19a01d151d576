"""`make bench`, part 5: `iwp sweep` at scale on two local Dask workers (issue 23's goals).

    python tests/bench_sweep_scale.py [--small N] [--large N]

A LocalCluster of two worker processes (one thread each) runs the worked study
(configs/sweeps/robustness.toml) twice: --small samples (default 2500: 10^4 runs of 4
controllers) and --large samples (default 250000: the goal's 10^6 runs). Each sweep's client runs
in a fresh process (its own peak RSS, VmHWM; it also samples its RSS as the chunks finish into
OUT/client_rss.csv, so a growth shows where it starts). Printed per size: the client's peak RSS,
the CPU of the client and of the workers, split from chunks.csv into the C (the run_batch calls'
thread time), run_many's own Python (simulation.batch: options, params arrays, RMS), the sweep's
Python in the task (drawing samples, params, the part file) and the rest of the worker processes
(Dask, imports, the library's load; the workers' statistical profiler is turned off, as
DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False does for `dask worker`), and the report's time (streamed: sweep_report.write_report
on the dataset; the boundary search, whose cost does not depend on the runs, is timed apart).
When --large is below the goal's size the goal's figures are printed as an EXTRAPOLATION, marked
as such (RSS and report time linear in the runs, the shares constant). Machines are shared and
noisy: read the ratios, not the absolute times.
"""
import argparse
import contextlib
import csv
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from simulation import binding, sweep, sweep_boundary, sweep_report, sweep_spec  # noqa: E402

STUDY = REPO / "configs/sweeps/robustness.toml"
GOAL_RUNS = 10 ** 6  # the goal: 10^6 runs (samples x the study's 4 controllers)
GOALS = "client peak RSS within 1.2x of the small sweep's, Python <= 5 % of the CPU, report <= 30 s"


def _rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def _peak_rss_mb():
    """This process's peak RSS: VmHWM, not ru_maxrss, which Linux carries over an exec from the
    process that spawned it (a client started by a 300 MB bench reported 300 MB: the "2.8x growth"
    of an earlier bench was the parent's size at the second spawn, not the client's)."""
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM:")) / 1024


def _sample_rss(out, stop):
    """Every 2 s: seconds, chunks finished (chunks.csv lines), RSS MB into OUT/client_rss.csv."""
    start = time.perf_counter()
    with open(Path(out) / "client_rss.csv", "w") as f:
        f.write("seconds,chunks,rss_mb\n")
        while not stop.wait(2.0):
            try:
                with open(Path(out) / sweep.CHUNK_LOG, "rb") as log:
                    chunks = sum(1 for _ in log) - 1
            except OSError:
                chunks = 0
            f.write(f"{time.perf_counter() - start:.1f},{chunks},{_rss_mb():.1f}\n")
            f.flush()


def client(address, samples, out):
    """The client of one sweep (run in its own process): its figures as JSON on stdout."""
    study = sweep_spec.load_sweep(STUDY, runs=samples)
    Path(out).mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    sampler = threading.Thread(target=_sample_rss, args=(out, stop), daemon=True)
    sampler.start()
    start, cpu = time.perf_counter(), time.process_time()
    sweep.run_sweep(study, out, scheduler=address, progress=False)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    stop.set()
    sampler.join()
    print(json.dumps({"wall": wall, "cpu": cpu, "rss_mb": _peak_rss_mb()}))


def _worker_cpu(dask_client):
    def cpu():
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime
    return sum(dask_client.run(cpu).values())


def measure(cluster, dask_client, samples, folder):
    out = folder / f"sweep-{samples}"
    before = _worker_cpu(dask_client)
    result = subprocess.run([sys.executable, __file__, "--client", cluster.scheduler_address, str(samples), str(out)],
                            cwd=REPO, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"bench: the sweep client failed:\n{result.stderr}")
    figures = json.loads(result.stdout.strip().splitlines()[-1])
    figures["worker_cpu"] = _worker_cpu(dask_client) - before
    with open(out / sweep.CHUNK_LOG) as f:
        rows = list(csv.DictReader(f))
    for key in ("c_seconds", "batch_seconds", "cpu_seconds"):
        figures[key] = sum(float(row[key]) for row in rows)
    total = figures["worker_cpu"] + figures["cpu"]
    figures["python_share"] = 1.0 - figures["c_seconds"] / total
    figures["split"] = {"run_many": (figures["batch_seconds"] - figures["c_seconds"]) / total,
                        "sweep task": (figures["cpu_seconds"] - figures["batch_seconds"]) / total,
                        "worker rest": (figures["worker_cpu"] - figures["cpu_seconds"]) / total,
                        "client": figures["cpu"] / total}
    with open(out / "client_rss.csv") as f:
        trace = list(csv.DictReader(f))
    figures["rss_trace"] = [(int(r["chunks"]), float(r["rss_mb"])) for r in trace[::max(1, len(trace) // 8)]]
    study = sweep_spec.load_sweep(STUDY, runs=samples)
    start, cpu = time.perf_counter(), time.process_time()
    sweep_report.write_report(study, out / "runs", out)
    figures["report"], figures["report_cpu"] = time.perf_counter() - start, time.process_time() - cpu
    figures["samples"], figures["runs"] = samples, samples * len(study.settings.controllers)
    return figures


def _line(f):
    return (f"{f['samples']:>9d} samples ({f['runs']:>9d} runs): {f['wall']:7.1f} s wall, client peak RSS "
            f"{f['rss_mb']:6.0f} MB, CPU client {f['cpu']:6.1f} s + workers {f['worker_cpu']:7.1f} s, of which C "
            f"{f['c_seconds']:7.1f} s: Python and the rest {100 * f['python_share']:4.1f} % (" +
            ", ".join(f"{k} {100 * v:.1f} %" for k, v in f["split"].items()) + f"); report {f['report']:5.1f} s (CPU {f['report_cpu']:.1f} s)\n"
            f"      client RSS (chunks finished, MB) as it ran: " +
            " ".join(f"{c}:{m:.0f}" for c, m in f["rss_trace"]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", type=int, default=2500)
    parser.add_argument("--large", type=int, default=GOAL_RUNS // 4)
    parser.add_argument("--out", type=Path, help="keep the sweeps' folders here (default: a temporary folder)")
    parser.add_argument("--client", nargs=3, metavar=("ADDRESS", "SAMPLES", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.client:
        client(args.client[0], int(args.client[1]), args.client[2])
        return 0
    import dask
    from dask.distributed import Client, LocalCluster
    # the workers' statistical profiler samples every thread's stack every 10 ms: on a loaded machine,
    # where the wall time is many times the CPU time, it was most of the workers' CPU outside the tasks
    dask.config.set({"distributed.worker.profile.enabled": False})
    binding.load("f64")  # a missing or stale library is an error here, not in a worker
    print(f"\n5. iwp sweep at scale (robustness.toml) on 2 local Dask workers (1 thread each); goal at "
          f"{GOAL_RUNS} runs: {GOALS}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with (contextlib.nullcontext(str(args.out)) if args.out else tempfile.TemporaryDirectory()) as tmp, \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as dask_client:
        small = measure(cluster, dask_client, args.small, Path(tmp))
        print("   " + _line(small))
        large = measure(cluster, dask_client, args.large, Path(tmp))
        print("   " + _line(large))
        study = sweep_spec.load_sweep(STUDY, runs=args.large)
        start = time.perf_counter()
        sweep_boundary.search(study, binding.load("f64"), workers=2)
        boundary = time.perf_counter() - start
    print(f"   the boundary search (any number of runs): {boundary:.1f} s")
    rss_ratio = large["rss_mb"] / small["rss_mb"]
    print(f"   measured: client peak RSS {rss_ratio:.2f}x from {small['samples']} to {large['samples']} samples "
          f"({large['samples'] / small['samples']:.0f}x the runs)")
    goal_samples = GOAL_RUNS * large["samples"] // large["runs"]
    if large["runs"] >= GOAL_RUNS:
        at = large
        label = f"measured at {large['runs']} runs"
    else:
        def linear(key):  # a falling figure is noise on a shared machine: never extrapolated below the large one
            slope = max(0.0, (large[key] - small[key]) / (large["samples"] - small["samples"]))
            return large[key] + slope * (goal_samples - large["samples"])
        at = {"rss_mb": max(linear("rss_mb"), small["rss_mb"]), "report": linear("report"),
              "python_share": large["python_share"]}
        label = (f"EXTRAPOLATED (not measured; linear from {small['runs']} and {large['runs']} runs, the Python "
                 "share taken as at the large size)")
    ok_rss = at["rss_mb"] <= 1.2 * small["rss_mb"]
    print(f"   {GOAL_RUNS} runs, {label}: client peak RSS {at['rss_mb']:.0f} MB = "
          f"{at['rss_mb'] / small['rss_mb']:.2f}x ({'met' if ok_rss else 'NOT met'}), Python "
          f"{100 * at['python_share']:.1f} % ({'met' if at['python_share'] <= 0.05 else 'NOT met'}), report "
          f"{at['report']:.1f} s ({'met' if at['report'] <= 30 else 'NOT met'})")
    if at["python_share"] > 0.05:
        split = large["split"]
        print(f"   the Python share's remainder at {large['runs']} runs: " +
              ", ".join(f"{k} {100 * v:.1f} %" for k, v in sorted(split.items(), key=lambda kv: -kv[1])) +
              " (run_many: simulation.batch's per-call options and params checks and the RMS of the windows; "
              "sweep task: drawing the samples, the NNC's V per sample, the part file; worker rest: Dask's "
              "event loop and heartbeats over the wall time, imports, the library's load)")
    if at["report"] > 30:
        print(f"   the report's time is set by its first {sweep_report.PREFIX} "
              "samples (quantiles, bootstrap, indices, figures), not by the rows: on a loaded machine it is over 30 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
