"""The build matrix (issue 19): the generated kit compiled the ways a user's project might compile
it, each build judged refused at compile time (the headers' #error), refused by _init
(FAULT_BUILD_FLAGS: the contraction and reassociation probe) or bit-identical to the reference
build over the processor-in-the-loop input set.

    python c_runtime/firmware/build_matrix.py        # prints the table (make firmware writes it)

Builds: gcc 12 and clang 14 on x86-64 over a sample of -std=c99/gnu99/gnu11/gnu17 x -O0/-O2/-O3/-Os
(each standard and each level at least twice per compiler, -march=native on all but two), every
unsafe float flag on both compilers, and arm-none-eabi-gcc -std=gnu11 (no -ffp-contract=off) for
the Cortex-M4F under QEMU. The reference: gcc -std=c99 -O2 -ffp-contract=off on x86-64. One
build compiles every controller of both precisions into one executable (c_runtime/target/
matrix_main.c), so the matrix costs one compiler process per build. Inputs: per controller the
PIL records of c_runtime/firmware/firmware.py (its closed loop with NaN/Inf samples, jumps, missed
periods, a restart; raw 32-bit and 16-bit counters that wrap, a count jump, a repeated tick,
missed ticks) plus a pause longer than tick_span on the 16-bit counters (a re-prime).
"""
import concurrent.futures
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import firmware  # noqa: E402

REPO = firmware.REPO
TARGET_DIR = firmware.TARGET_DIR
REFERENCE_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
NATIVE = ("-march=native",)
# (standard, level): each standard and each level twice per compiler
SAMPLE = (("c99", "-O0"), ("c99", "-O3"), ("gnu99", "-O2"), ("gnu99", "-Os"), ("gnu11", "-O3"),
          ("gnu11", "-O0"), ("gnu17", "-Os"), ("gnu17", "-O2"))
UNSAFE = {"gcc": ("-ffast-math", "-Ofast", "-ffinite-math-only", "-funsafe-math-optimizations",
                  "-fassociative-math -fno-signed-zeros -fno-trapping-math", "-freciprocal-math",
                  "-fno-signed-zeros", "-ffp-contract=fast"),
          "clang": ("-ffast-math", "-Ofast", "-ffinite-math-only", "-funsafe-math-optimizations",
                    "-fassociative-math -fno-signed-zeros -fno-trapping-math", "-freciprocal-math",
                    "-fno-signed-zeros", "-ffp-contract=fast", "-fno-honor-nans", "-fno-honor-infinities",
                    "-ffp-model=fast")}
MATRIX_RECORD = [("mode", "<u4"), ("pendulum_count", "<i4"), ("wheel_count", "<i4"), ("tick", "<u4"),
                 ("q1", "<f8"), ("q2", "<f8"), ("t", "<f8")]  # matrix_main.c's matrix_record
PAUSE = 60  # periods: beyond the 16-bit counters' tick_span (51 with the paper's defaults)


@dataclass(frozen=True)
class Build:
    compiler: str
    flags: tuple
    target: str = "x86-64"

    @property
    def label(self):
        return f"{self.compiler} {' '.join(self.flags)}"

    @property
    def slug(self):
        return "".join(ch if ch.isalnum() else "_" for ch in f"{self.target}_{self.label}")


def builds():
    """Every build of the matrix, the reference first."""
    out = [Build("gcc", REFERENCE_FLAGS)]
    for compiler in ("gcc", "clang"):
        for k, (std, level) in enumerate(SAMPLE):
            native = NATIVE if k not in (0, 3) else ()  # two builds without -march=native
            out.append(Build(compiler, (f"-std={std}", level, *native)))
        for flag in UNSAFE[compiler]:
            out.append(Build(compiler, ("-std=gnu11", "-O2", *NATIVE, *flag.split())))
    out.append(Build(firmware.CC, ("-std=gnu11", "-O2"), target="cortex-m4"))
    return out


def inputs(folder):
    """matrix_<controller>.bin per controller: the PIL records (firmware.fault_cases) as
    matrix_main.c reads them, with a pause of PAUSE periods in the 16-bit section."""
    import numpy as np
    folder.mkdir(parents=True, exist_ok=True)
    for controller in firmware.CONTROLLER_NAMES:
        records, _ = firmware.record_inputs(controller)
        pil = firmware.fault_cases(records)
        out = np.zeros(len(pil), dtype=MATRIX_RECORD)
        for name in pil.dtype.names:
            out[name] = pil[name]
        sixteen = int(np.flatnonzero(out["mode"] == 2)[0])
        pause = sixteen + 1 + (len(out) - sixteen) // 2
        out["tick"][pause:] += PAUSE  # the ticks go on during the pause, the counts are where they stood
        (folder / f"matrix_{controller}.bin").write_bytes(out.tobytes())


def _sources(build):
    kit = firmware.GENERATED
    precisions = ("f32",) if build.target == "cortex-m4" else ("f32", "f64")
    return [kit / c / f"iwp_{c}_{p}.c" for p in precisions for c in firmware.CONTROLLER_NAMES]


