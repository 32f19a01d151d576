"""`python -m simulation.plant_study --config CONFIG --kit KIT --out DIR` (`make plant-studies`: every
committed model-plant kit generated-<name>/ into results/<name>/): the experiment-like study of a
model plant (the Furuta pendulum's is results/furuta/): every generated controller in f32 and
f64, ideal measurement and the config's encoders, over the config's duration from its initial state;
the e1 RMS table (results/<plant>/e1.md, window [duration/2, duration] as the IWP's e1 table) and the
tracking-error figure (fig_error.png, .svg). Every number in the table is printed by this command.
"""
import argparse
import sys
import tomllib
from pathlib import Path


from . import plant_build

PRECISIONS = ("f32", "f64")


def _config(path):
    return tomllib.loads(Path(path).read_text())


def runs(sim, cfg):
    """{(controller, precision, measurement): run_many's result} over the config's duration."""
    period, duration = cfg["timing"]["period"], cfg["timing"]["duration"]
    n = int(round(duration / period))
    x0 = tuple(float(cfg["initial"][k]) for k in ("q1", "q2", "dq1", "dq2"))
    theta = tuple(cfg["plant"]["theta"])
    counts = {c: int(cfg["measurement"][f"{c}_counts_per_rev"]) for c in sim.shape.channels} \
        if "measurement" in cfg else {c["name"]: int(c["counts"]) for c in sim.plant["channels"]}
    options = {"ideal": sim.options(theta=theta, x0=x0, period=period),
               "encoders": sim.options(theta=theta, x0=x0, period=period, counts=counts)}
    out = {}
    for controller, precision in sorted(sim.controllers, key=lambda k: (k[0] != "pid", k)):
        for measurement, opt in options.items():
            out[(controller, precision, measurement)] = sim.run_many(controller, [opt], n, precision=precision,
                                                                     window=(duration / 2, duration))
    return out


def table(results, cfg):
    duration = cfg["timing"]["duration"]
    rows = [f"| controller | precision | measurement | e1 RMS over [{duration / 2:g}, {duration:g}] s (rad) | "
            "max abs e1 (rad) | tau RMS (V) | peak arm speed (rad/s) | faults |", "|---|---|---|---|---|---|---|---|"]
    for (controller, precision, measurement), r in results.items():
        rows.append(f"| {controller} | {precision} | {measurement} | {r['e1_rms'][0]:.4g} | {r['e1_max'][0]:.4g} | "
                    f"{r['tau_rms'][0]:.4g} | {r['actuated_speed_peak'][0]:.4g} | {int(r['faults'][0])} |")
    return "\n".join(rows) + "\n"


def figure(results, out, title):
    from matplotlib import rcParams
    from matplotlib.figure import Figure
    rcParams["svg.hashsalt"] = "iwp-codegen"
    fig = Figure(figsize=(8, 4.5))
    ax = fig.add_subplot()
    for (controller, precision, measurement), r in results.items():
        if precision == "f64":
            ax.plot(r["t"][0], r["y"][0], lw=0.8, label=f"{controller}, {measurement}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("e1 = qd - q1 (rad)")
    ax.set_title(f"{title}: tracking error, f64 controllers")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for suffix in ("png", "svg"):
        fig.savefig(out / f"fig_error.{suffix}", dpi=120, metadata={"Date": None} if suffix == "svg" else
                    {"Software": None})


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m simulation.plant_study", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, help="the model plant's config (the kit's own: KIT/config.toml)")
    parser.add_argument("--kit", help="a kit generated from the config (default: generated into a temporary folder)")
    parser.add_argument("--build", help="where the kit's simulator is built (default: the kit's build/)")
    parser.add_argument("--out", required=True, help="the folder of e1.md and the figures (results/<name>/)")
    args = parser.parse_args(argv)
    cfg = _config(args.config)
    sim = plant_build.load_kit(args.kit, args.build) if args.kit else plant_build.kit_simulator(args.config)
    results = runs(sim, cfg)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = table(results, cfg)
    shown = Path(args.config).name if Path(args.config).is_absolute() else args.config  # no checkout path
    (out / "e1.md").write_text(f"# {cfg['meta']['name']}: e1 RMS (`make plant-studies`: python -m "
                               f"simulation.plant_study --config {shown} --out {args.out})\n\n" + text)
    figure(results, out, sim.plant["name"])
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
