"""`iwp generate` / `make generate`: validate the config, refuse unstable gains, write the kit.

The output folder (generated/ in this repository, any DIR for `iwp generate --out DIR`) is a
pure function of derive/, codegen/, c_runtime/ and the config: no timestamps, no absolute
paths, so regenerating gives byte-identical files (tests/test_golden.py). The list of (file,
text) pairs is built in `outputs`, in a fixed order. Per controller and precision the spec
(codegen/spec.py) is built first; the header, the source, the spec's JSON, c_runtime's
controller list and the layout tables are all rendered from it, and codegen/kit.py adds the
kit's build, examples and documentation around the C.

    from codegen import generate
    for w in generate.generate("configs/paper.toml", "generated", controllers=("pid",)):
        print(w.path, "changed" if w.changed else "unchanged")

A subset of the controllers (`controllers=`) gives their files, the plant and a kit whose build
makes the static (firmware) libraries and examples only; the shared simulation libraries need all
four (c_runtime's runner links every controller).
"""
import json
from pathlib import Path
from typing import NamedTuple

from derive import model, measurement, report
from codegen import stability
from codegen import config as config_module
from derive.symbols import dq1, dq2, g, q1, q2, tau, theta

from . import backend as backends, controllers, emit, kit, portable_math, spec as spec_module, traceability
from .controllers import Kernel

RUNTIME_FOLDER = kit.SIM_DIR  # c_runtime's generated half lives beside its copy, in the kit's sim/


def prefix(controller, precision):
    return f"iwp_{controller.name}_{precision.name}"


def spec_path(name, precision):
    return f"{name}/iwp_{name}_{precision}.spec.json"


def _banner_context(cfg, title, precision_text, extra=()):
    return dict(controller_title=title, precision=precision_text, config_path=stability.display_path(cfg.source),
                config_hash=cfg.content_hash, extra=extra)


def controller_files(cfg, controller, precision, violated=()):
    """The spec (JSON), header and source of one controller in one precision (a c_printer
    Precision or a backend.CBackend). violated: the stability conditions it breaks (generated
    with --allow-unstable), stated in the C files' banners."""
    backend = backends.of(precision)
    spec = spec_module.build(cfg, controller, backend, stability.display_path(cfg.source))
    p = spec["prefix"]
    arg_dims = {arg: f"{spec['macro_prefix']}_{dim}" for arg, dim in controllers.ARG_DIMENSIONS.items()}
    kernels = [backend.kernel_source(k, controller.params, p, f"{p}_params", arg_dims) for k in controller.kernels]
    purity = ("float: every literal, variable and math call is single precision (sinf, tanhf, 1.5f)"
              if backend.real == "float" else "double")
    extra = stability.violation_banner(violated) + (
        "Discretisation: ZOH output, forward-Euler adaptation at T; see the header comment.",)
    common = _banner_context(cfg, f"{spec['title']} {spec['equations']}", purity, extra)
    functions = controller.portable_functions(backend.real)
    portable = (portable_math.render_guard() + "\n#include <stdint.h>\n\n" + portable_math.render(p, backend.name, functions)
                if functions else "")
    context = dict(spec=spec, kernels=kernels, interval=spec_module.interval_text, portable=portable)
    header = emit.with_banner(backend.render("controller.h.j2", **context), **common)
    source = emit.with_banner(backend.render("controller.c.j2", **context), **common)
    folder = controller.name
    return [(spec_path(folder, backend.name), spec_module.to_json(spec)), (f"{folder}/{p}.h", header),
            (f"{folder}/{p}.c", source)]


def runtime_files(cfg, specs):
    """c_runtime's generated half: the controller list and the layout table of every struct."""
    by_precision = {b.name: [s for s in specs if s["precision"] == b.name] for b in backends.BACKENDS}
    common = _banner_context(cfg, "the generated controllers, for c_runtime/ (simulation, not firmware)", "both")
    files = [(f"{RUNTIME_FOLDER}/iwp_controllers.h",
              emit.with_banner(backends.DOUBLE.render("controllers.h.j2", by_precision=by_precision), **common))]
    for b in backends.BACKENDS:
        text = b.render("layout.c.j2", specs=by_precision[b.name], precision=b.name)
        files.append((f"{RUNTIME_FOLDER}/iwp_layout_{b.name}.c", emit.with_banner(text, **common)))
    return files


