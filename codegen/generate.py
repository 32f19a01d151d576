"""`make generate`: validate the config, refuse unstable gains, write generated/.

The output folder is a pure function of derive/, codegen/, c_runtime/'s file list and the
config: no timestamps, no absolute paths, so regenerating gives byte-identical files
(tests/test_golden.py). The list of (file, text) pairs is built in `outputs`, in a fixed order.

    from codegen import generate
    for w in generate.generate("configs/paper.toml", "generated", controllers=("pid",)):
        print(w.path, "changed" if w.changed else "unchanged")

A subset of the controllers (`controllers=`) gives their files, the plant, a Makefile that builds
the static (firmware) libraries only, and a manifest listing the subset; the shared simulation
libraries need all four (c_runtime's runner links every controller).
"""
import json
from pathlib import Path
from typing import NamedTuple

from derive import model, measurement, report
from codegen import stability
from codegen import config as config_module
from derive.symbols import dq1, dq2, g, q1, q2, tau, theta

from . import atomic_output, c_printer, controllers, emit, traceability
from .controllers import Kernel

REPO_ROOT = Path(__file__).resolve().parents[1]
MARKER = "manifest.json"  # every generated folder has it; write_tree replaces no folder without it
C_RUNTIME = ("c_runtime/iwp_runtime.h", "c_runtime/iwp_sim.hpp", "c_runtime/iwp_runner.cpp",
             "c_runtime/iwp_build_info.c")


def prefix(controller, precision):
    return f"iwp_{controller.name}_{precision.name}"


def controller_files(cfg, controller, precision, violated=()):
    """The header and source of one controller in one precision. violated: the stability
    conditions it breaks (generated with --allow-unstable), stated in both files' banners."""
    env = emit.environment()
    env.filters["literal"] = precision.number
    p = prefix(controller, precision)
    params_type = f"{p}_params"
    kernels = [emit.kernel_source(k, controller.params, precision, p, params_type) for k in controller.kernels]
    compensated = precision.ctype == "float" and controller.n_adaptive > 0
    context = dict(c=controller, prefix=p, real=precision.ctype, kernels=kernels, compensated=compensated,
                   fabs=precision.math("fabs"), status_bits=controllers.STATUS_BITS,
                   fault_mask=controllers.FAULT_MASK, violated_conditions=violated)
    purity = ("float: every literal, variable and math call is single precision (sinf, tanhf, 1.5f)"
              if precision.ctype == "float" else "double")
    extra = ("Discretisation: ZOH output, forward-Euler adaptation at T; see the header comment.",)
    extra = stability.violation_banner(violated) + extra
    common = dict(controller_title=f"{controller.title} {controller.equations}", precision=purity,
                  config_path=stability.display_path(cfg.source), config_hash=cfg.content_hash, extra=extra)
    header = emit.with_banner(env.get_template("controller.h.j2").render(**context), **common)
    source = emit.with_banner(env.get_template("controller.c.j2").render(**context), **common)
    folder = controller.name
    return [(f"{folder}/{p}.h", header), (f"{folder}/{p}.c", source)]


def plant_kernels():
    accelerations = model.accelerations_theta()
    return (
        Kernel("dynamics_eq2", "(1)-(8), (14)-(18)",
               "x' = [q1', q2', q1'', q2''] from M q'' + g(q) + fv(q') = [0, tau], in theta",
               (("x", (q1, q2, dq1, dq2)), ("c", (*theta, g, tau))),
               (("xdot", (dq1, dq2, accelerations[0], accelerations[1])),)),
        Kernel("encoder_quantisation", "NOTES.md measurement chain",
               "whole counts, floor-truncated, edges at phase (in counts)",
               (("m", (measurement.angle, measurement.counts, measurement.phase)),),
               (("q", (measurement.encoder_quantisation(),)),)),
    )


def plant_files(cfg, kernels=None):
    """The plant model's header and source; kernels: plant_kernels(), if already built."""
    precision = c_printer.DOUBLE
    env = emit.environment()
    kernels = [emit.kernel_source(k, (), precision, "iwp_plant_f64", "") for k in (kernels or plant_kernels())]
    common = dict(controller_title="IWP plant and encoder model for simulation", precision="double",
                  config_path=stability.display_path(cfg.source), config_hash=cfg.content_hash)
    return [("plant/iwp_plant_f64.h", emit.with_banner(env.get_template("plant.h.j2").render(), **common)),
            ("plant/iwp_plant_f64.c", emit.with_banner(env.get_template("plant.c.j2").render(kernels=kernels), **common))]


