"""The `iwp` command: generate, report, stability, experiment, configs.

--config takes a file or the name of a shipped config (`iwp configs` lists them): `iwp generate
--config paper --out DIR` works from any directory, from a checkout or a pip install.
"""
import argparse
import sys

from derive import report
from codegen import stability
from codegen import config as config_module

from . import generate as generate_module
from . import resources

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
    gen.add_argument("--config", required=True, help="TOML configuration file, or a shipped config's name (paper)")
    gen.add_argument("--out", default="generated", help="output folder, the kit (default: generated)")
    gen.add_argument("--allow-unstable", action="store_true",
                     help="generate even if the config breaks the paper's stability conditions")

    rep = sub.add_parser("report", help="write the derivation report")
    rep.add_argument("--out", default="generated/derivation_report.md")

    stab = sub.add_parser("stability", help="print the stability-condition table of a config")
    stab.add_argument("--config", required=True, help="TOML configuration file, or a shipped config's name")

    sub.add_parser("configs", help="list the shipped configs and plant sets")

    exp = sub.add_parser("experiment", help="run the paper's experiment (section 6) on the generated C and "
                                            "write the Table 2 comparison and Figures 5-10")
    exp.add_argument("--config", default=None,
                     help="TOML configuration file, or a shipped config's name (paper); default with --kit: the "
                          "kit's config.toml")
    exp.add_argument("--out", default="results", help="output folder (default: results)")
    exp.add_argument("--precision", choices=("f32", "f64"), default="f64",
                     help="the controllers' precision (default: f64)")
    exp.add_argument("--runs", type=_positive_int, default=5, help="runs per controller (default: 5, as the paper)")
    exp.add_argument("--allow-unstable", action="store_true",
                     help="run even if the config breaks the paper's stability conditions")
    exp.add_argument("--kit", default=None,
                     help="a kit folder written by `iwp generate --out DIR` (or its manifest.json), with its "
                          "libraries built by `make -C DIR sim` (default: this checkout's generated/ and build/)")
    return parser


def _experiment(args):
    from simulation import binding, experiment  # numpy, matplotlib: only for this command
    if args.config is None:
        if args.kit is None:
            print("iwp experiment: expected --config FILE or --kit DIR (whose config.toml is then used), got neither",
                  file=sys.stderr)
            return EXIT_BAD_CONFIG
        args.config = binding.kit_folder(args.kit) / "config.toml"
    try:
        exp = experiment.run_experiment(args.config, runs=args.runs, precision=args.precision,
                                        progress=experiment.TextProgress(sys.stderr),
                                        allow_unstable=args.allow_unstable, kit=args.kit)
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


def _configs():
    for name, path in resources.shipped_configs().items():
        try:
            description = config_module.load_config(path).meta.description
        except config_module.ConfigError as error:  # a shipped file is tested; say so rather than crash
            description = f"(invalid: {error.problems[0]})"
        print(f"{name:12s} {description}")
    print(f"\nplant sets ({resources.display_path(resources.PLANTS_FILE)}): {', '.join(config_module.plant_sets())}")
    print(f"shipped in {resources.CONFIGS_DIR}")
    return 0


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        if getattr(args, "config", None) is not None:
            args.config = resources.resolve_config(args.config)
        if args.command == "configs":
            return _configs()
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
    except (config_module.ConfigError, resources.UnknownConfig) as error:
        print(f"iwp: bad configuration:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except stability.StabilityError as error:
        print(f"iwp: refused:\n{error}", file=sys.stderr)
        return EXIT_UNSTABLE
    return 0


if __name__ == "__main__":
    sys.exit(main())
