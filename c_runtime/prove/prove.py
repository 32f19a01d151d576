"""`make prove`: Frama-C on every generated controller and precision, in the driver's modes.

    python c_runtime/prove/prove.py --out results/proof.md            # all 8 builds, every default mode
    python c_runtime/prove/prove.py --modes reachable --precisions f32 pid rac

For each build the driver (driver.py, written from the spec JSON) or the contract (contract.py)
and the generated controller source go through `frama-c -eva` (or `-wp`), --jobs analyses at a
time (each frama-c is single-threaded; default min(2, cores)), the slowest first. A build whose
inputs (the tools' versions, the options, the driver, the generated source and header without
their comments: inputs_digest) are those of its saved result in build/prove is not analysed
again, unless --fresh. Every alarm Eva emits (undefined behaviour, out-of-bounds and
uninitialised reads, signed overflow, division by zero, shifts, float-to-int overflow) and the
status of every assertion of the driver come from Frama-C's CSV report (-report-csv), the alarm
count from Eva's summary; both must agree. The report is results/proof.md.
"""
import argparse
import concurrent.futures
import csv
import dataclasses
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import wp_contract  # noqa: E402
import driver  # noqa: E402

REPO = HERE.parents[1]
GENERATED = REPO / "generated"
BUILD = REPO / "build" / "prove"
PRECISIONS = ("f32", "f64")
FRAMA_C = os.environ.get("IWP_FRAMA_C", "frama-c")
# IEEE semantics (Inf and NaN are values, not alarms: the properties say where they may not be),
# a 32-bit target's types (the Cortex-M firmware), the driver's split status kept apart
# through the return of each function
# every fixed-count loop unrolled (the NNC's 50 input weights in _check_params and the step;
# -eva-precision 2 alone unrolls 32 and tracks 40 array cells), then per mode the lowest precision
# level that proves every build (measured on Frama-C 25: the reachable states at 2 in 4-25 s of CPU
# where 5 took minutes; the arbitrary parameters need 5: at 2, without the octagon and gauges
# domains, rac and nnc f64 get 15 alarms in count_setup's and wrap_position's integer bounds
# against the free parameters)
EVA_OPTIONS = ("-machdep", "x86_32", "-warn-special-float", "none", "-eva-split-return", "full",
               "-eva-auto-loop-unroll", "128", "-eva-plevel", "150")
EVA_PRECISION = {"reachable": 2, "arbitrary": 5, "nonfinite": 2}
# the contract mode: WP on _step_counts (contract.py), Qed's simplifier then Z3 (Debian's why3 and
# z3) on what it leaves, 30 s a goal
MODES = driver.MODES
# beyond the required modes, reported and not required (make prove's exit status ignores them):
# nonfinite, the reachable driver with every operation that makes an infinity or a NaN an alarm
# (-warn-special-float non-finite), i.e. no Inf or NaN anywhere in the step, not only in tau (run
# by default); contract, WP on _step_counts' contract (contract.py), run only when asked
# (--modes contract): on Frama-C 25 its goal generation for pid f32 did not end within 3 CPU
# minutes (47 min on the shared machine), so it is no part of a practical make prove yet
REPORTED_MODES = ("nonfinite", "contract")
WP_OPTIONS = ("-machdep", "x86_32", "-ulevel", str(wp_contract.UNROLL), "-wp", "-wp-prover", "qed,z3",
              "-wp-timeout", "30", "-wp-par", "1")
# check_params' chain of && tests: kept apart, each test narrows the parameter it reads
SLEVEL_FUNCTIONS = ("check_params:5000",)
# Eva's alarm kinds as the CSV report names them (Frama-C's Alarms module)
ALARM_KINDS = {"division_by_zero", "mem_access", "index_bound", "pointer_value", "shift", "signed_overflow",
               "unsigned_overflow", "signed_downcast", "unsigned_downcast", "float_to_int", "is_nan_or_infinite",
               "is_nan", "function_pointer", "initialization", "dangling_pointer", "differing_blocks",
               "separation", "overlap", "bool_value", "pointer_comparison", "invalid_shift"}