def compile_build(build, folder):
    """The build's executable, or (None, compiler output) when it does not compile."""
    folder.mkdir(parents=True, exist_ok=True)
    kit = firmware.GENERATED
    includes = [f"-I{kit / c}" for c in firmware.CONTROLLER_NAMES] + [f"-I{kit / 'sim'}", f"-I{TARGET_DIR}"]
    if build.target == "cortex-m4":
        exe = folder / "matrix.elf"
        args = [build.compiler, *firmware.M4.cpu, *build.flags, *includes, "-DIWP_MATRIX_F64=0", "-nostartfiles",
                "-T", TARGET_DIR / "mps2_an386.ld", "-Wl,--gc-sections", TARGET_DIR / "startup.c",
                TARGET_DIR / "semihost.c", TARGET_DIR / "matrix_main.c", *_sources(build), "-lm", "-lc", "-lgcc",
                "-o", exe]
    else:
        exe = folder / "matrix"
        args = [build.compiler, *build.flags, *includes, TARGET_DIR / "matrix_main.c", TARGET_DIR / "io_host.c",
                *_sources(build), "-o", exe]
    result = subprocess.run([str(a) for a in args], capture_output=True, text=True, cwd=folder)
    if result.returncode != 0:
        return None, result.stderr
    return exe, ""


@dataclass
class Outcome:
    build: Build
    verdict: str = ""             # "refused (#error)", "refused (_init)", "bit-identical", "DIFFERS", ...
    refused_at_compile: bool = False
    init: dict = field(default_factory=dict)    # (controller, precision) -> init status
    differ: dict = field(default_factory=dict)  # (controller, precision) -> differing periods
    nan_only: dict = field(default_factory=dict)  # ... -> periods differing only in a NaN's sign or payload
    message: str = ""

    @property
    def ok(self):
        return self.verdict.startswith(("refused", "bit-identical"))


def run_build(build, root, input_folder):
    folder = root / build.slug
    if folder.exists():
        shutil.rmtree(folder)
    exe, errors = compile_build(build, folder)
    outcome = Outcome(build)
    if exe is None:
        outcome.refused_at_compile = "#error" in errors and "iwp:" in errors
        line = next((x for x in errors.splitlines() if "#error" in x), errors.strip().splitlines()[-1:] or [""])
        outcome.message = line.split("#error", 1)[-1].strip().strip('"') if outcome.refused_at_compile else errors
        outcome.verdict = "refused (#error)" if outcome.refused_at_compile else "DOES NOT COMPILE"
        return outcome
    for path in input_folder.glob("matrix_*.bin"):
        shutil.copy(path, folder / path.name)
    if build.target == "cortex-m4":
        text = firmware.qemu(exe, firmware.M4.machine, folder, timeout=600)
    else:
        text = subprocess.run([str(exe)], capture_output=True, text=True, cwd=folder, check=True).stdout
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in ("f32", "f64"):
            outcome.init[(parts[0], parts[1])] = int(parts[2])
    return outcome


def judge(outcome, reference_folder, root, build_flags_bit, n_records):
    """The verdict of a build that compiled: every controller refused by _init with
    FAULT_BUILD_FLAGS, or its outputs equal the reference's."""
    if outcome.refused_at_compile or outcome.verdict:
        return outcome
    folder = root / outcome.build.slug
    refused = [k for k, s in outcome.init.items() if s == build_flags_bit]
    others = [k for k, s in outcome.init.items() if s not in (0, build_flags_bit)]
    for key in outcome.init:
        if outcome.init[key] != 0:
            continue
        ours = (folder / f"out_{key[0]}_{key[1]}.bin").read_bytes()
        theirs = (reference_folder / f"out_{key[0]}_{key[1]}.bin").read_bytes()
        n = n_records[key[0]]
        outcome.differ[key] = firmware.differing_records(ours, theirs, n)
        if outcome.differ[key]:
            nan_only = outcome.differ[key] - firmware.differing_records(canonical_nans(ours, n, key[1]),
                                                                        canonical_nans(theirs, n, key[1]), n)
            outcome.differ[key] -= nan_only
            outcome.nan_only[key] = nan_only
    differing = {k: v for k, v in outcome.differ.items() if v}
    if others:
        outcome.verdict = f"INIT FAILED {others}"
    elif differing:
        outcome.verdict = "DIFFERS: " + ", ".join(f"{c} {p} {v} periods" for (c, p), v in sorted(differing.items()))
    elif refused and len(refused) == len(outcome.init):
        outcome.verdict = "refused (_init: FAULT_BUILD_FLAGS)"
    elif refused:
        outcome.verdict = (f"refused (_init) by {len(refused)} of {len(outcome.init)}, the rest bit-identical")
    else:
        outcome.verdict = "bit-identical"
    nan_periods = sum(outcome.nan_only.values())
    if nan_periods and not differing:
        outcome.verdict += f" (NaN sign aside: {nan_periods} faulted periods)"
    return outcome


