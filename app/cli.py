"""The `iwp` command: generate, report, stability, experiment, configs, excite, record, identify,
sweep.

--config takes a file or the name of a shipped config (`iwp configs` lists them): `iwp generate
--config paper --out DIR` works from any directory, from a checkout or a pip install.

Exit codes (the README's table is this list):
  0  done
  1  an unexpected internal error (a bug: please report the traceback)
  2  bad input: the config or sweep file, a command-line option (argparse also exits 2 for bad usage)
  3  refused: the config breaks a stability condition a requested controller needs
     (`stability`: at least one condition is violated)
  4  `experiment` or `sweep` cannot run: the library is missing, stale, or was built for another layout
     (also `excite`, `record`, `identify`, which simulate through it), or an optional package the
     command needs is not installed (the message names the extra: pip install 'iwp-codegen[sim]')
  5  `identify` refused: the logs do not excite every parameter (the message names which and why),
     or, with --strict, the model adequacy check finds the model cannot explain the log
  6  the output cannot be written (--out names a file, a path under a file, a read-only or full
     file system, a folder that was not generated): one line naming the path; nothing changed
  130  interrupted (SIGINT): generate leaves its output folder as it was; the same `sweep`
       command resumes it
"""
import argparse
import difflib
import importlib
import sys
import textwrap
import time
from importlib import metadata
from pathlib import Path

from derive import report
from codegen import stability
from codegen import config as config_module
from codegen.controllers import CONTROLLER_NAMES

from codegen import atomic_output
from codegen import generate as generate_module
from codegen import resources

EXIT_OK = 0
EXIT_BAD_CONFIG = 2
EXIT_UNSTABLE = 3
EXIT_NO_LIBRARY = 4
EXIT_NOT_EXCITED = 5
EXIT_BAD_LOG = EXIT_BAD_CONFIG  # a bad log or excitation file is bad input too
EXIT_CANNOT_WRITE = 6
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports it
# the optional packages (pyproject.toml's extras) a command may find missing, and the extra that brings each
EXTRA_OF = {"matplotlib": "sim", "tqdm": "sim", "pyarrow": "study", "distributed": "study", "dask": "study",
            "scipy": "study", "SALib": "study"}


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


class _Parser(argparse.ArgumentParser):
    """argparse, reporting a misspelt option (`--confg paper`) as unknown, with the closest known
    one, rather than as the required option it hides (argparse checks required options first)."""

    argv = ()  # the command line being parsed (main sets it)

    def error(self, message):
        if message.startswith("the following arguments are required"):
            known = [o for o in self._option_string_actions if o.startswith("--")]
            for token in self.argv:
                name = token.split("=", 1)[0]
                if name.startswith("--") and not any(o.startswith(name) for o in known) and name != "--":
                    close = difflib.get_close_matches(name, known, n=1)
                    hint = f" (did you mean {close[0]}?)" if close else f" (known: {', '.join(sorted(known))})"
                    message = f"unrecognized option {name}{hint}"
                    break
        super().error(message)