class ProveError(RuntimeError):
    """Frama-C is missing or an analysis did not run to its summary."""


@dataclass
class Result:
    controller: str
    precision: str
    mode: str
    alarms: list = field(default_factory=list)      # (line, function, text) of the source
    properties: dict = field(default_factory=dict)  # driver property -> (valid count, total, [unknown texts])
    seconds: float = 0.0          # wall
    cpu_seconds: float = 0.0      # user + system of the frama-c process
    max_rss_mb: float = 0.0
    summary_alarms: int = -1
    level: int = 0                # -eva-precision (0: the contract, WP)
    reused: bool = False          # taken from build/prove (inputs unchanged), not run now

    @property
    def proven(self):
        """Eva: no alarm, and every non-relational property proven (driver.RELATIONAL: see there).
        The contract: every property WP was given proven."""
        if self.mode == "contract":
            return all(self.properties[p][1] > 0 and self.properties[p][0] == self.properties[p][1]
                       for p in contract.PROPERTIES)
        relational = driver.RELATIONAL.get(_driver_mode(self.mode), ())
        asserted = all(self.properties[p][1] > 0 for p in ("tau_finite", "tau_bounded", "fault_tau_zero"))
        return not self.alarms and asserted and all(
            v == t for name, (v, t, _) in self.properties.items() if name not in relational)


def frama_c_version():
    """The versions of Frama-C and, when installed, of the Why3 and Z3 WP runs (one line)."""
    if shutil.which(FRAMA_C) is None:
        raise ProveError(f"prove: {FRAMA_C} not found: `make prove` installs Debian's frama-c-base")
    out = subprocess.run([FRAMA_C, "-version"], capture_output=True, text=True, check=True).stdout.strip()
    versions = [out.splitlines()[0]]
    for tool, flag in (("why3", "--version"), ("z3", "--version")):
        if shutil.which(tool):
            line = subprocess.run([tool, flag], capture_output=True, text=True).stdout.strip().splitlines()
            versions.append(line[0] if line else tool)
    return "; ".join(versions)


def _property_of(assertion_name):
    for prop in driver.PROPERTIES:
        if assertion_name == prop or assertion_name.startswith(prop + "_"):
            return prop
    return None


def eva_options(prefix, level, mode="reachable"):
    """Eva's options for one build and mode at an -eva-precision level."""
    options = list(EVA_OPTIONS)
    if mode == "nonfinite":
        options[options.index("-warn-special-float") + 1] = "non-finite"
    return ["-eva", *options, "-eva-precision", str(level), "-eva-slevel-function",
            ",".join(f"{prefix}_{f}" for f in SLEVEL_FUNCTIONS)]


def wp_options(prefix, inlined):
    """WP's options for one build's contract: every static function inlined, _step_counts proven."""
    return [*WP_OPTIONS, "-inline-calls", ",".join(inlined), "-wp-fct", f"{prefix}_step_counts"]


def why3_config(build):
    """The Why3 configuration WP reads (WHY3CONFIG): `why3 config detect` once into build/prove,
    so nothing is written into the home directory."""
    path = Path(build).resolve() / "why3.conf"
    if not path.exists():
        if shutil.which("why3") is None:
            raise ProveError("prove: why3 not found: `make setup` installs Debian's why3 and z3")
        path.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(["why3", "config", "detect"], env={**os.environ, "WHY3CONFIG": str(path)},
                       capture_output=True, text=True, check=True)
    return path


def _driver_mode(mode):
    return "reachable" if mode == "nonfinite" else mode


def _work(build, controller, precision, mode):
    return Path(build).resolve() / f"iwp_{controller}_{precision}_{mode}"


