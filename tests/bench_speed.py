"""`make bench`: speed ratios measured side by side in one run (never asserted in tests).

    python tests/bench_speed.py [--repeat N]

Prints the time of `make generate` without the venv step (the generator, then the C build of
generated/), cold (empty derivation cache) and warm, and, for a 10 s closed loop (10,000 periods, 10 RK4 sub-steps) of each controller:
the numpy reference against the C batch runner (one ctypes call per run), float against double,
and one ctypes call per period against one call per run. Machines are shared and noisy: read
the ratios, not the absolute times.
"""
import argparse
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from simulation import binding  # noqa: E402
import reference  # noqa: E402

CONTROLLERS = ("pid", "model_based", "rac", "nnc")


def best_of(repeat, function):
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def _timed(command, env):
    """(wall s, CPU s of the children) of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, cwd=REPO, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def generate_timings():
    """`make generate`'s two steps into a temporary folder: cold cache, then warm."""
    with tempfile.TemporaryDirectory() as tmp:
        out, build = Path(tmp) / "generated", Path(tmp) / "build"
        (Path(tmp) / "c_runtime").symlink_to(REPO / "c_runtime")  # generated/Makefile's ../c_runtime
        env = dict(os.environ, IWP_DERIVE_CACHE=str(Path(tmp) / "cache"))
        generate = [sys.executable, "-m", "codegen.cli", "generate", "--config", "configs/paper.toml",
                    "--out", str(out)]
        make = ["make", "-s", f"-j{os.cpu_count() or 1}", "-C", str(out), f"BUILD={build}"]  # as `make generate`
        print("make generate without the venv step, s (targets: cold <= 6, warm <= 1.5 in all)")
        print(f"{'':<8}{'generator wall':>16}{'cpu':>8}{'C build wall':>15}{'cpu':>8}")
        for label in ("cold", "warm"):  # warm: as a second `make generate` (unchanged files stay)
            gen_wall, gen_cpu = _timed(generate, env)
            c_wall, c_cpu = _timed(make, env)
            print(f"{label:<8}{gen_wall:>16.2f}{gen_cpu:>8.2f}{c_wall:>15.2f}{c_cpu:>8.2f}")
        print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--skip-generate", action="store_true", help="skip the generate timings")
    args = parser.parse_args(argv)
    if not args.skip_generate:
        generate_timings()
    config = REPO / "configs/paper.toml"
    libs = {p: binding.load(p) for p in ("f32", "f64")}
    options = binding.sim_options_from_config(config)
    n = binding.steps_from_config(config)
    params = reference.load(config)
    print(f"10 s closed loop, {n} periods, best of {args.repeat} (ms)")
    print(f"{'controller':<12}{'numpy ref':>11}{'C f64':>9}{'C f32':>9}{'ref/C64':>10}{'f32/f64':>9}")
    for name in CONTROLLERS:
        t_ref = best_of(max(1, args.repeat // 2), lambda: reference.simulate(name, params, n, ideal=False))
        t64 = best_of(args.repeat, lambda: libs["f64"].run(name, options, n))
        t32 = best_of(args.repeat, lambda: libs["f32"].run(name, options, n))
        print(f"{name:<12}{1e3 * t_ref:>11.1f}{1e3 * t64:>9.2f}{1e3 * t32:>9.2f}{t_ref / t64:>10.0f}x{t32 / t64:>8.2f}")
    ctl = libs["f64"].controller("rac")
    x = [math.pi, 0.1, 1.0, math.pi, 2.5, -1.0]
    per_call = best_of(args.repeat, lambda: [ctl.step_full(x) for _ in range(n)])
    t64 = best_of(args.repeat, lambda: libs["f64"].run("rac", options, n))
    print(f"\nRAC, {n} periods: one ctypes call per period {1e3 * per_call:.1f} ms, one call per run "
          f"(plant included) {1e3 * t64:.2f} ms: ratio {per_call / t64:.0f}x "
          f"({1e9 * per_call / n:.0f} ns per Python-side step)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
