"""The `iwp` command: generate, report, stability."""
import argparse
import sys

from derive import config as config_module, report, stability

from . import generate as generate_module

EXIT_BAD_CONFIG = 2
EXIT_UNSTABLE = 3


def _parser():
    parser = argparse.ArgumentParser(prog="iwp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    gen = sub.add_parser("generate", help="derive, check the config and write generated/")
    gen.add_argument("--config", required=True, help="TOML configuration, e.g. configs/paper.toml")
    gen.add_argument("--out", default="generated", help="output folder (default: generated)")
    gen.add_argument("--allow-unstable", action="store_true",
                     help="generate even if the gains break the paper's stability conditions")

    rep = sub.add_parser("report", help="write the derivation report")
    rep.add_argument("--out", default="generated/derivation_report.md")

    stab = sub.add_parser("stability", help="print the stability-condition table of a config")
    stab.add_argument("--config", required=True)
    return parser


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
    except config_module.ConfigError as error:
        print(f"iwp: bad configuration:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except stability.StabilityError as error:
        print(f"iwp: refused:\n{error}", file=sys.stderr)
        return EXIT_UNSTABLE
    return 0


if __name__ == "__main__":
    sys.exit(main())