# What each subcommand does (its --help description) and a command line that runs it.
DESCRIPTIONS = {
    "generate": ("Derive the controllers, check the config (ranges, stability conditions) and write the kit: the "
                 "C of every controller in float and double, the plant, the simulator sources, a Makefile, a "
                 "CMakeLists.txt (a CMake package), the examples and manifest.json.",
                 ["iwp generate --config paper --out firmware/iwp",
                  "iwp generate --config my-rig.toml --out kit --controllers pid,rac"]),
    "report": ("Write the derivation report: every equation of the paper, its SymPy form and the C functions "
               "that implement it.", ["iwp report --out derivation_report.md"]),
    "stability": ("Print the table of the paper's stability conditions for a config's gains and plant; exit 3 "
                  "if one is violated.", ["iwp stability --config paper"]),
    "configs": ("List the shipped configs (usable by name in --config), the shipped sweeps and the plant sets.",
                ["iwp configs"]),
    "experiment": ("Run the paper's experiment (section 6) on a kit's generated C: Table 2 (e1 and tau RMS of "
                   "every run) and Figures 5-10.",
                   ["iwp experiment --kit firmware/iwp --out results",
                    "iwp experiment --config paper --runs 1 --controllers rac,nnc --out results"]),
    "excite": ("Design a multisine voltage to play on the rig hanging down (scaled on the config's plant so the "
               "swing and wheel speed stay within bounds); record it, then `iwp identify`.",
               ["iwp excite --config paper --out excitation"]),
    "record": ("Record a log on a simulated rig (the config's plant and encoders) playing an excitation: to try "
               "the identification workflow before a real rig.",
               ["iwp record --config heavy-wheel --excitation excitation/excitation.csv --out rig.csv"]),
    "identify": ("Fit the plant parameters theta (and phi) to rig logs by a filtered least-squares regression "
                 "with Newey-West errors; write a plants-file entry, a report and a fit figure.",
                 ["iwp identify --log rig.csv --config paper --out identified/plant.toml"]),
    "sweep": ("A Monte-Carlo robustness study of the controllers on perturbed plants and encoders: sweep.md, "
              "figures and a Parquet/CSV table of every run; an interrupted sweep resumes.",
              ["iwp sweep --config robustness --runs 50 --out sweep"]),
}