# a C comment (not an ACSL one, /*@ or //@), a string or a character literal
_C_TOKEN = re.compile(r'/\*(?!@).*?\*/|//(?!@)[^\n]*|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'', re.S)


def code_of(text):
    """C text without its comments, each replaced by its newlines (the lines of an alarm stay
    where they were): what Frama-C reads. ACSL annotations are kept."""
    def keep(match):
        token = match.group(0)
        return token if token[0] in "\"'" else "\n" * token.count("\n") or " "
    return _C_TOKEN.sub(keep, text)


def inputs_digest(version, options, driver_text, stem):
    """What a result depends on, by content: the tools' versions, the options, the driver and the
    generated source and header without their comments (a comment edit that moves no line keeps
    the cache; no path: a moved tree keeps it too)."""
    h = hashlib.sha256("\0".join([version, *options]).encode())
    for text in (driver_text, code_of(stem.with_suffix(".c").read_text()), code_of(stem.with_suffix(".h").read_text())):
        h.update(hashlib.sha256(text.encode()).digest())
    return h.hexdigest()


def _run_timed(command, cwd, log_path, env=None):
    """Runs one frama-c process; returns (exit code, stdout, wall s, cpu s, max RSS MB) of that
    process alone (os.wait4: the analyses run in parallel, RUSAGE_CHILDREN would mix them)."""
    start = time.monotonic()
    with log_path.open("w") as log:
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, cwd=cwd, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    seconds = time.monotonic() - start
    return (proc.returncode, log_path.read_text(), seconds, usage.ru_utime + usage.ru_stime,
            usage.ru_maxrss / 1024.0)


def analyse(controller, precision, mode, generated=GENERATED, build=BUILD, level=None, reuse=False,
            version=None):
    """One Eva analysis; returns its Result. With reuse, the saved result of an earlier analysis of
    the same inputs (inputs_digest) is returned without running Eva."""
    generated = Path(generated).resolve()
    work = _work(build, controller, precision, mode)
    work.mkdir(parents=True, exist_ok=True)
    spec, _ = driver.load_spec(generated, controller, precision)
    prefix = spec["prefix"]
    stem = generated / controller / prefix
    if mode == "contract":
        inlined = wp_contract.static_functions(stem.with_suffix(".c"), prefix)
        options, text, level = wp_options(prefix, inlined), wp_contract.render(spec), 0
    else:
        level = EVA_PRECISION[mode] if level is None else level
        options, text = eva_options(prefix, level, mode), driver.render(spec, _driver_mode(mode))
    digest = inputs_digest(version or frama_c_version(), options, text, stem)
    saved = work / "result.json"
    if reuse and saved.exists():
        data = json.loads(saved.read_text())
        if data.get("inputs") == digest:
            fields = data["result"]
            fields["alarms"] = [tuple(a) for a in fields["alarms"]]
            fields["properties"] = {k: tuple(v) for k, v in fields["properties"].items()}
            return Result(**fields, reused=True)
    saved.unlink(missing_ok=True)
    if mode == "contract":
        source, _ = wp_contract.write(generated, controller, precision, work)
        env = {**os.environ, "WHY3CONFIG": str(why3_config(build))}
    else:
        source, env = driver.write(generated, controller, precision, _driver_mode(mode), work), None
    csv_path = work / "report.csv"
    csv_path.unlink(missing_ok=True)
    log_path = work / ("wp.log" if mode == "contract" else "eva.log")
    command = [FRAMA_C, "-cpp-extra-args=-I" + str(generated / controller), str(source), str(stem.with_suffix(".c")),
               *options, "-then", "-report-csv", str(csv_path)]
    code, stdout, seconds, cpu, rss = _run_timed(command, work, log_path, env)
    if mode == "contract":
        summary = re.search(r"Proved goals:\s+(\d+) / (\d+)", stdout)
    else:
        summary = re.search(r"(\d+) alarms? generated by the analysis", stdout)
    if code != 0 or summary is None or not csv_path.exists():
        raise ProveError(f"prove: frama-c failed on {prefix} ({mode}), exit {code}: see {log_path}\n"
                         + "\n".join(stdout.splitlines()[-30:]))
    result = Result(controller, precision, mode, seconds=seconds, cpu_seconds=cpu, max_rss_mb=rss,
                    summary_alarms=0 if mode == "contract" else int(summary.group(1)), level=level)
    names = _assertion_names(source)
    own = "postcondition" if mode == "contract" else "user assertion"
    with csv_path.open() as handle:
        for row in csv.DictReader(handle, delimiter="\t"):
            kind, status, where = row["property kind"], row["status"], Path(row["file"]).name
            if kind in ALARM_KINDS and mode != "contract":
                result.alarms.append((where, int(row["line"]), row["function"], row["property"], status))
                continue
            if where == source.name and kind == own:
                name = names.get(int(row["line"]))
                prop = _property_of(name or "")
                if prop is None:
                    continue
                valid, total, unknown = result.properties.get(prop, (0, 0, []))
                ok = status == "Valid"
                result.properties[prop] = (valid + ok, total + 1, unknown + ([] if ok else [row["property"]]))
    for prop in driver.PROPERTIES:
        result.properties.setdefault(prop, (0, 0, []))
    if mode == "contract" and sum(t for _, t, _ in result.properties.values()) != len(names):
        raise ProveError(f"prove: {prefix} (contract): the report has a status for "
                         f"{sum(t for _, t, _ in result.properties.values())} of the contract's {len(names)} "
                         f"properties: see {csv_path}")
    if result.summary_alarms != len(result.alarms):
        raise ProveError(f"prove: {prefix} ({mode}): Eva's summary counts {result.summary_alarms} alarms, its "
                         f"report lists {len(result.alarms)}: see {csv_path}")
    saved_fields = dataclasses.asdict(result)
    saved_fields.pop("reused")
    saved.write_text(json.dumps({"inputs": digest, "result": saved_fields}))
    return result


# the modes' relative cost (CPU seconds on Frama-C 25, results/proof.md); a build's own is its
# source's size (the NNC's is the largest and its analyses the slowest): the slowest start first,
# so the last to finish is a short one
MODE_COST = {"contract": 8, "arbitrary": 4, "reachable": 1, "nonfinite": 1}


def analyse_all(builds, jobs=2, on_result=None, **kwargs):
    """analyse() of every (controller, precision, mode) of builds, jobs at a time (each is one
    single-threaded frama-c process); returns the Results in the order of builds. on_result(r) is
    called as each one ends."""
    generated = Path(kwargs.get("generated", GENERATED))

    def cost(build):
        controller, precision, mode = build
        source = generated / controller / f"iwp_{controller}_{precision}.c"
        return (source.stat().st_size if source.exists() else 1) * MODE_COST.get(mode, 1)

    order = sorted(range(len(builds)), key=lambda i: -cost(builds[i]))
    results = [None] * len(builds)
    version = kwargs.pop("version", None) or frama_c_version()
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(analyse, *builds[i], version=version, **kwargs): i for i in order}
        for future in concurrent.futures.as_completed(futures):
            results[futures[future]] = future.result()
            if on_result:
                on_result(results[futures[future]])
    return results