def build_files(c_files, cfg, names=controllers.CONTROLLER_NAMES, violations=None):
    """The generated Makefile (builds build/ from generated/ and c_runtime/) and the manifest the
    Python binding uses to tell a stale library from a current one (and to find the config the
    struct layouts come from); the manifest also records the controllers generated and, per
    controller, the stability conditions it was generated despite (--allow-unstable)."""
    simulator = tuple(names) == tuple(controllers.CONTROLLER_NAMES)
    violations = violations or {}
    by_precision = {prec.name: [f for f, _ in c_files if f.endswith(f"_{prec.name}.c") and not f.startswith("plant/")]
                    for prec in c_printer.PRECISIONS}
    hashed = sorted(f"generated/{f}" for f, _ in c_files) + list(C_RUNTIME)
    env = emit.environment()
    makefile = env.get_template("Makefile.j2").render(
        controllers=by_precision, plant="plant/iwp_plant_f64.c", hashed=hashed,
        names=list(names), simulator=simulator)
    libraries = {prec: ({"shared": f"build/libiwp_{prec}.so"} if simulator else {}) | {"static": f"build/libiwp_{prec}.a"}
                 for prec in by_precision}
    despite = {name: stability.violation_note(violations[name]) for name in names if violations.get(name)}
    manifest = {"config": {"path": stability.display_path(cfg.source), "sha256": cfg.content_hash},
                "controllers": list(names)}
    if despite:
        manifest["generated_despite_violated_conditions"] = despite
    manifest |= {"hashed_sources": hashed, "libraries": libraries}
    manifest = json.dumps(manifest, indent=2) + "\n"
    return [("Makefile", makefile), ("manifest.json", manifest)]


def _silent(message):
    pass


def outputs(cfg, names=controllers.CONTROLLER_NAMES, progress=_silent):
    """The (relative path, text) pairs written to the output folder, in a fixed order.
    progress(message) is told each step (the derivation takes ~20 s with a cold cache)."""
    built = {}  # the controllers and the plant kernels, built once (slow) for the report and the C

    def build():
        if not built:
            progress("building the controllers' and the plant's expressions from derive/")
            built["controllers"] = [c for c in controllers.all_controllers(cfg) if c.name in names]
            built["plant"] = plant_kernels()
        return built

    report_text = report.render(lambda: traceability.trace(build()["controllers"], build()["plant"]),
                                progress=progress)
    files = [("derivation_report.md", report_text), ("stability.md", stability.table_markdown(cfg))]
    violations = stability.violations_by_controller(cfg, names)
    c_files = []
    for controller in build()["controllers"]:
        progress(f"emitting C for {controller.name} {controller.equations}: "
                 f"{len(controller.kernels)} kernels through CasADi, f32 and f64")
        for precision in c_printer.PRECISIONS:
            c_files += controller_files(cfg, controller, precision, violations[controller.name])
    progress("emitting C for the plant and the encoder model (simulation only)")
    c_files += plant_files(cfg, build()["plant"])
    return files + c_files + build_files(c_files, cfg, names, violations)


class Written(NamedTuple):
    path: Path
    changed: bool           # False: the file already had this content and was left untouched
    removed: bool = False   # a controller's file left from an earlier run, not requested this time


CONTROLLER_ORDER = controllers.CONTROLLER_NAMES


def generate(config_path, out_dir, *, allow_unstable=False, controllers=controllers.CONTROLLER_NAMES,
             progress=_silent):
    """Load and validate the config, apply the stability gate to `controllers`, write the output.

    Returns a Written(path, changed) per output file. Raises ConfigError for a bad config,
    StabilityError when a condition a requested controller needs is violated (unless
    allow_unstable: the affected files then say so in their banners and in manifest.json), OutputError
    when out_dir cannot be written (codegen/atomic_output.py)."""
    atomic_output.check_target(out_dir, MARKER)  # before the long work: a bad --out fails at once
    cfg = config_module.load_config(config_path)
    stability.require_stable(cfg, allow_unstable=allow_unstable, controllers=tuple(controllers))
    names = tuple(n for n in CONTROLLER_ORDER if n in controllers)
    # the whole folder or nothing (a full disk or an interrupt leaves the old one); a subset drops
    # the other controllers' files of an earlier run with it
    return [Written(path, state != "unchanged", state == "removed")
            for path, state in atomic_output.write_tree(out_dir, outputs(cfg, names, progress), marker=MARKER)]

