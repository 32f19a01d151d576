"""`make generate`: validate the config, refuse unstable gains, write generated/.

The output folder is a pure function of derive/, codegen/, c_runtime/'s file list and the
config: no timestamps, no absolute paths, so regenerating gives byte-identical files
(tests/test_golden.py). The list of (file, text) pairs is built in `outputs`, in a fixed order.
Per controller and precision the spec (codegen/spec.py) is built first; the header, the source,
the spec's JSON, c_runtime's controller list and the layout tables are all rendered from it.
"""
import json
from pathlib import Path

from derive import model, measurement, report
from codegen import stability
from codegen import config as config_module
from derive.symbols import dq1, dq2, g, q1, q2, tau, theta

from . import backend as backends, controllers, emit, portable_math, spec as spec_module
from .controllers import Kernel

REPO_ROOT = Path(__file__).resolve().parents[1]
C_RUNTIME = ("c_runtime/iwp_runtime.h", "c_runtime/iwp_sim.hpp", "c_runtime/iwp_runner.cpp",
             "c_runtime/iwp_build_info.c")
RUNTIME_FOLDER = "runtime"


def prefix(controller, backend):
    return f"iwp_{controller.name}_{backend.name}"


def spec_path(name, precision):
    return f"{name}/iwp_{name}_{precision}.spec.json"


def _banner_context(cfg, title, precision_text, extra=()):
    return dict(controller_title=title, precision=precision_text, config_path=stability.display_path(cfg.source),
                config_hash=cfg.content_hash, extra=extra)


def controller_files(cfg, controller, backend):
    """The spec, header and source of one controller in one precision, and the spec itself."""
    spec = spec_module.build(cfg, controller, backend, stability.display_path(cfg.source))
    p = spec["prefix"]
    arg_dims = {arg: f"{spec['macro_prefix']}_{dim}" for arg, dim in controllers.ARG_DIMENSIONS.items()}
    kernels = [backend.kernel_source(k, controller.params, p, f"{p}_params", arg_dims) for k in controller.kernels]
    purity = ("float: every literal, variable and math call is single precision (sinf, tanhf, 1.5f)"
              if backend.real == "float" else "double")
    common = _banner_context(cfg, f"{spec['title']} {spec['equations']}", purity,
                             ("Discretisation: ZOH output, forward-Euler adaptation at T; see the header comment.",))
    functions = controller.portable_functions(backend.real)
    portable = (portable_math.render_guard() + "\n#include <stdint.h>\n\n" + portable_math.render(p, backend.name, functions)
                if functions else "")
    context = dict(spec=spec, kernels=kernels, interval=spec_module.interval_text, portable=portable)
    header = emit.with_banner(backend.render("controller.h.j2", **context), **common)
    source = emit.with_banner(backend.render("controller.c.j2", **context), **common)
    folder = controller.name
    files = [(spec_path(folder, backend.name), spec_module.to_json(spec)), (f"{folder}/{p}.h", header),
             (f"{folder}/{p}.c", source)]
    return files, spec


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


def plant_files(cfg):
    backend = backends.DOUBLE
    kernels = [backend.kernel_source(k, (), "iwp_plant_f64", "", PLANT_DIMENSIONS) for k in plant_kernels()]
    common = _banner_context(cfg, "IWP plant and encoder model for simulation", "double")
    return [("plant/iwp_plant_f64.h", emit.with_banner(backend.render("plant.h.j2"), **common)),
            ("plant/iwp_plant_f64.c", emit.with_banner(backend.render("plant.c.j2", kernels=kernels), **common))]


def build_files(c_files, specs, cfg):
    """The generated Makefile (builds build/ from generated/ and c_runtime/) and the manifest the
    Python binding reads: the controllers and their specs, the sources a library is built from
    (to tell a stale library from a current one) and the config they came from."""
    names = list(dict.fromkeys(s["controller"] for s in specs))
    precisions = [b.name for b in backends.BACKENDS]
    sources = {prec: [f for f, _ in c_files if f.endswith(f"_{prec}.c") and f.split("/")[0] in names]
               for prec in precisions}
    hashed = sorted(f"generated/{f}" for f, _ in c_files) + list(C_RUNTIME)
    makefile = backends.DOUBLE.render("Makefile.j2", controllers=sources, plant="plant/iwp_plant_f64.c",
                                      hashed=hashed, folders=[*names, RUNTIME_FOLDER],
                                      layout={prec: f"{RUNTIME_FOLDER}/iwp_layout_{prec}.c" for prec in precisions})
    manifest = json.dumps({
        "config": {"path": stability.display_path(cfg.source), "sha256": cfg.content_hash},
        "controllers": names,
        "specs": {prec: {name: spec_path(name, prec) for name in names} for prec in precisions},
        "hashed_sources": hashed,
        "libraries": {prec: {"shared": f"build/libiwp_{prec}.so", "static": f"build/libiwp_{prec}.a"}
                      for prec in precisions}}, indent=2) + "\n"
    return [("Makefile", makefile), ("manifest.json", manifest)]


def outputs(cfg):
    """The (relative path, text) pairs written to the output folder, in a fixed order."""
    files = [("derivation_report.md", report.render()), ("stability.md", stability.table_markdown(cfg))]
    c_files, specs = [], []
    for controller in controllers.all_controllers(cfg):
        for backend in backends.BACKENDS:
            more, spec = controller_files(cfg, controller, backend)
            c_files += more
            specs.append(spec)
    c_files += runtime_files(cfg, specs)
    c_files += plant_files(cfg)
    return files + c_files + build_files(c_files, specs, cfg)


def generate(config_path, out_dir, *, allow_unstable=False):
    cfg = config_module.load_config(config_path)
    stability.require_stable(cfg, allow_unstable=allow_unstable)
    out_dir = Path(out_dir)
    written = []
    for name, text in outputs(cfg):
        path = out_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:  # keep timestamps: no needless C rebuild
            path.write_text(text)
        written.append(path)
    return written