OUTPUT_REALS = 11  # the output struct: tau, tau_unsaturated, y, dy, s, x[6]


def canonical_nans(data, n, precision):
    """matrix_main.c's records with every NaN of the output struct made the one quiet NaN. On a
    faulted step out->x may hold a NaN (the reference of a NaN time): IEEE 754 leaves its sign and
    payload to the instruction order (x86's default NaN has the sign set; which operand's NaN an
    operation passes on depends on how the compiler ordered them), so builds may differ there."""
    import numpy as np
    size = len(data) // n
    real = np.float32 if precision == "f32" else np.float64
    offset = 4 if precision == "f32" else 8  # the output struct after the uint32 status, aligned
    rows = np.frombuffer(data, dtype=np.uint8).reshape(n, size).copy()
    width = np.dtype(real).itemsize
    block = rows[:, offset:offset + OUTPUT_REALS * width].copy().view(real)
    block[np.isnan(block)] = real("nan")
    rows[:, offset:offset + OUTPUT_REALS * width] = block.view(np.uint8)
    return rows.tobytes()


def run_matrix(root=None, jobs=None):
    """Every build of builds() compiled, run and judged: [Outcome], the reference first."""
    import numpy as np

    from simulation import binding
    root = Path(root or firmware.BUILD / "matrix")
    root.mkdir(parents=True, exist_ok=True)
    input_folder = root / "inputs"
    inputs(input_folder)
    n_records = {c: len(np.fromfile(input_folder / f"matrix_{c}.bin", dtype=MATRIX_RECORD))
                 for c in firmware.CONTROLLER_NAMES}
    spec = binding.read_specs(firmware.GENERATED, binding.read_manifest(firmware.GENERATED), "f32")["pid"]
    build_flags_bit = next(b["value"] for b in spec["status_bits"] if b["name"] == "FAULT_BUILD_FLAGS")
    all_builds = builds()
    jobs = jobs or os.cpu_count() or 1
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        outcomes = list(pool.map(lambda b: run_build(b, root, input_folder), all_builds))
    reference = outcomes[0]
    if reference.verdict or any(s != 0 for s in reference.init.values()) or len(reference.init) != 8:
        raise firmware.FirmwareError(f"build matrix: the reference build failed: {reference}")
    reference.verdict = "reference"
    reference_folder = root / reference.build.slug
    for outcome in outcomes[1:]:
        judge(outcome, reference_folder, root, build_flags_bit, n_records)
    return outcomes, n_records


def tool_versions():
    first = lambda args: subprocess.run(args, capture_output=True, text=True).stdout.splitlines()[0]  # noqa: E731
    return {"gcc": first(["gcc", "--version"]), "clang": first(["clang", "--version"]),
            firmware.CC: first([firmware.CC, "--version"])}


def report_section(outcomes, n_records):
    """results/firmware.md's section (its own function: make firmware appends it)."""
    versions = tool_versions()
    lines = ["## Build matrix: the kit compiled as a user's project might compile it", "",
             "Written by `make firmware` (c_runtime/firmware/build_matrix.py; `make test` runs the same matrix in "
             "tests/test_build_matrix.py). Each build compiles every controller of both precisions (the M4: f32) "
             "with only the flags shown into one executable (c_runtime/target/matrix_main.c) and runs the "
             "processor-in-the-loop input set of each controller (c_runtime/firmware/firmware.py fault_cases: "
             f"{', '.join(f'{c} {n}' for c, n in n_records.items())} periods: NaN/Inf samples, jumps, missed "
             "periods, a restart, 32- and 16-bit counters that wrap, a count jump, a repeated tick, missed "
             f"ticks) plus a pause of {PAUSE} periods on the 16-bit counters (beyond tick_span: a re-prime). "
             "Per period the status and the raw bytes of the output and state structs are compared with the "
             "reference build, `gcc " + " ".join(REFERENCE_FLAGS) + "` on x86-64. A build must be refused at "
             "compile time (the headers' `#error`), refused by `_init` (FAULT_BUILD_FLAGS: the probe of "
             "contraction and reassociation in each controller's translation unit) or bit-identical.", "",
             "Compilers: " + "; ".join(f"{k}: {v}" for k, v in versions.items()) + f". Host: {firmware.machine()}.",
             "", *firmware._head("compiler", "target", "flags", "verdict", "detail")]
    for o in outcomes:
        detail = o.message if o.refused_at_compile else ""
        lines.append(firmware._cells(o.build.compiler, o.build.target, "`" + " ".join(o.build.flags) + "`",
                                     o.verdict, detail))
    bad = [o for o in outcomes[1:] if not o.ok]
    lines += ["", f"{len(outcomes) - 1} builds besides the reference: "
              + (f"{len(bad)} neither refused nor bit-identical." if bad else
                 "every one refused or bit-identical."), ""]
    return "\n".join(lines)


if __name__ == "__main__":
    outcomes, n = run_matrix()
    print(report_section(outcomes, n))
    sys.exit(0 if all(o.ok for o in outcomes[1:]) else 1)
