"""The `iwp` command: generate, report, stability, experiment.

Exit codes (the README's table is this list):
  0  done
  1  an unexpected internal error (a bug: please report the traceback)
  2  bad input: the config file, a command-line option (argparse also exits 2 for bad usage)
  3  refused: the config breaks a stability condition a requested controller needs
     (`stability`: at least one condition is violated)
  4  `experiment` cannot run: the library is missing, stale, or was built for another layout
  5  the output cannot be written (--out names a file, a path under a file, a read-only or full
     file system, a folder that was not generated): one line naming the path; nothing changed
  130  interrupted (SIGINT); generate leaves its output folder as it was
"""
import argparse
import sys
import time
from importlib import metadata

from derive import report
from codegen import stability
from codegen import config as config_module
from codegen.controllers import CONTROLLER_NAMES

from . import atomic_output
from . import generate as generate_module

EXIT_OK = 0
EXIT_BAD_CONFIG = 2
EXIT_UNSTABLE = 3
EXIT_NO_LIBRARY = 4
EXIT_CANNOT_WRITE = 5
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports it


def version():
    try:
        return metadata.version("iwp-codegen")
    except metadata.PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed: run make setup)"


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _controller_list(text):
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in CONTROLLER_NAMES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of {', '.join(CONTROLLER_NAMES)}, "
                                         f"got {text!r}")
    return tuple(n for n in CONTROLLER_NAMES if n in names)


def _parser():
    parser = argparse.ArgumentParser(prog="iwp", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    gen = sub.add_parser("generate", help="derive, check the config and write generated/")
    gen.add_argument("--config", required=True, help="TOML configuration, e.g. configs/paper.toml")
    gen.add_argument("--out", default="generated", help="output folder (default: generated)")
    gen.add_argument("--controllers", type=_controller_list, default=CONTROLLER_NAMES, metavar="LIST",
                     help=f"comma-separated subset of {','.join(CONTROLLER_NAMES)} (default: all); the "
                          "stability gate checks only the conditions these need")
    gen.add_argument("--allow-unstable", action="store_true",
                     help="generate even if the config breaks a stability condition a requested controller "
                          "needs; the affected files and manifest.json say so")
    gen.add_argument("--quiet", action="store_true", help="print neither the progress nor the files written")

    rep = sub.add_parser("report", help="write the derivation report")
    rep.add_argument("--out", default="generated/derivation_report.md",
                     help="the Markdown file to write (default: generated/derivation_report.md)")
    rep.add_argument("--config", default="configs/paper.toml",
                     help="the config whose controllers' kernels the report traces to C (default: configs/paper.toml)")

    stab = sub.add_parser("stability", help="print the stability-condition table of a config (exit 3 if one is "
                                            "violated)")
    stab.add_argument("--config", required=True, help="TOML configuration, e.g. configs/spong-2001.toml")

    exp = sub.add_parser("experiment", help="run the paper's experiment (section 6) on the generated C and "
                                            "write the Table 2 comparison and Figures 5-10")
    exp.add_argument("--config", required=True, help="TOML configuration, e.g. configs/paper.toml")
    exp.add_argument("--out", default="results", help="output folder (default: results)")
    exp.add_argument("--precision", choices=("f32", "f64"), default="f64",
                     help="the controllers' precision (default: f64)")
    exp.add_argument("--runs", type=_positive_int, default=5, help="runs per controller (default: 5, as the paper)")
    exp.add_argument("--controllers", type=_controller_list, default=CONTROLLER_NAMES, metavar="LIST",
                     help=f"comma-separated subset of {','.join(CONTROLLER_NAMES)} to run (default: all)")
    exp.add_argument("--allow-unstable", action="store_true",
                     help="run even if the config breaks a stability condition a requested controller needs")
    return parser


class _StepPrinter:
    """Progress of `generate` on stderr: one line per step, with the time since the start."""

    def __init__(self, stream):
        self.stream = stream
        self.start = time.perf_counter()

    def __call__(self, message):
        print(f"iwp: [{time.perf_counter() - self.start:5.1f} s] {message}", file=self.stream, flush=True)


def _generate(args):
    progress = (lambda message: None) if args.quiet else _StepPrinter(sys.stderr)
    written = generate_module.generate(args.config, args.out, allow_unstable=args.allow_unstable,
                                       controllers=args.controllers, progress=progress)
    if args.quiet:
        return EXIT_OK
    unchanged = 0
    for w in written:
        if w.removed:
            print(f"removed {w.path} (not among --controllers)")
        elif w.changed:
            print(f"wrote {w.path}")
        else:
            unchanged += 1
    print(f"{unchanged} files unchanged")
    return EXIT_OK


def _experiment(args):
    from simulation import binding, experiment  # numpy, matplotlib: only for this command
    try:
        exp = experiment.run_experiment(args.config, runs=args.runs, precision=args.precision,
                                        progress=experiment.TqdmProgress(sys.stderr), controllers=args.controllers,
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
    return EXIT_OK


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        if args.command == "generate":
            return _generate(args)
        if args.command == "report":
            from . import traceability
            cfg = config_module.load_config(args.config)
            text = report.render(traceability.trace_of_config(cfg))
            print(f"wrote {atomic_output.write_file(args.out, text)}")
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
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