def _add_command(sub, name, help_text):
    description, examples = DESCRIPTIONS[name]
    epilog = "example:\n" + "\n".join(f"  {e}" for e in examples)
    return sub.add_parser(name, help=help_text, description=textwrap.fill(description, 100), epilog=epilog,
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _parser():
    parser = _Parser(prog="iwp", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    gen = _add_command(sub, "generate", "derive, check the config and write generated/")
    gen.add_argument("--config", required=True, help="TOML configuration file, or a shipped config's name (paper)")
    gen.add_argument("--out", default="generated", help="output folder, the kit (default: generated)")
    gen.add_argument("--controllers", type=_controller_list, default=None, metavar="LIST",
                     help=f"comma-separated subset of {','.join(CONTROLLER_NAMES)} (default: every controller derived "
                          "for the config's plant: plant.spec.json's gate says which); the "
                          "stability gate checks only the conditions these need")
    gen.add_argument("--allow-unstable", action="store_true",
                     help="generate even if the config breaks a stability condition a requested controller "
                          "needs; the affected files and manifest.json say so")
    gen.add_argument("--quiet", action="store_true", help="print neither the progress nor the files written")

    rep = _add_command(sub, "report", "write the derivation report")
    rep.add_argument("--out", default="generated/derivation_report.md",
                     help="the Markdown file to write (default: generated/derivation_report.md)")
    rep.add_argument("--config", default="paper",
                     help="the config whose controllers' kernels the report traces to C (default: the shipped paper)")

    stab = _add_command(sub, "stability", "print the stability-condition table of a config (exit 3 if one is "
                                            "violated)")
    stab.add_argument("--config", required=True, help="TOML configuration file, or a shipped config's name")

    _add_command(sub, "configs", "list the shipped configs and plant sets")

    exp = _add_command(sub, "experiment", "run the paper's experiment (section 6) on the generated C and "
                                            "write the Table 2 comparison and Figures 5-10")
    exp.add_argument("--config", default=None,
                     help="TOML configuration file, or a shipped config's name (paper); default with --kit: the "
                          "kit's config.toml")
    exp.add_argument("--out", default="results", help="output folder (default: results)")
    exp.add_argument("--precision", choices=("f32", "f64"), default="f64",
                     help="the controllers' precision (default: f64)")
    exp.add_argument("--runs", type=_positive_int, default=5, help="runs per controller (default: 5, as the paper)")
    exp.add_argument("--controllers", type=_controller_list, default=CONTROLLER_NAMES, metavar="LIST",
                     help=f"comma-separated subset of {','.join(CONTROLLER_NAMES)} to run (default: all)")
    exp.add_argument("--allow-unstable", action="store_true",
                     help="run even if the config breaks a stability condition a requested controller needs")
    _kit_argument(exp)
    _identification_parsers(sub)

    swp = _add_command(sub, "sweep", "a Monte-Carlo robustness study of the controllers (sweep.md, figures, "
                                       "a Parquet/CSV table of every run)")
    swp.add_argument("--config", required=True,
                     help="sweep file naming its base config relative to itself, or a shipped sweep's name "
                          "(robustness)")
    swp.add_argument("--runs", type=_positive_int, help="samples (default: the sweep file's sweep.runs)")
    swp.add_argument("--out", required=True, help="output folder; an interrupted sweep there resumes")
    swp.add_argument("--scheduler", metavar="ADDRESS",
                     help="run the chunks on this Dask scheduler (needs the [cluster] extra)")
    swp.add_argument("--workers", type=_positive_int, help="local threads (default: every core)")
    swp.add_argument("--format", choices=("parquet", "csv"),
                     help="the table's format (default: parquet when pyarrow is installed, else csv)")
    swp.add_argument("--no-progress", action="store_true", help="no progress bar")
    _kit_argument(swp, "generated from the sweep's base config")
    return parser


class _StepPrinter:
    """Progress of `generate` on stderr: one line per step, with the time since the start."""

    def __init__(self, stream):
        self.stream = stream
        self.start = time.perf_counter()

    def __call__(self, message):
        print(f"iwp: [{time.perf_counter() - self.start:5.1f} s] {message}", file=self.stream, flush=True)


def _warn_unstable(args, config_path, controllers, what):
    """--allow-unstable says on stderr which conditions it let through (even with --quiet)."""
    if not args.allow_unstable:
        return
    lines = stability.unstable_lines(config_module.load_config(config_path), controllers)
    if lines:
        print(f"iwp: WARNING: --allow-unstable: {what} despite {len(lines)} violated stability condition(s) of "
              f"{config_path}:", file=sys.stderr)
        for line in lines:
            print(f"  {line}", file=sys.stderr)


def _generate(args):
    _warn_unstable(args, args.config, args.controllers or CONTROLLER_NAMES, "generating")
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


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _identification_parsers(sub):
    exc = _add_command(sub, "excite", "write an excitation (multisine voltage) to play on a rig hanging down "
                                        "and record for `iwp identify`")
    exc.add_argument("--config", required=True, help="TOML configuration: period, saturation, prior plant")
    exc.add_argument("--out", required=True, help="output folder: excitation.csv, iwp_excitation.{h,c}, excitation.md")
    exc.add_argument("--duration", type=_positive_float, default=60.0, help="s (default: 60)")
    exc.add_argument("--band", type=_positive_float, nargs=2, metavar=("LOW", "HIGH"), default=(0.1, 4.0),
                     help="frequency band in Hz (default: 0.1 4)")
    exc.add_argument("--max-swing", type=_positive_float, default=0.5,
                     help="largest |q1 - pi| on the config's plant, rad (default: 0.5)")

    rec = _add_command(sub, "record", "record a log on the simulated rig: the config's plant and encoders "
                                        "playing an excitation (to try the workflow before a real rig)")
    rec.add_argument("--config", required=True, help="TOML configuration: the plant and [measurement] to simulate")
    rec.add_argument("--excitation", required=True, help="excitation.csv written by iwp excite")
    rec.add_argument("--out", required=True, help="the log to write (t,pendulum_count,wheel_count,tau)")
    for command in (exc, rec):
        _kit_argument(command)

    idf = _add_command(sub, "identify", "fit the plant parameters theta (and phi) to rig logs; write a plants-file "
                                          "entry, a report and a figure")
    idf.add_argument("--log", required=True, action="append", help="CSV log t,q1,q2,tau or "
                     "t,pendulum_count,wheel_count,tau (repeat to pool several logs of one rig)")
    idf.add_argument("--out", required=True, help="the plants-file entry to write, e.g. plant.toml; the report "
                     "(.md) and figure (_fit.png) go beside it")
    idf.add_argument("--name", default="identified", help="name of the plant set (default: identified)")
    idf.add_argument("--config", help="a config: its [measurement] counts per revolution and gravity, and its gains "
                     "for the stability table of the report")
    idf.add_argument("--pendulum-counts", type=_positive_int, help="pendulum encoder counts per revolution")
    idf.add_argument("--wheel-counts", type=_positive_int, help="wheel encoder counts per revolution")
    idf.add_argument("--pendulum-zero", choices=("upright", "hanging"), default=None,
                     help="where pendulum count 0 is (default: upright, q1 = 0; the IWP's: a model plant's "
                          "count 0 is its own q1 = 0)")
    idf.add_argument("--bandwidth", type=_positive_float, default=20.0,
                     help="lambda of the state-variable filter, rad/s (default: 20)")
    idf.add_argument("--max-relative-error", type=_positive_float, default=0.10,
                     help="refuse a parameter whose relative standard error is larger (default: 0.10)")
    idf.add_argument("--date", help="date written into the entry (default: today, UTC)")
    idf.add_argument("--no-coulomb", action="store_true",
                     help="fit the paper's class only (viscous friction; default: with the Coulomb levels c1, c2)")
    idf.add_argument("--strict", action="store_true",
                     help="exit 5 when the model adequacy check finds the model cannot explain the log "
                          "(default: a warning on stderr and in the report)")
    _kit_argument(idf, "whose simulator replays the identified plant for the fit figure")


KIT_HELP = ("a kit folder written by `iwp generate --out DIR` (or its manifest.json), its libraries built by "
            "`make -C DIR sim`; default: this checkout's generated/, else a kit of the config built once into "
            "the user cache")


def _kit_argument(command, why=""):
    command.add_argument("--kit", default=None, help=KIT_HELP + (f" ({why})" if why else ""))


def _study_kit(args, config_path):
    """The kit a command simulates on: --kit, else this checkout's generated/ (None: the binding's
    default), else the kit of config_path built once into the user cache (simulation/kit_cache.py)."""
    from simulation import binding, kit_cache
    if args.kit is not None:
        return binding.kit_folder(args.kit)
    if binding.REPO_KIT.is_dir():
        return None
    return kit_cache.ensure_kit(config_path, allow_unstable=getattr(args, "allow_unstable", False))


def _model_plant(cfg):
    """Whether cfg is on a plant model other than the IWP (its commands run simulation/plant_*)."""
    return cfg is not None and getattr(cfg.plant, "model", "iwp") != "iwp"


def _excite_model(args, cfg):
    from simulation import plant_build, plant_identify
    sim = plant_build.kit_simulator(args.config, args.kit)
    try:
        plan = plant_identify.design(sim, cfg, duration=args.duration, band=tuple(args.band), max_swing=args.max_swing)
    except ValueError as error:
        print(f"iwp: cannot design the excitation:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    print(f"wrote {plant_identify.write_plan(plan, args.out)}")
    print(f"multisine {args.band[0]:g}-{args.band[1]:g} Hz, {plan.t.size} samples, peak {plan.amplitude:.3f} V; "
          f"on {cfg.plant.description}: swing {plan.swing:.3f} rad (stated maximum {args.max_swing:g}), "
          f"{sim.shape.actuated_channel} speed {plan.actuated_speed:.1f} rad/s")
    return EXIT_OK


def _record_model(args, cfg):
    from simulation import plant_build, plant_identify
    sim = plant_build.kit_simulator(args.config, args.kit)
    try:
        path = plant_identify.record_simulated(sim, cfg, args.excitation, args.out)
    except ValueError as error:
        print(f"iwp: bad excitation:\n{error}", file=sys.stderr)
        return EXIT_BAD_LOG
    counts = "/".join(str(getattr(cfg.measurement, f"{c}_counts_per_rev")) for c in sim.shape.channels)
    print(f"wrote {path} (simulated rig: plant {cfg.plant.description}, encoders {counts} counts per revolution)")
    return EXIT_OK


def _identify_model(args, cfg):
    from simulation import plant_build, plant_identify, rig_log
    if args.pendulum_zero is not None:  # before the kit's build: nothing to wait for
        print(f"iwp: bad log:\n--pendulum-zero {args.pendulum_zero}: the IWP's option; a {cfg.plant.description} "
              "log's pendulum count 0 is its own q1 = 0: leave it out", file=sys.stderr)
        return EXIT_BAD_LOG
    sim = plant_build.kit_simulator(args.config, args.kit)
    counts = tuple(getattr(cfg.measurement, f"{c}_counts_per_rev") for c in sim.shape.channels)
    try:
        logs = [rig_log.read_log(path, counts=counts) for path in args.log]
        result = plant_identify.identify(sim, logs, gravity=cfg.plant.gravity, max_relative_error=args.max_relative_error)
    except rig_log.LogError as error:
        print(f"iwp: bad log:\n{error}", file=sys.stderr)
        return EXIT_BAD_LOG
    except plant_identify.IdentificationError as error:
        print(f"iwp: {error}", file=sys.stderr)
        return EXIT_NOT_EXCITED
    nrmse = [plant_identify.validate(sim, result, log) for log in logs]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = plant_identify.report(result, nrmse)
    (out / "identification.md").write_text(f"# {cfg.plant.description}: identified from "
                                           f"{', '.join(Path(p).name for p in args.log)}\n\n" + text)
    sys.stdout.write(text)
    print(f"wrote {out / 'identification.md'}")
    return EXIT_OK


def _excite(args):
    from simulation import excite
    cfg = config_module.load_config(args.config)
    if _model_plant(cfg):
        return _excite_model(args, cfg)
    kit = _study_kit(args, args.config)
    try:
        exc = excite.design(cfg, duration=args.duration, band=tuple(args.band), max_swing=args.max_swing, kit=kit)
    except excite.ExcitationError as error:
        print(f"iwp: cannot design the excitation:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    for path in excite.write(exc, cfg, args.out):
        print(f"wrote {path}")
    print(f"multisine {exc.band[0]:g}-{exc.band[1]:g} Hz, {exc.t.size} samples at {exc.period * 1e3:g} ms, "
          f"peak {exc.amplitude:.3f} V; on {exc.plant_name}: swing {exc.planned_swing:.3f} rad "
          f"(stated maximum {exc.max_swing:g}), wheel speed {exc.planned_wheel_speed:.1f} rad/s")
    return EXIT_OK


def _record(args):
    from simulation import excite
    cfg = config_module.load_config(args.config)
    if _model_plant(cfg):
        return _record_model(args, cfg)
    kit = _study_kit(args, args.config)
    try:
        path = excite.record_simulated(cfg, args.excitation, args.out, kit=kit)
    except excite.ExcitationError as error:
        print(f"iwp: bad excitation:\n{error}", file=sys.stderr)
        return EXIT_BAD_LOG
    print(f"wrote {path} (simulated rig: plant {cfg.plant.name}, encoders {cfg.measurement.pendulum_counts_per_rev}"
          f"/{cfg.measurement.wheel_counts_per_rev} counts per revolution)")
    return EXIT_OK


def _needs(*modules):
    """Import the optional packages a command needs before it does any work, so a missing extra is
    reported (main: EXTRA_OF) at once rather than after the runs."""
    for name in modules:
        importlib.import_module(name)


def _identify(args):
    _needs("matplotlib")
    from simulation import identify, identify_results, rig_log
    cfg = config_module.load_config(args.config) if args.config else None
    if _model_plant(cfg):
        return _identify_model(args, cfg)
    counts = None
    if args.pendulum_counts or args.wheel_counts:
        if not (args.pendulum_counts and args.wheel_counts):
            print("iwp: bad arguments: give both --pendulum-counts and --wheel-counts", file=sys.stderr)
            return EXIT_BAD_LOG
        counts = (args.pendulum_counts, args.wheel_counts)
    elif cfg is not None:
        counts = (cfg.measurement.pendulum_counts_per_rev, cfg.measurement.wheel_counts_per_rev)
    gravity = cfg.plant.gravity if cfg is not None else config_module.DEFAULT_GRAVITY
    try:
        logs = [rig_log.read_log(path, counts=counts, pendulum_zero=args.pendulum_zero or "upright")
                for path in args.log]
    except rig_log.LogError as error:
        print(f"iwp: bad log:\n{error}", file=sys.stderr)
        return EXIT_BAD_LOG
    for log in logs:
        print(f"{log.source}: {log.timing.summary()}")
    try:
        result = identify.identify(logs, bandwidth=args.bandwidth, gravity=gravity,
                                   max_relative_error=args.max_relative_error, coulomb=not args.no_coulomb)
    except identify.NotExcitedError as error:
        print(f"iwp: {error}", file=sys.stderr)
        return EXIT_NOT_EXCITED
    kit = _study_kit(args, args.config or resources.resolve_config("paper"))  # the replay's simulator
    written = identify_results.write_outputs(result, logs, args.out, name=args.name, date=args.date,
                                             config=cfg, gravity=gravity, kit=kit)
    rel = result.relative_se()
    for i in range(5):
        print(f"theta{i + 1} = {result.theta[i]:.6g} +- {result.theta_se[i]:.2g} ({rel[i]:.2%})")
    if result.coulomb_fitted:
        for i, (c, se) in enumerate(zip(result.coulomb, result.coulomb_se)):
            print(f"{identify.COULOMB_NAMES[i]} = {c:.6g} +- {se:.2g}")
    print(f"condition number {result.condition_number:.4g}, {result.samples} filtered samples")
    for v in written.validations:
        print(f"{v.source}: replay NRMSE q1 {v.nrmse_q1:.4f}, wheel speed {v.nrmse_wheel_speed:.4f}")
    print(written.adequacy.summary())
    print(written.stability or "stability: no verdict (give --config for the gains to check on the identified plant)")
    for path in written.paths:
        print(f"wrote {path}")
    if not written.adequacy.adequate:
        print(f"iwp: warning: {written.adequacy.summary()}: {written.adequacy.advice(result.coulomb_fitted)}",
              file=sys.stderr)
        if args.strict:
            print("iwp: --strict: refused (exit 5); the outputs written above carry the warning", file=sys.stderr)
            return EXIT_NOT_EXCITED
    return EXIT_OK


def _experiment(args):
    _needs("matplotlib", "tqdm")
    from simulation import binding, experiment, experiment_results  # numpy, matplotlib: only for this command
    if args.config is None:
        if args.kit is None:
            print("iwp experiment: expected --config FILE or --kit DIR (whose config.toml is then used), got neither",
                  file=sys.stderr)
            return EXIT_BAD_CONFIG
        args.config = binding.kit_folder(args.kit) / "config.toml"
    cfg = config_module.load_config(args.config)
    if _model_plant(cfg):  # the plant's study (simulation/plant_study.py) into OUT/<plant model>/
        from simulation import plant_study
        argv = ["--config", str(args.config), "--out", str(Path(args.out) / cfg.plant.model)]
        return plant_study.main(argv + (["--kit", str(args.kit)] if args.kit else []))
    _warn_unstable(args, args.config, args.controllers, "running")
    try:
        kit = _study_kit(args, args.config)
        exp = experiment.run_experiment(args.config, runs=args.runs, precision=args.precision,
                                        progress=experiment.TqdmProgress(sys.stderr), controllers=args.controllers,
                                        allow_unstable=args.allow_unstable, kit=kit)
    except (binding.LibraryError, experiment.ExperimentError) as error:
        print(f"iwp: cannot run the experiment:\n{error}", file=sys.stderr)
        return EXIT_NO_LIBRARY
    try:
        paths = experiment_results.write_results(exp, args.out)
    except OSError as error:
        raise atomic_output.OutputError(f"{args.out}: cannot write: {error.strerror or error}") from None
    for path in paths:
        print(f"wrote {path}")
    for name in exp.controllers:
        best = exp.best(name)
        print(f"{name:12s} best of {exp.runs}: e1 RMS {best.e1_rms:.4f} rad, tau RMS {best.tau_rms:.4f} V "
              f"(run {best.index})")
    if exp.nnc_fixed_v:
        e1 = [r.e1_rms for r in exp.nnc_fixed_v]
        print(f"{'nnc, V fixed':12s} best of {exp.runs}: e1 RMS {min(e1):.4f} rad (range {min(e1):.4f}-{max(e1):.4f}; "
              "the runs above redraw V per run)")
    return EXIT_OK


def _with_library(args):
    from simulation import binding
    run = {"excite": _excite, "record": _record, "identify": _identify}[args.command]
    try:
        return run(args)
    except binding.LibraryError as error:
        print(f"iwp: cannot simulate:\n{error}", file=sys.stderr)
        return EXIT_NO_LIBRARY


def _sweep(args):
    _needs("matplotlib", "tqdm")
    from simulation import binding, sweep_report, sweep_spec, sweep_study  # numpy, pydantic, matplotlib: only here
    try:
        study = sweep_spec.load_sweep(args.config, runs=args.runs)
        if getattr(study.base.plant, "model", "iwp") != "iwp":  # a model plant: its own simulator
            from simulation import plant_sweep
            lib = plant_sweep.library_for(study, args.kit)
        else:
            kit = _study_kit(args, study.base.source)
            lib = binding.load(study.settings.precision, kit=kit) if kit is not None else None
        path = sweep_study.run(study, args.out, scheduler=args.scheduler, workers=args.workers,
                               progress=not args.no_progress, fmt=args.format, lib=lib)
    except sweep_spec.SweepError as error:
        print(f"iwp: bad sweep:\n{error}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except binding.LibraryError as error:
        print(f"iwp: cannot run the sweep:\n{error}", file=sys.stderr)
        return EXIT_NO_LIBRARY
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    print(f"wrote {path}")
    for name in ("sweep.json", "chunks.csv", "boundaries.json", "sweep.md", *sweep_report.FIGURES,
                 sweep_report.BOUNDARY_FIGURE):
        print(f"wrote {path.parent / name}")
    info = sweep_report.summary(study, *reversed(sweep_report.gather(study, path)))
    for name, d in info.items():
        sh, (lo, med, hi) = d["shares"], d["quantiles"]["e1_rms"]
        print(f"{name:12s} tracked {100 * sh['tracked']:5.1f} %, degraded {100 * sh['degraded']:5.1f} %, lost "
              f"{100 * sh['lost']:5.1f} %; e1 RMS median {med:.4f} rad [5 %: {lo:.4f}, 95 %: {hi:.4f}]")
    return EXIT_OK


def _configs():
    for name, path in resources.shipped_configs().items():
        try:
            description = config_module.load_config(path).meta.description
        except config_module.ConfigError as error:  # a shipped file is tested; say so rather than crash
            description = f"(invalid: {error.problems[0]})"
        print(f"{name:12s} {description}")
    print(f"\nsweeps (iwp sweep --config NAME): {', '.join(resources.shipped_sweeps())}")
    print(f"plant sets ({resources.display_path(resources.PLANTS_FILE)}): {', '.join(config_module.plant_sets())}")
    print(f"shipped in {resources.CONFIGS_DIR}")
    return EXIT_OK


def main(argv=None):
    _Parser.argv = tuple(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    try:
        if args.command == "sweep":
            args.config = resources.resolve_sweep(args.config)
        elif getattr(args, "config", None) is not None:
            args.config = resources.resolve_config(args.config)
        if args.command == "configs":
            return _configs()
        if args.command == "generate":
            return _generate(args)
        if args.command == "report":
            from codegen import traceability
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
        elif args.command in ("excite", "record", "identify"):
            return _with_library(args)
        elif args.command == "sweep":
            return _sweep(args)
    except (config_module.ConfigError, resources.UnknownConfig) as error:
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
    except ModuleNotFoundError as error:
        extra = EXTRA_OF.get((error.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"iwp {args.command}: needs {error.name}, which the base install leaves out: "
              f"pip install 'iwp-codegen[{extra}]'", file=sys.stderr)
        return EXIT_NO_LIBRARY
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
