"""The `iwp` command: generate, report, stability, experiment."""
import argparse
import sys

from derive import report
from codegen import stability
from codegen import config as config_module

from . import atomic_output
from . import generate as generate_module

# Every non-zero exit code (README, "Hardening and the fault contract"); 2 is also argparse's for a
# malformed command line.
EXIT_BAD_CONFIG = 2
EXIT_UNSTABLE = 3
EXIT_NO_LIBRARY = 4
EXIT_CANNOT_WRITE = 5
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports it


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
    return parser


def _experiment(args):
    from simulation import binding, experiment  # numpy, matplotlib: only for this command
    try:
        exp = experiment.run_experiment(args.config, runs=args.runs, precision=args.precision,
                                        progress=experiment.TextProgress(sys.stderr),
                                        allow_unstable=args.allow_unstable)
    except (binding.LibraryError, experiment.ExperimentError) as error:
        print(f"iwp: cannot run the experiment:\n{error}", file=sys.stderr)
        return EXIT_NO_LIBRARY
    try:
        paths = experiment.write_results(exp, args.out)
    except OSError as error:
        raise atomic_output.OutputError(f"{args.out}: cannot write: {error.strerror or error}") from None
    for path in paths:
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
            print(f"wrote {atomic_output.write_file(args.out, report.render())}")
        elif args.command == "stability":
            cfg = config_module.load_config(args.config)
            print(stability.table_markdown(cfg), end="")
            if stability.violated(cfg):
                return EXIT_UNSTABLE
        elif args.command == "experiment":
            return _experiment(args)
    except config_module.ConfigError as error:
        print(f"iwp: bad configuration:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except stability.StabilityError as error:
        print(f"iwp: refused:\n{error}", file=sys.stderr)
        return EXIT_UNSTABLE
    except atomic_output.OutputError as error:
        print(f"iwp: {error}", file=sys.stderr)
        return EXIT_CANNOT_WRITE
    except KeyboardInterrupt:
        print("iwp: interrupted (generate leaves its output folder as it was)", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


if __name__ == "__main__":
    sys.exit(main())