def plant_kernels():
    accelerations = model.accelerations_theta()
    return (
        Kernel("dynamics_eq2", "(1)-(8), (14)-(18)",
               "x' = [q1', q2', q1'', q2''] from M q'' + g(q) + fv(q') = [0, tau], in theta",
               (("x", (q1, q2, dq1, dq2)), ("theta", tuple(theta)), ("gravity", (g,)), ("tau", (tau,))),
               (("xdot", (dq1, dq2, accelerations[0], accelerations[1])),)),
        Kernel("encoder_quantisation", "NOTES.md measurement chain",
               "whole counts, floor-truncated, edges at phase (in counts)",
               (("angle", (measurement.angle,)), ("counts", (measurement.counts,)), ("phase", (measurement.phase,))),
               (("q", (measurement.encoder_quantisation(),)),)),
    )


PLANT_DIMENSIONS = {"x": "IWP_PLANT_F64_NUM_STATE", "theta": "IWP_PLANT_F64_NUM_THETA",
                    "xdot": "IWP_PLANT_F64_NUM_STATE"}


def plant_files(cfg, kernels=None):
    """The plant model's header and source; kernels: plant_kernels(), if already built."""
    backend = backends.DOUBLE
    kernels = [backend.kernel_source(k, (), "iwp_plant_f64", "", PLANT_DIMENSIONS)
               for k in (kernels or plant_kernels())]
    common = _banner_context(cfg, "IWP plant and encoder model for simulation", "double")
    return [("plant/iwp_plant_f64.h", emit.with_banner(backend.render("plant.h.j2"), **common)),
            ("plant/iwp_plant_f64.c", emit.with_banner(backend.render("plant.c.j2", kernels=kernels), **common))]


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
    c_files, specs = [], []
    for controller in build()["controllers"]:
        progress(f"emitting C for {controller.name} {controller.equations}: "
                 f"{len(controller.kernels)} kernels through CasADi, f32 and f64")
        for backend in backends.BACKENDS:
            more = controller_files(cfg, controller, backend, violations[controller.name])
            specs.append(json.loads(more[0][1]))
            c_files += more
    if tuple(names) == tuple(controllers.CONTROLLER_NAMES):  # the simulator links every controller
        c_files += runtime_files(cfg, specs)
    progress("emitting C for the plant and the encoder model (simulation only)")
    c_files += plant_files(cfg, build()["plant"])
    progress("writing the kit: examples, Makefile, CMakeLists.txt, README.md, manifest.json")
    simulator = tuple(names) == tuple(controllers.CONTROLLER_NAMES)
    return files + c_files + kit.files(cfg, specs, c_files, violations, simulator)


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
    allow_unstable: the affected files then say so in their banners and in manifest.json)."""
    cfg = config_module.load_config(config_path)
    stability.require_stable(cfg, allow_unstable=allow_unstable, controllers=tuple(controllers))
    names = tuple(n for n in CONTROLLER_ORDER if n in controllers)
    out_dir = Path(out_dir)
    written = []
    produced = set()
    for name, text in outputs(cfg, names, progress):
        path = out_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        changed = not path.exists() or path.read_text() != text
        if changed:  # keep timestamps: no needless C rebuild
            path.write_text(text)
        written.append(Written(path, changed))
        produced.add(path)
    # a subset: drop the other controllers' files (and the simulator's list) of an earlier run
    stale = [out_dir / n / f"iwp_{n}_{b.name}{ext}" for n in CONTROLLER_ORDER if n not in names
             for b in backends.BACKENDS for ext in (".h", ".c", ".spec.json")]
    stale += [out_dir / kit.examples.example_path(n, b.name) for n in CONTROLLER_ORDER if n not in names
              for b in backends.BACKENDS]
    stale += [out_dir / RUNTIME_FOLDER / f for f in ("iwp_controllers.h", "iwp_layout_f32.c", "iwp_layout_f64.c",
                                                     *kit.resources.C_RUNTIME_FILES)]
    for path in stale:
        if path not in produced and path.is_file():
            path.unlink()
            written.append(Written(path, True, removed=True))
    return written
