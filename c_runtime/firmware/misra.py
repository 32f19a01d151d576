"""MISRA C:2012 as far as cppcheck's misra addon checks it, on the generated controllers (both
precisions) and on the portable math (codegen/portable_math.py, every function emitted).

The deviations (rule, where, why) live in codegen/misra_deviations.toml; each [[deviation]] is
a cppcheck suppression (misra-c2012-RULE:PATTERN), applied in `deviated` to one raw run (cppcheck
checks each unit once). `findings()` gives what cppcheck reports beyond the deviations;
tests/test_misra.py asserts there is none, and the command exits 1 when there is any.

    python c_runtime/firmware/misra.py [--report results/misra.md]
"""
import argparse
import json
import collections
import fnmatch
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from codegen import portable_math  # noqa: E402

DEVIATIONS = REPO / "codegen" / "misra_deviations.toml"
BUILD = REPO / "build" / "misra"
PRECISIONS = ("f32", "f64")
_FINDING = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):misra-c2012-(?P<rule>[\d.]+)$")


class MisraError(RuntimeError):
    """cppcheck missing or failing, or a malformed deviations file."""


def deviations(path=DEVIATIONS):
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise MisraError(f"{path}: not valid TOML: {error}") from error
    unknown = sorted(set(data) - {"deviation"})
    if unknown:
        raise MisraError(f"{path}: unknown section {', '.join(unknown)}: expected only [[deviation]] entries "
                         "(rule, where, why); a finding is either deviated or fixed in the templates")
    for i, entry in enumerate(data.get("deviation", [])):
        missing = [k for k in ("rule", "where", "why") if not entry.get(k)]
        if missing:
            raise MisraError(f"{path}: [[deviation]] #{i + 1} ({entry.get('rule', '?')}) lacks {', '.join(missing)}")
    data.setdefault("deviation", [])
    return data


def deviated(path, rule, data, prefixes=("iwp_",)):
    """Whether a finding of rule in file path is a deviation: cppcheck's own suppression match
    (misra-c2012-RULE:PATTERN, a glob over the path as cppcheck reports it, {prefix} each checked
    kit's C prefix), applied to one raw run so that cppcheck checks the kit once, not once with and
    once without the list."""
    return any(d["rule"] == rule and fnmatch.fnmatchcase(path, d["where"].format(prefix=p))
               for d in data["deviation"] for p in prefixes)


