"""`make bench`: speed ratios measured side by side in one run (never asserted in tests).

    python tests/bench_speed.py [--repeat N] [--pipeline] [--with-test]

--pipeline first times the pipeline itself on this machine: `iwp generate` with an empty
derivation cache (cold) and again with it warm, and the C build of generated/ into an empty build
folder; --with-test also times `make test` (minutes). Then it prints, for a 10 s closed loop (10,000 periods, 10 RK4 sub-steps) of each controller:
the numpy reference against the C batch runner (one ctypes call per run), float against double,
and one ctypes call per period against one call per run. Machines are shared and noisy: read
the ratios, not the absolute times.
"""
import argparse
import math
import os
import platform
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


def _timed(command, **kwargs):
    start = time.perf_counter()
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"bench: {' '.join(map(str, command))} failed:\n{result.stdout}\n{result.stderr}")
    return time.perf_counter() - start


def machine():
    return f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}"


def pipeline(with_test):
    """Wall-clock seconds of the pipeline steps, each measured once (the machine is shared: load
    shows up here, so the numbers are printed with the load average)."""
    config = REPO / "configs/paper.toml"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, IWP_DERIVE_CACHE=str(tmp / "cache"))
        generate = [sys.executable, "-m", "codegen.cli", "generate", "--config", str(config), "--out",
                    str(tmp / "generated"), "--quiet"]
        cold = _timed(generate, env=env)
        warm = _timed(generate, env=env)
        build = _timed(["make", "-s", "-C", str(REPO / "generated"), f"BUILD={tmp / 'build'}"])
    print(f"pipeline on {machine()}, load average {os.getloadavg()[0]:.2f} (wall clock, one run each)")
    print(f"  iwp generate, empty derivation cache (cold): {cold:6.1f} s")
    print(f"  iwp generate, warm cache:                    {warm:6.1f} s")
    print(f"  C build of generated/ into an empty folder:  {build:6.1f} s")
    if with_test:
        print(f"  make test:                                   {_timed(['make', 'test']):6.1f} s")
    print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--pipeline", action="store_true", help="also time generate (cold, warm) and the C build")
    parser.add_argument("--with-test", action="store_true", help="with --pipeline: also time make test")
    args = parser.parse_args(argv)
    if args.pipeline:
        pipeline(args.with_test)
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