def _assertion_names(source):
    """{line: ACSL assertion name} of the driver."""
    names = {}
    for number, line in enumerate(Path(source).read_text().splitlines(), 1):
        match = re.search(r"(?:assert|ensures) (\w+):", line)
        if match:
            names[number] = match.group(1)
    return names


def _cell(result, name):
    valid, total, _ = result.properties[name]
    if total == 0:
        return "-"
    text = "proven" if valid == total else f"{valid}/{total} proven"
    relational = name in driver.RELATIONAL.get(_driver_mode(result.mode), ())
    return text + (" (relational)" if relational and valid != total else "")


COLUMNS = (("tau_finite", "tau finite"), ("tau_bounded", "abs(tau) <= saturation"),
           ("tau_within_range", "abs(tau) <= max saturation"), ("fault_tau_zero", "tau = 0 on a fault"),
           ("fault_unchanged", "state unchanged on a fault (elements)"))


# Why the nonfinite mode's alarms are there, by the function they are in (docs/proof.md, "No
# infinity or NaN anywhere", reviewed on Frama-C 25's alarms of every build); an alarm in any
# other function, or in a required mode, is reported as not explained
NONFINITE_WHY = {
    "build_probe": "false: _init's probe reads volatile operands, any value (NaN too) for Eva",
    "velocity_estimate": "imprecision: the committed estimates widen to +-FLT_MAX, the jump check bounds them",
    "control": "imprecision from the widened velocity estimates, or real where the integral or an adaptive "
               "estimate grows without bound (caught: NONFINITE_OUTPUT, tau = 0)",
    "add": "real: the integral or adaptive estimate has no bound over an unbounded run (caught: "
           "NONFINITE_OUTPUT, tau = 0)",
    "from_bits": "imprecision: a float made from bits is any float for Eva",
    "kernel": "imprecision: the argument comes from a float made from bits",
    "activation": "imprecision: the NN's inputs include the velocity estimates, widened to +-FLT_MAX",
    "tanh": "imprecision: exp of an argument Eva does not bound (the NN's widened inputs)",
}
ADAPTIVE_WHY = ("real: an adaptive estimate has no projection and may grow without bound over an unbounded "
                "run (caught: NONFINITE_OUTPUT, tau = 0)")