def _cppcheck(source, include, platform):
    if shutil.which("cppcheck") is None:
        raise MisraError("cppcheck not found: run `make setup` (it installs cppcheck)")
    args = ["cppcheck", "--addon=misra", "--std=c99", f"--platform={platform}", f"-I{include}", "--quiet",
            "--template={file}:{line}:{id}", "--error-exitcode=0"]
    result = subprocess.run([*args, str(source)], capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        raise MisraError(f"cppcheck failed on {source}:\n{result.stdout}{result.stderr}")
    found = []
    for line in result.stderr.splitlines():
        m = _FINDING.match(line.strip())
        if m:
            found.append((m["file"], int(m["line"]), m["rule"]))
        elif line.strip():
            raise MisraError(f"cppcheck on {source}: unexpected output {line!r}")
    return found


def portable_math_unit(precision, folder):
    """A translation unit using every portable function, so that all of them are checked."""
    folder.mkdir(parents=True, exist_ok=True)
    real = "float" if precision == "f32" else "double"
    p = f"iwp_pm_{precision}"
    header = folder / f"portable_math_{precision}.h"  # not matched by the controllers' *iwp_* deviations
    header.write_text("\n".join([f"#ifndef {p.upper()}_H", f"#define {p.upper()}_H", portable_math.render_guard(portable_math.uses_vector_select(precision)),
                                 "#include <stdbool.h>", "#include <stdint.h>", portable_math.render(p, precision),
                                 "#endif", ""]))
    unit = folder / f"portable_math_{precision}_use.c"
    unit.write_text(f'#include "portable_math_{precision}.h"\n{real} {p}_use({real} x);\n'
                    f"{real} {p}_use({real} x)\n{{\n  {real} r = {p}_sin(x) + {p}_cos(x);\n"
                    f"  r = r + {p}_tanh(x) + {p}_exp(x) + {p}_fabs(x);\n"
                    f"  return {p}_finite(r) ? r : ({real})0;\n}}\n")
    return unit


# The kits checked: the paper's (tests/test_misra.py) and, in `make misra`, every golden kit of
# another plant (generated-<config>/: its controllers under its plant's C prefix).
KITS = (REPO / "generated",)


def all_kits():
    return (*KITS, *sorted(p for p in REPO.glob("generated-*") if (p / "manifest.json").is_file()))


def kit_sources(kit, precision):
    """The controller sources of one precision a kit's manifest lists (generated/: every controller)."""
    manifest = json.loads((kit / "manifest.json").read_text())
    return [kit / builds[precision]["source"] for builds in manifest["controllers"].values() if precision in builds]


def prefixes(kits=KITS):
    """The C prefixes of the kits' controllers (iwp_ for generated/), for the deviations' {prefix}."""
    return tuple(sorted({json.loads((k / "plant.spec.json").read_text())["c_prefix"]
                         if (k / "plant.spec.json").is_file() else "iwp_" for k in kits}))


def raw_findings(folder=BUILD, kits=KITS):
    """[(file path, line, rule)] of every finding, deviations included: one cppcheck run per
    translation unit (the controllers of both precisions of each kit and a portable math unit each)."""
    found, checked = [], []
    for precision in PRECISIONS:
        platform = "unix32" if precision == "f32" else "unix64"
        for source in (s for kit in kits for s in kit_sources(kit, precision)):
            found += _cppcheck(source, source.parent, platform)
            checked.append(source.name)
        unit = portable_math_unit(precision, folder / "portable_math")
        found += _cppcheck(unit, unit.parent, platform)
        checked += [f"portable_math_{precision}.h", unit.name]
    return found, checked


def counts(found, checked, data=None, kits=KITS):
    """{file name: Counter(rule)} of the findings (beyond the deviations, given data), every
    checked file present."""
    result = {name: collections.Counter() for name in checked}
    known = prefixes(kits)
    for path, _line, rule in found:
        if data is None or not deviated(path, rule, data, known):
            result.setdefault(Path(path).name, collections.Counter())[rule] += 1
    return result


def findings(folder=BUILD, *, suppress=True):
    """{file name: Counter(rule)} of the findings beyond the deviations (or all, suppress=False)."""
    found, checked = raw_findings(folder)
    return counts(found, checked, deviations() if suppress else None)


def _rule_key(rule):
    return tuple(int(part) for part in rule.split("."))


def report(raw, left, data):
    lines = ["# MISRA C:2012 (cppcheck misra addon)", "",
             "Written by `make misra` (c_runtime/firmware/misra.py) with "
             + subprocess.run(["cppcheck", "--version"], capture_output=True, text=True).stdout.strip()
             + ". Deviations: codegen/misra_deviations.toml (cppcheck's suppression patterns, applied to one raw run). "
             "The portable math is checked through a unit that uses every function.", "",
             "| file | findings | by rule | beyond the deviations | by rule (beyond) |", "|---|---|---|---|---|"]

    def by_rule(counts):
        return ", ".join(f"{r} x{n}" for r, n in sorted(counts.items(), key=lambda i: _rule_key(i[0]))) or "-"
    for name in sorted(raw):
        lines.append(f"| {name} | {sum(raw[name].values())} | {by_rule(raw[name])} | "
                     f"{sum(left.get(name, {}).values())} | {by_rule(left.get(name, {}))} |")
    lines += ["", "## Deviations", "", "| rule | where | why |", "|---|---|---|"]
    lines += [f"| {d['rule']} | `{d['where']}` | {d['why']} |" for d in data["deviation"]]
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--report")
    args = parser.parse_args(argv)
    data = deviations()
    kits = all_kits()
    found, checked = raw_findings(BUILD, kits)
    raw, left = counts(found, checked, kits=kits), counts(found, checked, data, kits)
    for name in sorted(left):
        print(f"{name}: {sum(raw[name].values())} findings, {sum(left[name].values())} beyond the deviations "
              f"{dict(sorted(left[name].items()))}")
    if args.report:
        Path(args.report).write_text(report(raw, left, data), encoding="utf-8")
    unexplained = {n: dict(sorted(c.items())) for n, c in left.items() if c}
    if unexplained:
        print(f"misra: findings beyond the deviations: {unexplained}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except MisraError as error:
        print(error, file=sys.stderr)
        sys.exit(2)
