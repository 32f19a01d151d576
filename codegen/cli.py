"""The `iwp` command: generate, report, stability, experiment, sweep."""
import argparse
import sys

from derive import report
from codegen import stability
from codegen import config as config_module

from . import generate as generate_module

EXIT_BAD_CONFIG = 2
EXIT_UNSTABLE = 3
EXIT_NO_LIBRARY = 4


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _parser():
    parser = argparse.ArgumentParser(prog="iwp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    gen = sub.add_parser("generate", help="derive, check the config and write generated/")
    gen.add_argument("--config", required=True, help="TOML configuration, e.g. configs/paper.toml")
    gen.add_argument("--out", default="generated", help="output folder (default: generated)")
    gen.add_argument("--allow-unstable", action="store_true",
                     help="generate even if the config breaks the paper's stability conditions")

    rep = sub.add_parser("report", help="write the derivation report")
    rep.add_argument("--out", default="generated/derivation_report.md")

    stab = sub.add_parser("stability", help="print the stability-condition table of a config")
    stab.add_argument("--config", required=True)

    exp = sub.add_parser("experiment", help="run the paper's experiment (section 6) on the generated C and "
                                            "write the Table 2 comparison and Figures 5-10")
    exp.add_argument("--config", required=True, help="TOML configuration, e.g. configs/paper.toml")
    exp.add_argument("--out", default="results", help="output folder (default: results)")
    exp.add_argument("--precision", choices=("f32", "f64"), default="f64",
                     help="the controllers' precision (default: f64)")
    exp.add_argument("--runs", type=_positive_int, default=5, help="runs per controller (default: 5, as the paper)")
    exp.add_argument("--allow-unstable", action="store_true",
                     help="run even if the config breaks the paper's stability conditions")
    swp = sub.add_parser("sweep", help="a Monte-Carlo robustness study of the controllers (sweep.md, figures, "
                                       "a Parquet/CSV table of every run)")
    swp.add_argument("--config", required=True,
                     help="sweep file naming its base config, e.g. configs/sweeps/robustness.toml")
    swp.add_argument("--runs", type=_positive_int, help="samples (default: the sweep file's sweep.runs)")
    swp.add_argument("--out", required=True, help="output folder; an interrupted sweep there resumes")
    swp.add_argument("--scheduler", metavar="ADDRESS",
                     help="run the chunks on this Dask scheduler (needs the [cluster] extra)")
    swp.add_argument("--workers", type=_positive_int, help="local threads (default: every core)")
    swp.add_argument("--format", choices=("parquet", "csv"),
                     help="the table's format (default: parquet when pyarrow is installed, else csv)")
    swp.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _sweep(args):
    from simulation import binding, sweep, sweep_spec  # numpy, pydantic, matplotlib: only for this command
    try:
        study = sweep_spec.load_sweep(args.config, runs=args.runs)
        path = sweep.run_sweep(study, args.out, scheduler=args.scheduler, workers=args.workers,
                               progress=not args.no_progress, fmt=args.format)
    except sweep_spec.SweepError as error:
        print(f"iwp: bad sweep:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except binding.LibraryError as error:
        print(f"iwp: cannot run the sweep:\n{error}", file=sys.stderr)
        return EXIT_NO_LIBRARY
    except KeyboardInterrupt:
        return 130
    from simulation import sweep_report
    print(f"wrote {path}")
    for name in ("sweep.md", *sweep_report.FIGURES):
        print(f"wrote {path.parent / name}")
    info = sweep_report.summary(study, sweep.read_table(path, sweep.schema(study)))
    for name, d in info.items():
        sh, (lo, med, hi) = d["shares"], d["quantiles"]["e1_rms"]
        print(f"{name:12s} tracked {100 * sh['tracked']:5.1f} %, degraded {100 * sh['degraded']:5.1f} %, lost "
              f"{100 * sh['lost']:5.1f} %; e1 RMS median {med:.4f} rad [5 %: {lo:.4f}, 95 %: {hi:.4f}]")
    return 0


def _experiment(args):
    from simulation import binding, experiment  # numpy, matplotlib: only for this command
    try:
        exp = experiment.run_experiment(args.config, runs=args.runs, precision=args.precision,
                                        progress=experiment.TextProgress(sys.stderr),
                                        allow_unstable=args.allow_unstable)
    except (binding.LibraryError, experiment.ExperimentError) as error:
        print(f"iwp: cannot run the experiment:\n{error}", file=sys.stderr)
        return EXIT_NO_LIBRARY
    for path in experiment.write_results(exp, args.out):
        print(f"wrote {path}")
    for name in exp.controllers:
        best = exp.best(name)
        print(f"{name:12s} best of {exp.runs}: e1 RMS {best.e1_rms:.4f} rad, tau RMS {best.tau_rms:.4f} V "
              f"(run {best.index})")
    return 0


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        if args.command == "generate":
            for path in generate_module.generate(args.config, args.out, allow_unstable=args.allow_unstable):
                print(f"wrote {path}")
        elif args.command == "report":
            print(f"wrote {report.write(args.out)}")
        elif args.command == "stability":
            cfg = config_module.load_config(args.config)
            print(stability.table_markdown(cfg), end="")
            if stability.violated(cfg):
                return EXIT_UNSTABLE
        elif args.command == "experiment":
            return _experiment(args)
        elif args.command == "sweep":
            return _sweep(args)
    except config_module.ConfigError as error:
        print(f"iwp: bad configuration:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except stability.StabilityError as error:
        print(f"iwp: refused:\n{error}", file=sys.stderr)
        return EXIT_UNSTABLE
    return 0


if __name__ == "__main__":
    sys.exit(main())