def explain(result, function, text=""):
    """The reason for an alarm of the nonfinite mode, or None."""
    if result.mode != "nonfinite":
        return None
    if "adaptive" in text:
        return ADAPTIVE_WHY
    name = function.removeprefix(f"iwp_{result.controller}_{result.precision}_")
    for key, why in NONFINITE_WHY.items():
        if name == key or name.startswith(key + "_") or name.endswith("_" + key):
            return why
    return None


def _contract_of(results, r):
    return next((c for c in results if c.mode == "contract" and (c.controller, c.precision) == (r.controller,
                                                                                           r.precision)), None)


def report(results, version, command, jobs=1):
    """results/proof.md: one row per build and mode, then each remaining alarm and unknown."""
    lines = [
        "# Frama-C: run-time errors and the output contract of the generated controllers",
        "",
        f"Written by `{command}` (c_runtime/prove/prove.py) on generated/; {version}. Eva: "
        f"`{' '.join(EVA_OPTIONS)} -eva-precision <level> -eva-slevel-function <prefix>_{SLEVEL_FUNCTIONS[0]}`; "
        + (f"WP (the contract mode): `{' '.join(WP_OPTIONS)} -inline-calls <the static functions> -wp-fct "
           "<prefix>_step_counts`; " if any(r.mode == "contract" for r in results) else "")
        + f"{jobs} analyses at a time. The times are those of the frama-c process that "
        "produced each result (wall on a shared machine, and CPU: user + system); an unchanged build's result "
        "is the saved one, build/prove/<build>/result.json, keyed by the SHA-256 of the tools' versions, the "
        "options, the driver or contract and the generated source and header. What is proven and under "
        "which assumptions: [docs/proof.md](../docs/proof.md).",
        "",
        "| controller | precision | mode | level | alarms | " + " | ".join(title for _, title in COLUMNS)
        + " | proven | wall s | CPU s | memory MB |",
        "|---|---|---|---:|---:|" + "---|" * len(COLUMNS) + "---|---:|---:|---:|",
    ]
    for r in results:
        cells = " | ".join(_cell(r, name) for name, _ in COLUMNS)
        level = "-" if r.mode == "contract" else r.level
        alarms = "-" if r.mode == "contract" else len(r.alarms)
        verdict = "yes" if r.proven else "no (reported)" if r.mode in REPORTED_MODES else "NO"
        lines.append(f"| {r.controller} | {r.precision} | {r.mode} | {level} | {alarms} | {cells} "
                     f"| {verdict} | {r.seconds:.0f} | {r.cpu_seconds:.0f} "
                     f"| {r.max_rss_mb:.0f} |")
    lines += ["", "\"proven\": for Eva (reachable, arbitrary), no alarm and every property proven but the "
              "relational ones (c_runtime/prove/driver.py RELATIONAL: a relation between two variables, which "
              "Eva's non-relational domains do not keep); for the contract (c_runtime/prove/wp_contract.py), every "
              "goal WP was given proven: the relational properties, for every state and any parameters.",
              "", "## Remaining alarms", ""]
    alarms = [(r, a) for r in results for a in r.alarms]
    if not alarms:
        lines.append("None: Eva emitted no alarm in any build and mode.")
    for r, (where, line, function, text, status) in alarms:
        why = explain(r, function, text)
        lines.append(f"- {r.controller} {r.precision} {r.mode}: {where}:{line} in {function}: `{text}` ({status})"
                     + (f": {why}" if why else ": not explained (see docs/proof.md)"))
    lines += ["", "## Relational properties", ""]
    for r in results:
        for name in driver.RELATIONAL.get(r.mode, ()):
            unknown = r.properties[name][2]
            if not unknown:
                continue
            c = _contract_of(results, r)
            where = ("proven by WP (contract row)" if c is not None and c.properties[name][0] == c.properties[name][1]
                     and c.properties[name][1] > 0 else "NOT proven by WP either" if c is not None
                     else "the contract mode did not run")
            shown = sorted({u.split(" ")[0].removeprefix("s.").removeprefix("-s.") for u in unknown})
            lines.append(f"- {r.controller} {r.precision} {r.mode}, {name}, unknown to Eva ({len(shown)}): {where}")
    for c in results:
        if c.mode != "contract":
            continue
        for name in contract.PROPERTIES:
            for text in c.properties[name][2]:
                lines.append(f"- {c.controller} {c.precision} contract, {name} not proven: `{text}`")
    return "\n".join(lines) + "\n"


