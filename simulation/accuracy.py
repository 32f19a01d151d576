"""How many RK4 sub-steps per sampling period the simulator needs: measured, not assumed.

For each config, controller, measurement chain (ideal, encoders) and plant scale (theta x 0.8,
1, 1.2: the range of the robustness sweep), a 10 s closed loop is run with `substeps` and with
REFERENCE_SUBSTEPS (40) sub-steps, both in double; the largest |q1| and |q2| difference over the
run is compared with one encoder count (2 pi / counts). Encoder runs are paired (the same
phases), so a difference there would also show an encoder reading that flipped.

    python -m simulation.accuracy [--substeps 1 2 4]     # the table (make bench prints it too)
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import binding

REFERENCE_SUBSTEPS = 40
CONFIGS = ("configs/paper.toml", "configs/heavy-wheel.toml", "configs/fast-small.toml")
THETA_SCALES = (0.8, 1.0, 1.2)
PHASE = (0.3, 0.7)


@dataclass(frozen=True)
class Deviation:
    substeps: int
    q1: float          # rad, max |q1 - q1 of the 40-sub-step run| over the run
    q2: float          # rad, the same for q2
    count_q1: float    # rad, one pendulum encoder count
    count_q2: float    # rad, one wheel encoder count
    cases: int         # runs compared
    worst: str         # the case with the largest q1 deviation


def measure(substeps, lib=None, configs=CONFIGS, scales=THETA_SCALES, controllers=None):
    """The largest deviation of `substeps` from REFERENCE_SUBSTEPS over every case (see above)."""
    from codegen import config as config_module
    lib = lib if lib is not None else binding.load("f64")
    controllers = lib.controllers if controllers is None else controllers  # default: every one of the kit's
    worst_q1, worst_q2, worst, cases = 0.0, 0.0, "", 0
    counts = [math.inf, math.inf]
    root = binding.REPO_ROOT
    for path in configs:
        cfg = config_module.load_config(root / path if not Path(path).is_absolute() else path)
        n = cfg.timing.steps
        counts[0] = min(counts[0], 2 * math.pi / cfg.measurement.pendulum_counts_per_rev)
        counts[1] = min(counts[1], 2 * math.pi / cfg.measurement.wheel_counts_per_rev)
        for name in controllers:
            params = lib.params_from_config(name, cfg)
            for ideal in (True, False):
                for scale in scales:
                    base = binding.sim_options_from_config(cfg, ideal=ideal, phase=PHASE)
                    base["theta"] = tuple(scale * v for v in base["theta"])
                    fine = lib.run(name, {**base, "substeps": REFERENCE_SUBSTEPS}, n, params)
                    coarse = lib.run(name, {**base, "substeps": int(substeps)}, n, params)
                    d = np.abs(coarse["q"] - fine["q"]).max(axis=0)
                    cases += 1
                    if d[0] > worst_q1:
                        worst_q1 = float(d[0])
                        worst = f"{Path(path).stem} {name} {'ideal' if ideal else 'encoders'} theta x{scale:g}"
                    worst_q2 = max(worst_q2, float(d[1]))
    return Deviation(int(substeps), worst_q1, worst_q2, counts[0], counts[1], cases, worst)


def table(substeps_list=(1, 2, 4, 10), lib=None):
    lines = [f"RK4 sub-steps against {REFERENCE_SUBSTEPS}, 10 s closed loops, max over the run",
             f"{'substeps':>8} {'max |dq1| (rad)':>16} {'max |dq2| (rad)':>16} {'1 count q1':>11} "
             f"{'1 count q2':>11}  worst q1 case"]
    for s in substeps_list:
        d = measure(s, lib)
        lines.append(f"{s:>8} {d.q1:>16.2e} {d.q2:>16.2e} {d.count_q1:>11.2e} {d.count_q2:>11.2e}  "
                     f"{d.worst} ({d.cases} runs)")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--substeps", type=int, nargs="+", default=[1, 2, 4, 10])
    args = parser.parse_args(argv)
    print(table(args.substeps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
