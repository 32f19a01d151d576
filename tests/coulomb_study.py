"""The Coulomb study of docs/identification.md (`make coulomb-study`): `iwp identify` with and without
the Coulomb terms on logs of the independent simulator (tests/reference/rig.py: RK4 with 10
sub-steps per 1 ms ZOH period, 4000/2000-count encoders with their edges off zero, the heavy-wheel
plant, `iwp excite`'s 60 s multisine) with Coulomb friction 0, (0.002, 0.1) and (0.01, 0.3) V, with
and without 3e-3 rad of white noise on the angles. Writes results/coulomb/study.md (the table) and
the replay-error figures of the large level, and prints the table.

    .venv/bin/python tests/coulomb_study.py [--out results/coulomb]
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


def _pct(x):
    return f"{x:+.2%}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "results" / "coulomb"))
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
        f"{adequacy.MAX_LONG_CORRELATION:g}).\n\n" + table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
