"""`make bench`: speed ratios measured side by side in one run (never asserted in tests).

    python tests/bench_speed.py [--repeat N]

Prints, for a 10 s closed loop (10,000 periods, 10 RK4 sub-steps) of each controller:
the numpy reference against the C batch runner (one ctypes call per run), float against double,
and one ctypes call per period against one call per run. Machines are shared and noisy: read
the ratios, not the absolute times.
"""
import argparse
import math
import sys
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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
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
