"""`iwp generate` / `make generate`: validate the config, refuse unstable gains, write the kit.

The output folder (generated/ in this repository, any DIR for `iwp generate --out DIR`) is a
pure function of derive/, codegen/, c_runtime/ and the config: no timestamps, no absolute
paths, so regenerating gives byte-identical files (tests/test_golden.py). The list of (file,
text) pairs is built in `outputs`, in a fixed order; codegen/kit.py adds the kit's build and
documentation files around the C.
"""
from pathlib import Path

from derive import model, measurement, report
from codegen import stability
from codegen import config as config_module
from derive.symbols import dq1, dq2, g, q1, q2, tau, theta

from . import c_printer, controllers, emit, kit
from .controllers import Kernel


def prefix(controller, precision):
    return f"iwp_{controller.name}_{precision.name}"


def controller_files(cfg, controller, precision):
    env = emit.environment()
    env.filters["literal"] = precision.number
    p = prefix(controller, precision)
    params_type = f"{p}_params"
    kernels = [emit.kernel_source(k, controller.params, precision, p, params_type) for k in controller.kernels]
    compensated = precision.ctype == "float" and controller.n_adaptive > 0
    context = dict(c=controller, prefix=p, real=precision.ctype, kernels=kernels, compensated=compensated,
                   fabs=precision.math("fabs"), status_bits=controllers.STATUS_BITS,
                   fault_mask=controllers.FAULT_MASK)
    purity = ("float: every literal, variable and math call is single precision (sinf, tanhf, 1.5f)"
              if precision.ctype == "float" else "double")
    extra = ("Discretisation: ZOH output, forward-Euler adaptation at T; see the header comment.",)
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


def plant_files(cfg):
    precision = c_printer.DOUBLE
    env = emit.environment()
    kernels = [emit.kernel_source(k, (), precision, "iwp_plant_f64", "") for k in plant_kernels()]
    common = dict(controller_title="IWP plant and encoder model for simulation", precision="double",
                  config_path=stability.display_path(cfg.source), config_hash=cfg.content_hash)
    return [("plant/iwp_plant_f64.h", emit.with_banner(env.get_template("plant.h.j2").render(), **common)),
            ("plant/iwp_plant_f64.c", emit.with_banner(env.get_template("plant.c.j2").render(kernels=kernels), **common))]


def outputs(cfg):
    """The (relative path, text) pairs written to the output folder, in a fixed order."""
    files = [("derivation_report.md", report.render()), ("stability.md", stability.table_markdown(cfg))]
    all_controllers = controllers.all_controllers(cfg)
    c_files = []
    for controller in all_controllers:
        for precision in c_printer.PRECISIONS:
            c_files += controller_files(cfg, controller, precision)
    c_files += plant_files(cfg)
    return files + c_files + kit.files(cfg, all_controllers, c_files)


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
