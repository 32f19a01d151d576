"""The Coulomb study of docs/identification.md (`make coulomb-study`): `iwp identify` with and without
the Coulomb terms on logs of the independent simulator (tests/reference/rig.py: RK4 with 10
sub-steps per 1 ms ZOH period, 4000/2000-count encoders with their edges off zero, the heavy-wheel
plant, `iwp excite`'s 60 s multisine) with Coulomb friction 0, (0.002, 0.1) and (0.01, 0.3) V, with
and without 3e-3 rad of white noise on the angles. Writes results/coulomb/study.md (the table) and
the replay-error figures of the large level, and prints the table.

    .venv/bin/python tests/coulomb_study.py [--out results/coulomb] [--doc docs/identification.md]

With --doc, the table also replaces the block between the coulomb-study markers of that file.
"""
import argparse
import math
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))

from app import cli  # noqa: E402
from codegen import config as config_module  # noqa: E402
from reference import rig  # noqa: E402
from simulation import adequacy, excite, identify, identify_results, rig_log  # noqa: E402

CONFIG = REPO / "configs" / "heavy-wheel.toml"
LEVELS = (("none", (0.0, 0.0)), ("small", (0.002, 0.1)), ("large", (0.01, 0.3)))
NOISE = 3e-3
COUNTS = (4000, 2000)
SEEDS = range(1, 9)          # the noise draws of the theta2 spread table
BANDWIDTHS = (20.0, 12.0)    # identify's default lambda and a lower one
SEED_BEGIN = "<!-- coulomb-seeds: begin (make coulomb-study: tests/coulomb_study.py) -->"
SEED_END = "<!-- coulomb-seeds: end -->"
BEGIN = "<!-- coulomb-study: begin (make coulomb-study: tests/coulomb_study.py) -->"
END = "<!-- coulomb-study: end -->"


def tables_of(text):
    """The Markdown tables (runs of lines starting with |) of a study.md or of a doc's marked block."""
    tables, current = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append("\n".join(current))
            current = []
    return tables


def marked_block(doc_text, begin=BEGIN, end=END):
    start, stop = doc_text.index(begin), doc_text.index(end) + len(end)
    return start, stop


def seed_table(t, tau, theta, tmp):
    """theta2 on the smaller Coulomb level with 3e-3 rad of noise, over the noise draws SEEDS, at each
    filter bandwidth of BANDWIDTHS: is the +6.7 % of the main table a bias or one draw of a spread?"""
    c = LEVELS[1][1]
    states = rig.simulate(theta, tau, coulomb=c)
    logs = [rig_log.read_log(rig.write_noisy_log(tmp / f"seed{seed}.csv", t, tau, states, NOISE, seed=seed),
                             counts=COUNTS) for seed in SEEDS]
    lines = ["| lambda (rad/s) | theta2 error per noise seed 1..8 | mean | spread (std) | within 5 % | "
             "mean SE theta2 | c1 error, mean and spread |", "|---|---|---|---|---|---|---|"]
    for bandwidth in BANDWIDTHS:
        fits = [identify.identify([log], max_relative_error=math.inf, bandwidth=bandwidth) for log in logs]
        e2 = [r.theta[1] / theta[1] - 1 for r in fits]
        ec = [r.coulomb[0] / c[0] - 1 for r in fits]
        se = [r.relative_se()[1] for r in fits]
        mean = sum(e2) / len(e2)
        std = math.sqrt(sum((e - mean) ** 2 for e in e2) / len(e2))
        cmean = sum(ec) / len(ec)
        cstd = math.sqrt(sum((e - cmean) ** 2 for e in ec) / len(ec))
        lines.append(f"| {bandwidth:g} | {', '.join(_pct(e) for e in e2)} | {_pct(mean)} | {std:.1%} | "
                     f"{sum(abs(e) <= 0.05 for e in e2)} of {len(e2)} | {sum(se) / len(se):.1%} | "
                     f"{_pct(cmean)} +- {cstd:.0%} |")
    return "\n".join(lines)