def kit_controllers(generated=GENERATED):
    """The controllers of a kit, in its manifest.json's order (the list is the kit's, never typed here)."""
    return list(json.loads((Path(generated) / "manifest.json").read_text())["controllers"])


def main(argv=None):
    parser = argparse.ArgumentParser(description="make prove: Frama-C Eva on the generated controllers")
    parser.add_argument("controllers", nargs="*", help="default: every controller of the kit (--generated)")
    parser.add_argument("--precisions", default=",".join(PRECISIONS))
    parser.add_argument("--modes", default=",".join(MODES + ("nonfinite",)),
                        help=f"of {MODES + REPORTED_MODES} (default %(default)s)")
    parser.add_argument("--generated", default=str(GENERATED))
    parser.add_argument("--build", default=str(BUILD))
    parser.add_argument("--out", default=None, help="the Markdown report (results/proof.md)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="analyses at a time (each is one single-threaded frama-c; default min(2, cores))")
    parser.add_argument("--level", type=int, default=None,
                        help=f"-eva-precision of every Eva mode (default per mode: {EVA_PRECISION})")
    parser.add_argument("--fresh", action="store_true",
                        help="run every analysis again, even one whose inputs are unchanged since build/prove")
    args = parser.parse_args(argv)
    version = frama_c_version()
    builds = [(c, p, m) for c in (args.controllers or kit_controllers(args.generated))
              for p in args.precisions.split(",") for m in args.modes.split(",")]

    def show(r):
        print(f"{r.controller} {r.precision} {r.mode}: {len(r.alarms)} alarms, "
              + ", ".join(f"{p} {_cell(r, p)}" for p in driver.PROPERTIES)
              + f", {r.seconds:.0f} s" + (" (unchanged: the saved result)" if r.reused else ""), flush=True)

    results = analyse_all(builds, jobs=args.jobs, on_result=show, generated=args.generated, build=args.build,
                          reuse=not args.fresh, version=version, level=args.level)
    if args.out:
        defaults = parser.parse_args(["--out", args.out])
        same = {k: v for k, v in vars(args).items() if k not in ("jobs", "fresh")} == \
            {k: v for k, v in vars(defaults).items() if k not in ("jobs", "fresh")}
        command = "make prove" if same else "python c_runtime/prove/prove.py " + " ".join(
            sys.argv[1:] if argv is None else argv)
        Path(args.out).write_text(report(results, version, command, args.jobs))
    failed = [r for r in results if not r.proven and r.mode not in REPORTED_MODES]
    for r in failed:
        print(f"prove: {r.controller} {r.precision} {r.mode}: not proven", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (ProveError, driver.DriverError) as error:
        print(error, file=sys.stderr)
        sys.exit(2)
