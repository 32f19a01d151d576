"""`make bench`: speed ratios measured side by side in one run (never asserted in tests).

    python tests/bench_speed.py [--repeat N] [--pipeline] [--with-test] [--batch-runs N] [--sweep-runs N]
                                [--scale-small N] [--scale-large N]

First, the instructions per controller step (callgrind, deterministic) of the generated C
against the straightforward hand-written C of tests/bench/ (same inputs: a recorded closed loop;
the agreement is tests/test_bench_hand_written.py), per controller and precision, with the ratio.
Beside it, the Cortex-M4 instructions per step and stack of the f32 controllers (-O2 and -Os, _step_counts:
median and max over a closed loop of recorded readings, the goals judged on the max, and at tick 0 and after
one day, on QEMU: c_runtime/firmware/firmware.py bench_table, `make firmware`'s
measurement) against issue 9's goals; one line instead when the ARM tools are missing.
--pipeline first times `make generate` without the venv step on this machine, wall clock and CPU:
`iwp generate` with an empty derivation cache and the C build into an empty folder (cold), then
both again as a second `make generate` does (warm: the cache is filled, unchanged files are not
rewritten, so nothing is rebuilt); --with-test also times `make test` (minutes). Then it prints:
  1. a 10 s closed loop (10,000 periods) of each controller: the numpy reference against the C
     runner (lib.run: one ctypes call per run, with its checks and log arrays; run_many: the time
     per run of a batch, no Python per run) at the same sub-step count, float against double, one
     sub-step (runs.SUBSTEPS) against the former 10, lib.run of 0 periods (the Python around every
     run: option and parameter checks, the log arrays), one ctypes call per period against one
     call per run, and callgrind's split of a run into the controller step, the plant, the encoder
     model and the rest (tests/bench/closed_loop.py), with the time the run would take without its
     step;
  2. the sub-step accuracy behind the default (simulation/accuracy.py);
  3. simulation.batch.run_many: runs per second on one thread and on every core, against the goals
     (>= 1000 runs/s, >= 1.8x), and the ceiling of the cores (cores x runs per CPU second);
  4. `iwp sweep` of the worked study (configs/sweeps/robustness.toml) with --sweep-runs samples x 4
     controllers, locally on every core: wall time (the goal: 10,000 runs within 60 s);
  5. `iwp sweep` at scale on two local Dask workers (tests/bench_sweep_scale.py): client peak RSS,
     the Python share of the CPU and the report's time at --scale-small and --scale-large samples,
     and the figures at 10^6 runs (measured at the default --scale-large, else extrapolated and marked so).
Machines are shared and noisy: read the ratios, not the absolute times.
"""
import argparse
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from codegen import run_protocol as runs  # noqa: E402
from simulation import accuracy, batch, binding, sweep, sweep_spec  # noqa: E402
import reference  # noqa: E402
from bench import harness  # noqa: E402
from bench import closed_loop as closed_loop_profile  # noqa: E402
sys.path.insert(0, str(REPO / "c_runtime" / "firmware"))
import firmware  # noqa: E402

CONTROLLERS = binding.CONTROLLERS


def best_of(repeat, function):
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def best_cpu(repeat, function):
    """The least CPU time of this process over repeat calls (a loaded machine stretches the wall
    clock of a long call, not the CPU time it needs)."""
    best = math.inf
    for _ in range(repeat):
        start = time.process_time()
        function()
        best = min(best, time.process_time() - start)
    return best