def _pct(x):
    return f"{x:+.2%}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "results" / "coulomb"))
    parser.add_argument("--doc", default=None, help="rewrite the table between the coulomb-study markers of this file")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    theta = config_module.load_config(CONFIG).plant.theta
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        assert cli.main(["excite", "--config", str(CONFIG), "--out", str(tmp / "exc")]) == 0
        t, tau = excite.read_plan(tmp / "exc" / "excitation.csv")
        for level, c in LEVELS:
            states = rig.simulate(theta, tau, coulomb=c)
            for noisy in (False, True) if level != "none" else (False,):
                path = (rig.write_noisy_log(tmp / f"{level}_n.csv", t, tau, states, NOISE, seed=7) if noisy
                        else rig.write_count_log(tmp / f"{level}.csv", t, tau, states))
                log = rig_log.read_log(path, counts=COUNTS)
                for coulomb in (True, False):
                    r = identify.identify([log], max_relative_error=math.inf, coulomb=coulomb)
                    v = identify_results.validate(r, log)
                    a = identify_results.check_adequacy(r, [log], [v])
                    err = [x / y - 1 for x, y in zip(r.theta, theta)]
                    cerr = [x / y - 1 if y else math.nan for x, y in zip(r.coulomb, c)] if coulomb else None
                    z = [abs(x - y) / s for x, y, s in zip(r.theta, theta, r.theta_se)]
                    if coulomb:
                        z += [abs(x - y) / s for x, y, s in zip(r.coulomb, c, r.coulomb_se)]
                    f = a.floors[0]
                    rows.append((level, c, noisy, coulomb, err, cerr, max(z), r.relative_se()[1], f, a))
                    if level == "large" and not noisy:
                        identify_results.figure(v, out / f"large_{'coulomb' if coulomb else 'paper_class'}.png", f)
        seeds = seed_table(t, tau, theta, tmp)
    head = ("| Coulomb (V) | noise | fit | theta1 | theta2 | theta3 | theta4 | theta5 | c1 | c2 | "
            "max \\|error\\|/SE | SE theta2 | replay / floor (q1, q2') | long correlation | adequate |")
    lines = [head, "|" + "---|" * 15]
    for level, c, noisy, coulomb, err, cerr, zmax, se2, f, a in rows:
        coulomb_cells = [("-" if math.isnan(x) else _pct(x)) for x in cerr] if cerr else ["-", "-"]
        cells = [f"{c[0]:g}, {c[1]:g}", "3e-3 rad" if noisy else "counts only",
                 "with Coulomb" if coulomb else "paper's class", *map(_pct, err), *coulomb_cells,
                 f"{zmax:.2f}", f"{se2:.1%}", f"{f.ratio_q1:.3g}, {f.ratio_wheel_speed:.3g}",
                 f"{a.long_correlation:.3f}", "yes" if a.adequate else "**no**"]
        lines.append("| " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    (out / "study.md").write_text(
        "# Coulomb study (`make coulomb-study`, tests/coulomb_study.py)\n\n"
        "Relative errors of theta and of the Coulomb levels c against the simulated plant; the largest "
        "|error|/standard error over theta (and c when fitted); the replay NRMSE over its noise floor and "
        "the equation error's correlation beyond the filter's memory (simulation/adequacy.py: inadequate "
        f"when the replay is over {adequacy.REPLAY_FLOOR_RATIO:g}x and the correlation over "
        f"{adequacy.MAX_LONG_CORRELATION:g}).\n\n" + table + "\n\n"
        f"theta2 on the smaller level with {NOISE:g} rad of noise over noise draws (seeds) and filter "
        "bandwidths:\n\n" + seeds + "\n")
    print(table)
    print(seeds)
    if args.doc:
        doc = Path(args.doc)
        text = doc.read_text()
        start, end = marked_block(text)
        text = text[:start] + "\n".join([BEGIN, table, END]) + text[end:]
        start, end = marked_block(text, SEED_BEGIN, SEED_END)
        doc.write_text(text[:start] + "\n".join([SEED_BEGIN, seeds, SEED_END]) + text[end:])
        print(f"wrote {doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
