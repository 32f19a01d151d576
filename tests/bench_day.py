"""24 hours of closed loop through the counter and tick API (issue 9.1's and issue 21.6's long-run
evidence; minutes of CPU, so a bench outside `make test`): every controller's f32 build (or those
named) of a kit runs 8.64e7 periods of c_runtime/host/counts_loop.c with 32-bit counters started
near INT32_MAX and the tick near 2^32 (both wrap during the run), on the config's plant and on the
same plant with Coulomb friction. Prints the e1 = qd - q1 RMS of the first minute, of the first
and the last hour and of the last minute; fails (exit 1) when a last minute's RMS exceeds its
first minute's by more than 1 % or a step faults. With --doc, rewrites the table between the
markers of that file (docs/c-api.md: the rig profile's table, `make bench-day`).

    .venv/bin/python tests/bench_day.py [--kit build/generated-rig --config configs/rig.toml]
        [--coulomb 0,0 --coulomb 0.002,0.1] [--controllers rac,nnc] [--precision f32] [--hours 24]
        [--doc docs/c-api.md]
"""
import argparse
import os
import sys
from concurrent.futures import ThreadPoolExecutor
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
BEGIN = "<!-- bench-day: begin (make bench-day: tests/bench_day.py) -->"
END = "<!-- bench-day: end -->"


def day(exe, config, coulomb, steps):
    """One long run: (first minute, hour 1, last hour, last minute, faults, wall s)."""
    begin = time.time()
    out = run_loop(exe, ROOT, steps, 2**32 - 5000, INT32_MAX - 3000, INT32_MAX - 100, 32, config=config,
                   coulomb=coulomb)
    hours = [float(out[k]) for k in sorted((k for k in out if k.startswith("hour ")), key=lambda k: int(k.split()[1]))]
    return (float(out["first_minute_rms"]), hours[0] if hours else float("nan"),
            hours[-1] if hours else float("nan"), float(out["last_minute_rms"]), int(out["faults"]),
            float(out["last_minute_wheel_speed"]), time.time() - begin)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kit", default=str(ROOT / "generated"))
    parser.add_argument("--config", default=str(ROOT / "configs" / "paper.toml"),
                        help="the config whose plant, gravity and initial state the loop simulates")
    parser.add_argument("--coulomb", action="append", default=None,
                        help="c1,c2 (V): a plant's Coulomb levels; repeat for several plants (default 0,0)")
    parser.add_argument("--controllers", default=",".join(CONTROLLER_NAMES))
    parser.add_argument("--precision", default="f32", choices=("f32", "f64"))
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="loops run at once (each is one process; default: the CPUs)")
    parser.add_argument("--doc", default=None, help="rewrite the table between the bench-day markers of this file")
    args = parser.parse_args(argv)
    plants = [tuple(float(v) for v in c.split(",")) for c in (args.coulomb or ["0,0"])]
    steps = int(round(args.hours * 3600 / 0.001))
    kit = Path(args.kit)
    failed = []
    lines = [f"{steps} periods of T = 1 ms ({args.hours:g} h) per controller and plant, {args.precision}, kit "
             f"{kit.resolve().relative_to(ROOT) if kit.resolve().is_relative_to(ROOT) else kit}, plant of "
             f"{Path(args.config).resolve().relative_to(ROOT)}, 32-bit counters from INT32_MAX - 3000, "
             "tick from 2^32 - 5000:", "",
             "| controller | Coulomb c1, c2 (V) | first minute | hour 1 | last hour | last minute | last / first "
             "minute | faults | last minute's mean wheel speed (rad/s) |", "|---|---|---|---|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    with tempfile.TemporaryDirectory() as folder:
        exes = {c: build_loop(ROOT, c, args.precision, Path(folder), kit=kit) for c in args.controllers.split(",")}
        cases = [(c, coulomb) for c in exes for coulomb in plants]
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            results = list(pool.map(lambda case: day(exes[case[0]], args.config, case[1], steps), cases))
        for (controller, coulomb), (first, hour1, last_hour, last, faults, wheel, wall) in zip(cases, results):
            ratio = last / first
            line = (f"| {controller} | {coulomb[0]:g}, {coulomb[1]:g} | {first:.6g} | {hour1:.6g} | "
                    f"{last_hour:.6g} | {last:.6g} | {ratio:.4f} | {faults} | {wheel:.3g} |")
            lines.append(line)
            print(line, f"({wall:.0f} s)", flush=True)
            if ratio > 1 + TOLERANCE or faults != 0:
                failed.append(f"{controller} ({coulomb[0]:g}, {coulomb[1]:g})")
    verdict = ("every last minute within 1.01 x its first minute, no fault" if not failed else
               f"e1 RMS of the last minute above 1.01 x the first minute's (or faults): {', '.join(failed)}")
    lines += ["", verdict]
    print(verdict)
    if args.doc:
        doc = Path(args.doc)
        text = doc.read_text()
        start, end = text.index(BEGIN), text.index(END) + len(END)
        doc.write_text(text[:start] + "\n".join([BEGIN, *lines, END]) + text[end:])
        print(f"wrote {doc}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