def _timed(command, **kwargs):
    """(wall s, CPU s of the child processes) of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"bench: {' '.join(map(str, command))} failed:\n{result.stdout}\n{result.stderr}")
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def machine():
    return f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}"


GENERATE_GOALS = {"cold": 3.0, "warm": 1.5}  # issue 26: CPU seconds of `iwp generate`


def pipeline(with_test):
    """`make generate`'s two steps into a temporary folder, cold then warm (the machine is shared:
    load shows up in the wall clock, so the CPU seconds and the load average are printed too)."""
    config = REPO / "configs/paper.toml"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, IWP_CACHE_DIR=str(tmp / "cache"))  # empty: cold
        # as CPython runs by default: the cold run writes the .pyc files the warm run reads (with
        # PYTHONDONTWRITEBYTECODE=1, as on this machine's sessions, stale ones cost 0.1-0.15 s a run)
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        generate = [sys.executable, "-m", "app.cli", "generate", "--config", str(config), "--out",
                    str(tmp / "generated"), "--quiet"]
        build = ["make", "-s", f"-j{os.cpu_count() or 1}", "-C", str(tmp / "generated"),
                 f"BUILD={tmp / 'build'}", "all", "sim"]  # as `make generate` (the kit needs nothing else)
        rows = [(label, _timed(generate, env=env), _timed(build)) for label in ("cold", "warm")]
    print(f"make generate without the venv step on {machine()}, load average {os.getloadavg()[0]:.2f}")
    print(f"(goals, issue 26: iwp generate cold <= {GENERATE_GOALS['cold']} s, warm <= {GENERATE_GOALS['warm']} s "
          "of CPU; seconds, wall / CPU, one run each)")
    print(f"{'':<6}{'iwp generate':>16}{'goal':>14}{'C build':>16}{'total':>16}")
    for label, (gen_wall, gen_cpu), (c_wall, c_cpu) in rows:
        goal = GENERATE_GOALS[label]
        print(f"{label:<6}{gen_wall:>8.1f} /{gen_cpu:>5.1f}{goal:>6} {_met(gen_cpu <= goal):>7}{c_wall:>10.1f} /"
              f"{c_cpu:>5.1f}{gen_wall + c_wall:>10.1f} /{gen_cpu + c_cpu:>5.1f}")
    if with_test:
        wall, cpu = _timed(["make", "test"])
        print(f"make test: {wall:.1f} s wall / {cpu:.1f} s CPU")
    print()


GOAL_RATIO = 1.05  # issue 10: generated at most 1.05x the hand-written instructions


def instruction_table():
    """Callgrind Ir per step, generated against hand-written, over each controller's recorded loop:
    first the committed kit (portable math) against the hand-written steps calling the same portable
    math, then a kit generated with math = "libm" against the hand-written steps calling libm."""
    if not harness.have_valgrind():
        print("instructions per step: valgrind not found (apt-get install valgrind), skipped\n")
        return
    print("instructions per step (callgrind Ir, gcc -O2, 10 s recorded closed loop), generated / hand-written;\n"
          "both sides call the same elementary functions (math: portable = codegen/portable_math.py, libm = glibc)")
    print(f"{'controller':<12}{'precision':>10}{'math':>10}{'generated':>11}{'hand':>9}{'ratio':>8}   goal <= {GOAL_RATIO}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        builds = {"portable": harness.build(tmp / "portable"),
                  "libm": harness.build(tmp / "libm", kit=harness.libm_kit(tmp / "libm-kit"), libm=True)}
        nnc_f32 = None
        for math_name, exe in builds.items():
            for name in CONTROLLERS:
                for precision in harness.PRECISIONS:
                    path = tmp / f"{name}_{precision}.bin"
                    if not path.exists():
                        harness.record(name, precision, path)
                    gen = harness.instructions(exe, "gen", name, precision, path, tmp)
                    hand = harness.instructions(exe, "hand", name, precision, path, tmp)
                    met = "met" if gen / hand <= GOAL_RATIO else "MISSED"
                    print(f"{name:<12}{precision:>10}{math_name:>10}{gen:>11.0f}{hand:>9.0f}{gen / hand:>8.2f}   {met}")
                    if (name, precision, math_name) == ("nnc", "f32", "portable"):
                        nnc_f32 = gen
    print("(the recorded loop is the portable kit's; the libm rows replay the same inputs)")
    if nnc_f32 is not None:
        print(f"NNC f32 step, issue 10.2: {nnc_f32:.0f} Ir = {nnc_f32 / NNC_F32_IR_BEFORE:.2f}x of the "
              f"{NNC_F32_IR_BEFORE} Ir issue 10 measured (goal <= {NNC_GOAL_FACTOR}x: "
              f"{_met(nnc_f32 <= NNC_GOAL_FACTOR * NNC_F32_IR_BEFORE)}); the step is at the hand-written limit (the "
              "ratio above, the same < 1 ulp portable tanh on both sides): what is left is the ten tanh, the 50-entry "
              "V^T x_bar and the ten increments (docs/speed.md)")
    print()


NNC_F32_IR_BEFORE = 1685  # issue 10: the f32 NNC step (callgrind Ir) when the issue was filed
NNC_F32_M4_BEFORE = 1934  # issue 9: the f32 NNC step on the M4 (newlib, t < 0.2 s) when it was filed
NNC_GOAL_FACTOR = 0.5     # issue 10.2: at most half of those, on x86-64 and on the Cortex-M4
GOAL_RUN_MS = 2.0        # issue 10: a 10 s closed loop in at most 2 ms
GOAL_RUNS_PER_S = 1000   # issue 10: run_many, ten-second runs per second on this machine
GOAL_SCALING = 1.8       # issue 10: all cores against one, on 2 idle cores


def _met(ok):
    return "met" if ok else "MISSED"


def closed_loop(libs, config, repeat):
    n = binding.steps_from_config(config)
    options = binding.sim_options_from_config(config)
    ten = {**options, "substeps": 10}
    params = reference.load(config)
    sub = runs.SUBSTEPS
    per_batch = 20  # run_many: the time of one run without the Python around it
    print(f"1. 10 s closed loop, {n} periods, encoders, best of {repeat} (ms); C and reference at {sub} RK4 "
          f"sub-step(s) per period unless marked; run_many: CPU time per run of a batch of {per_batch} on 1 thread; "
          f"goal <= {GOAL_RUN_MS:g} ms")
    print(f"{'controller':<12}{'numpy ref':>11}{'lib.run f64':>12}{'f32':>7}{'run_many f64':>13}{'f32':>7}"
          f"{'ref/C64':>9}{'f32/f64':>8}{'C f64 10 sub':>13}{'10/' + str(sub):>6}{'0 periods':>10}   goal")
    per_run = {}
    for name in CONTROLLERS:
        t_ref = best_of(max(1, repeat // 2), lambda: reference.simulate(name, params, n, ideal=False, substeps=sub))
        t64 = best_of(repeat, lambda: libs["f64"].run(name, options, n))
        t32 = best_of(repeat, lambda: libs["f32"].run(name, options, n))
        for p in ("f64", "f32"):
            per_run[name, p] = best_cpu(max(2, repeat // 2), lambda: batch.run_many(
                libs[p], name, None, options, n, seeds=range(per_batch), workers=1)) / per_batch
        t10 = best_of(repeat, lambda: libs["f64"].run(name, ten, n))
        t0 = best_of(repeat, lambda: libs["f64"].run(name, options, 0))  # the Python around a run
        worst = max(t64, t32, per_run[name, "f64"], per_run[name, "f32"])
        print(f"{name:<12}{1e3 * t_ref:>11.1f}{1e3 * t64:>12.2f}{1e3 * t32:>7.2f}{1e3 * per_run[name, 'f64']:>13.2f}"
              f"{1e3 * per_run[name, 'f32']:>7.2f}{t_ref / t64:>8.0f}x{t32 / t64:>8.2f}{1e3 * t10:>13.2f}"
              f"{t10 / t64:>5.1f}x{1e3 * t0:>10.3f}   {_met(1e3 * worst <= GOAL_RUN_MS)}")
    ctl = libs["f64"].controller("rac")
    x = [math.pi, 0.1, 1.0, math.pi, 2.5, -1.0]
    per_call = best_of(repeat, lambda: [ctl.step_full(x) for _ in range(n)])
    t64 = best_of(repeat, lambda: libs["f64"].run("rac", options, n))
    print(f"   RAC, {n} periods: one ctypes call per period {1e3 * per_call:.1f} ms, one call per run "
          f"(plant included) {1e3 * t64:.2f} ms: ratio {per_call / t64:.0f}x "
          f"({1e9 * per_call / n:.0f} ns per Python-side step)")
    run_split(libs, options, n, per_run)


def run_split(libs, options, n, per_run):
    """Callgrind's split of one run_many run: how much of it is the controller's step."""
    if not harness.have_valgrind():
        print("   instructions per period: valgrind not found (apt-get install valgrind), skipped")
        return
    print("   instructions per period of that run (callgrind Ir; plant = RK4 with its 4 sin calls; adaptive = the "
          "estimate reads of the finiteness check; rest = loop, summary, init) and the time the run would take "
          "without its step (the share of Ir off the run_many time)")
    print(f"   {'controller':<12}{'precision':>10}{'total':>7}{'step':>7}{'plant':>7}{'encoder':>8}{'adaptive':>9}"
          f"{'rest':>6}{'step share':>11}{'ms without step':>16}")
    with tempfile.TemporaryDirectory() as tmp:
        exe = closed_loop_profile.build(Path(tmp) / "build")
        for name in CONTROLLERS:
            for p in ("f64", "f32"):
                ir = closed_loop_profile.split(exe, libs[p], name, options, libs[p].default_params(name), n, tmp)
                share = ir["step"] / ir["total"]
                print(f"   {name:<12}{p:>10}{ir['total']:>7.0f}{ir['step']:>7.0f}{ir['plant']:>7.0f}{ir['encoder']:>8.0f}"
                      f"{ir['adaptive']:>9.0f}{ir['rest']:>6.0f}{100 * share:>10.0f}%{1e3 * per_run[name, p] * (1 - share):>16.2f}")


def batches(lib, config, runs, repeat):
    """Wall-clock runs per second on one thread and on every core, and runs per CPU second (what a
    core gives when it is not shared: on a busy machine the wall-clock ratio is noise)."""
    options = binding.sim_options_from_config(config)
    n = binding.steps_from_config(config)
    cores = batch.default_workers()
    print(f"\n3. run_many, {runs} ten-second runs per controller, best of {repeat}; {cores} cores, load average "
          f"{os.getloadavg()[0]:.1f} at the start (the machine is shared: other loads take cores from the "
          f"{cores}-thread figures)")
    print(f"   goals: >= {GOAL_RUNS_PER_S} runs/s on {cores} threads, >= {GOAL_SCALING}x on {cores} cores against 1; "
          f"ceiling = {cores} x runs per CPU s on 1 thread (what {cores} idle cores could give)")
    print(f"{'controller':<12}{'runs/s, 1 thread':>18}{f'{cores} threads':>11}{'ratio':>8}"
          f"{'runs per CPU s, 1':>19}{f'{cores} threads':>11}{'ceiling':>9}   goals (runs/s, ratio)")
    total = {w: [0.0, 0.0] for w in (1, cores)}

    def row(label, k, w1, c1, wn, cn):
        print(f"{label:<12}{k / w1:>18.0f}{k / wn:>11.0f}{w1 / wn:>7.2f}x{k / c1:>19.0f}{k / cn:>11.0f}"
              f"{cores * k / c1:>9.0f}   {_met(k / wn >= GOAL_RUNS_PER_S)}, {_met(w1 / wn >= GOAL_SCALING)}")

    for name in CONTROLLERS:
        best = {}
        for workers in (1, cores):
            wall = cpu = math.inf
            for _ in range(repeat):
                w0, c0 = time.perf_counter(), time.process_time()
                batch.run_many(lib, name, None, options, n, seeds=range(runs), workers=workers)
                wall, cpu = min(wall, time.perf_counter() - w0), min(cpu, time.process_time() - c0)
            best[workers] = (wall, cpu)
            total[workers][0] += wall
            total[workers][1] += cpu
        row(name, runs, *best[1], *best[cores])
    row("all four", 4 * runs, *total[1], *total[cores])


def sweep_time(sweep_runs):
    study = sweep_spec.load_sweep(REPO / "configs/sweeps/robustness.toml", runs=sweep_runs)
    rows = sweep_runs * len(study.settings.controllers)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        cpu = time.process_time()
        sweep.run_sweep(study, Path(tmp) / "out", progress=False)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    print(f"\n4. iwp sweep (robustness.toml), {sweep_runs} samples x {len(study.settings.controllers)} controllers = "
          f"{rows} ten-second runs on every core: {wall:.1f} s wall, {cpu:.1f} s CPU, {rows / wall:.0f} runs/s, "
          f"{rows / cpu:.0f} runs per CPU s; 10000 runs would take {10000 / rows * wall:.1f} s "
          f"(goal: within 60 s: {_met(10000 / rows * wall <= 60.0)}); load average {os.getloadavg()[0]:.1f} after")



def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--pipeline", action="store_true", help="also time generate (cold, warm) and the C build")
    parser.add_argument("--with-test", action="store_true", help="with --pipeline: also time make test")
    parser.add_argument("--batch-runs", type=int, default=200)
    parser.add_argument("--sweep-runs", type=int, default=2500)
    parser.add_argument("--scale-small", type=int, default=2500, help="samples of the small sweep of part 5")
    parser.add_argument("--scale-large", type=int, default=250000,
                        help="samples of the large sweep of part 5 (default: the goal's 10^6 runs of 4 controllers; "
                             "about half an hour of two idle cores)")
    args = parser.parse_args(argv)
    if args.pipeline:
        pipeline(args.with_test)
    instruction_table()
    m4 = firmware.bench_table()
    if m4 and ("nnc", "-O2") in m4:
        m = m4["nnc", "-O2"]["summary"]
        step, counts = m["step_median0"], m["counts_median0"]
        print(f"NNC f32 on the Cortex-M4, issue 10.2: _step {step:.0f} = {step / NNC_F32_M4_BEFORE:.2f}x, _step_counts "
              f"{counts:.0f} = {counts / NNC_F32_M4_BEFORE:.2f}x of the {NNC_F32_M4_BEFORE} issue 9 measured (goal <= "
              f"{NNC_GOAL_FACTOR}x: {_met(max(step, counts) <= NNC_GOAL_FACTOR * NNC_F32_M4_BEFORE)}); why: without its "
              "ten < 1 ulp tanh the step alone is near the 900 goal (docs/firmware.md: a QEMU trace attributed to the "
              "inlined functions)\n")
    config = REPO / "configs/paper.toml"
    libs = {p: binding.load(p) for p in ("f32", "f64")}
    closed_loop(libs, config, args.repeat)
    print("\n2. " + accuracy.table((1, 2, 10), libs["f64"]))
    batches(libs["f64"], config, args.batch_runs, max(1, args.repeat // 2))
    sweep_time(args.sweep_runs)
    import bench_sweep_scale
    bench_sweep_scale.main(["--small", str(args.scale_small), "--large", str(args.scale_large)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
