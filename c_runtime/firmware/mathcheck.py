"""`make mathcheck`: the accuracy of the portable math (codegen/portable_math.py) against a
correctly rounded reference, exhaustively over every float of each stated f32 range and over 10^7
random doubles per f64 function over its whole range and 10^7 more where the controllers' arguments
lie (MPFR); asserts every maximum against the bound the generated
comment states (portable_math.F32/F64.max_ulp) and writes results/portable_math.md.

Then the reference (69) of _step_counts from the NCO phase (c_runtime/firmware/refcheck.c: the generated
phase_sincos and reference_phase_eq69 of generated/pid, both precisions) against long double over
10^7 random phases: qd, qd', qd'' in ulp, asserted against REFERENCE_MEASURED.

`--quick` samples instead (what `make test` runs, via tests/test_portable_math.py).
The C side is c_runtime/firmware/mathcheck.c; each run is one process (a few minutes at most).
"""
import argparse
import math
import concurrent.futures
import platform
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from codegen import portable_math  # noqa: E402

FUNCTIONS = ("sin", "cos", "tanh", "exp", "phase_sin", "phase_cos")
# phase_sin/_cos: sin and cos of the NCO phase 2 pi n / 2^32 (phase_sincos), argument the uint32_t n
PHASE = ("phase_sin", "phase_cos")


def build(folder):
    """Render both precisions' functions and compile the checker; returns its path."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("f32", "f64"):
        portable_math.main(["--prefix", f"iwp_pm_{name}", "--precision", name, "--out", str(folder / f"pm_{name}.h")])
    exe = folder / "mathcheck"
    subprocess.run(["gcc", "-std=gnu99", "-O2", "-ffp-contract=off", "-Wall", "-Wno-unused-function", "-Werror",
                    f"-I{folder}", str(REPO / "c_runtime/firmware/mathcheck.c"), "-o", str(exe), "-lmpfr", "-lgmp", "-lm"],
                   check=True)
    return exe


# qd, qd', qd'' of generated/ (configs/paper.toml) from the NCO phase: max error in ulp over 10^7
# random phases (seed 1), rounded up to 0.01; the full run fails if they change, --quick if exceeded
REFERENCE_MEASURED = {("f32", "qd"): 0.55, ("f32", "qd'"): 1.49, ("f32", "qd''"): 1.55,
                      ("f64", "qd"): 0.55, ("f64", "qd'"): 1.41, ("f64", "qd''"): 1.52}
REFERENCE_KIT = REPO / "generated" / "pid"


def build_reference(folder, kit=REFERENCE_KIT):
    """Compile c_runtime/firmware/refcheck.c against a kit's pid sources; returns its path."""
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "refcheck"
    subprocess.run(["gcc", "-std=gnu99", "-O2", "-ffp-contract=off", "-Wall", "-Wno-unused-function", "-Werror",
                    f"-I{kit}", str(REPO / "c_runtime/firmware/refcheck.c"), "-o", str(exe), "-lm"], check=True)
    return exe


def run_reference(exe, n, seed=1):
    """{(precision, output): (max ulp, max abs)} of qd, qd', qd'' over n random phases."""
    out = subprocess.run([str(exe), str(n), str(seed)], capture_output=True, text=True, check=True).stdout
    rows = {}
    for line in out.splitlines():
        precision, output, _, ulp, _, err = line.split()
        rows[(precision, output)] = (float(ulp), float(err))
    return rows


def check_reference(rows, exact):
    failures = []
    for key, (ulp, _) in rows.items():
        stated = REFERENCE_MEASURED[key]
        measured = math.ceil(ulp * 100) / 100
        if (measured != stated) if exact else (measured > stated):
            failures.append(f"reference {key[0]} {key[1]}: measured {ulp:.4f} ulp, stated {stated}: update "
                            "REFERENCE_MEASURED in c_runtime/firmware/mathcheck.py")
    return failures


def ranges(name):
    """The argument range each function is stated for (the generated comment's)."""
    c = portable_math.constants(name)
    big = 3.4028234663852886e38 if name == "f32" else 1.7976931348623157e308
    return {
        "sin": (-c["trig_range"], c["trig_range"]),
        "cos": (-c["trig_range"], c["trig_range"]),
        "tanh": (-big, big),
        "exp": c["exp_normal"],
        # every n; exhaustive walks two quadrants (both kernels; the other two are exact negations)
        "phase_sin": (0, 2 ** 32 - 1),
        "phase_cos": (0, 2 ** 32 - 1),
    }


# Where the controllers' arguments live (the NCO phase, q1 around the offset, the activations, the
# low-pass gain): random doubles are drawn here too, so the wide ranges do not dilute them.
CORE = {"sin": (-12.6, 12.6), "cos": (-12.6, 12.6), "tanh": (-20.0, 20.0), "exp": (-10.0, 10.0),
        "phase_sin": None, "phase_cos": None}


def f32_parts():
    """Sub-ranges of the f32 functions measured on their own as well (every float, a few seconds):
    the tanh table's intervals, whose maximum the small-|x| polynomial's would hide."""
    c = portable_math.constants("f32")
    table = c["tanh_table"]
    if not table:
        return {}
    return {"tanh": (c["tanh_split"], table["lo"] + len(table["rows"]) * portable_math.F32.tanh_step)}


