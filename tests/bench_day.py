"""24 hours of the paper's closed loop through the counter and tick API (issue 9.1's long-run
evidence; minutes of CPU, so a bench outside `make test`): every controller's f32 build (or those
named) runs 8.64e7 periods of c_runtime/host/counts_loop.c with 32-bit counters started near
INT32_MAX and the tick near 2^32 (both wrap during the run). Prints the e1 = qd - q1 RMS of the
first minute, of the first and the 24th hour and of the last minute; fails (exit 1) when the last
minute's RMS exceeds the first minute's by more than 1 %.

    .venv/bin/python tests/bench_day.py [--controllers rac,nnc] [--precision f32] [--hours 24]
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from codegen.controllers import CONTROLLER_NAMES  # noqa: E402
from test_step_counts import build_loop, run_loop  # noqa: E402

INT32_MAX = 2**31 - 1
TOLERANCE = 0.01


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controllers", default=",".join(CONTROLLER_NAMES))
    parser.add_argument("--precision", default="f32", choices=("f32", "f64"))
    parser.add_argument("--hours", type=float, default=24.0)
    args = parser.parse_args(argv)
    steps = int(round(args.hours * 3600 / 0.001))
    failed = []
    print(f"{steps} periods of T = 1 ms ({args.hours:g} h) per controller, {args.precision}, "
          "32-bit counters from INT32_MAX - 3000, tick from 2^32 - 5000")
    print("| controller | first minute | hour 1 | last hour | last minute | last / first minute | wall s |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for controller in args.controllers.split(","):
            exe = build_loop(ROOT, controller, args.precision, Path(folder))
            begin = time.time()
            out = run_loop(exe, ROOT, steps, 2**32 - 5000, INT32_MAX - 3000, INT32_MAX - 100, 32)
            wall = time.time() - begin
            first, last = float(out["first_minute_rms"]), float(out["last_minute_rms"])
            hours = sorted((k for k in out if k.startswith("hour ")), key=lambda k: int(k.split()[1]))
            hour = [out[k] for k in hours]
            ratio = last / first
            print(f"| {controller} | {first:.6g} | {float(hour[0]) if hour else float('nan'):.6g} | "
                  f"{float(hour[-1]) if hour else float('nan'):.6g} | {last:.6g} | {ratio:.4f} | {wall:.0f} |")
            if ratio > 1 + TOLERANCE or int(out["faults"]) != 0:
                failed.append(controller)
    if failed:
        print(f"e1 RMS of the last minute above 1.01 x the first minute's (or faults): {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