def run(exe, precision, function, mode, n, seed=1, interval=None):
    lo, hi = interval or ranges(precision)[function]
    if function in PHASE:
        args = [str(exe), precision, function, mode] + ([str(n), str(seed)] if mode == "sample" else [])
    elif mode == "exhaustive":
        args = [str(exe), precision, function, "exhaustive", repr(lo), repr(hi)]
    else:
        args = [str(exe), precision, function, "sample", str(n), str(seed), repr(lo), repr(hi)]
    start = time.perf_counter()
    out = subprocess.run(args, capture_output=True, text=True, check=True).stdout.split()
    seconds = time.perf_counter() - start
    fields = dict(zip(out[0::2], out[1::2]))
    return dict(precision=precision, function=function, mode=mode, lo=lo, hi=hi, max_ulp=float(fields["max_ulp"]),
                at=fields["at"], count=int(fields["count"]), nonfinite=int(fields["nonfinite"]), seconds=seconds)


def check(rows):
    """Every maximum below the bound, and the maxima the generated comment states still right."""
    failures, maxima = [], {}
    for row in rows:
        fmt = portable_math.FORMATS[row["precision"]]
        key = (row["precision"], row["function"])
        maxima[key] = max(maxima.get(key, 0.0), row["max_ulp"])
        if row["max_ulp"] >= fmt.max_ulp[row["function"]] or row["nonfinite"]:
            failures.append(f"{row['precision']} {row['function']}: {row['max_ulp']} ulp at {row['at']} "
                            f"({row['nonfinite']} non-finite), bound {fmt.max_ulp[row['function']]}")
    for (precision, function), worst in maxima.items():
        stated = portable_math.FORMATS[precision].measured[function]
        if math.ceil(worst * 100) / 100 != stated:
            failures.append(f"{precision} {function}: measured {worst:.4f} ulp, the comment states {stated}: "
                            "update measured= in codegen/portable_math.py")
    return failures


def report(rows):
    lines = ["# Portable math: measured accuracy", "",
             "Every maximum must be below 1 ulp, and the maxima rounded up to 0.01 ulp are what the generated "
             "comment states (codegen/portable_math.py, measured=).", "",
             "Written by `make mathcheck` (c_runtime/firmware/mathcheck.py; C side c_runtime/firmware/mathcheck.c) on "
             f"{platform.machine()}, {platform.system()}, gcc -O2 -ffp-contract=off. Error in ulp of the result's "
             "binade against the exact value: f32 against glibc's double functions (correct to ~2^-52, far below "
             "one float ulp), every float in the range; f64 against MPFR at 160 bits, random arguments (half "
             "uniform in value, half uniform in the bit pattern, so every binade is sampled).", "",
             "| precision | function | range | inputs | max error (ulp) | at | stated bound | seconds |",
             "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        bound = portable_math.FORMATS[row["precision"]].max_ulp[row["function"]]
        what = ("every n" if row["function"] in PHASE else "every float") if row["mode"] == "exhaustive" else "random"
        lines.append(f"| {row['precision']} | {row['function']} | [{row['lo']}, {row['hi']}] | "
                     f"{row['count']:,} ({what}) | {row['max_ulp']:.4f} | {row['at']} | {bound} | {row['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def reference_report(reference, n):
    lines = ["", "## The reference (69) of _step_counts from the NCO phase", "",
             f"c_runtime/firmware/refcheck.c: qd = a sin(phi) + b, qd' = a omega cos(phi), qd'' = -a omega^2 sin(phi) at "
             f"phi = 2 pi n / 2^32 for n = 0, +-2^29, 2^31 and {n:,} random n, from generated/pid's phase_sincos and "
             "reference_phase_eq69 (the same in every controller), against long double (the quadrant by exact "
             "identities) with the controller's a, b and realised omega (configs/paper.toml) taken as exact.", "",
             "| precision | output | max error (ulp) | max error (abs) |", "|---|---|---|---|"]
    for (precision, output), (ulp, err) in reference.items():
        lines.append(f"| {precision} | {output} | {ulp:.4f} | {err:.3e} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="sampled (seconds), for make test")
    parser.add_argument("--out", help="write the Markdown report here")
    parser.add_argument("--build", default=str(REPO / "build" / "mathcheck"))
    parser.add_argument("--jobs", type=int, default=2, help="checker processes at a time")
    args = parser.parse_args(argv)
    exe = build(Path(args.build))
    jobs = []
    for function in FUNCTIONS:
        if args.quick:
            jobs.append(("f32", function, "sample", 1_000_000, None))
            jobs.append(("f64", function, "sample", 50_000, None))
            if CORE[function]:
                jobs.append(("f64", function, "sample", 50_000, CORE[function]))
        else:
            jobs.append(("f32", function, "exhaustive", 0, None))
            if function in f32_parts():
                jobs.append(("f32", function, "exhaustive", 0, f32_parts()[function]))
            jobs.append(("f64", function, "sample", 10_000_000, None))
            if CORE[function]:
                jobs.append(("f64", function, "sample", 10_000_000, CORE[function]))
    # one process per job, two at a time (each well under the per-process CPU budget)
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run, exe, p, f, mode, n, 1, interval) for p, f, mode, n, interval in jobs]
        rows = []
        for future in futures:
            rows.append(future.result())
            row = rows[-1]
            print(f"{row['precision']} {row['function']} [{row['lo']}, {row['hi']}]: {row['max_ulp']:.4f} ulp "
                  f"({row['count']:,} inputs, {row['seconds']:.0f} s)", flush=True)
    n_ref = 100_000 if args.quick else 10_000_000
    reference = run_reference(build_reference(Path(args.build)), n_ref)
    text = report(rows) + reference_report(reference, n_ref)
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
    failures = check(rows) + check_reference(reference, exact=not args.quick)
    if failures:
        print("mathcheck: errors above the stated bounds:\n  " + "\n  ".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
