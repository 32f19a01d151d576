"""The C of one spec: a controller's header and source, and c_runtime's controller list and
layout tables, rendered from the typed specs alone (codegen/spec_schema.py; the layout tables'
rows of the simulator's own structs come from codegen/sim_abi.py).

Everything the templates read is in the spec (the kernels' printed C included), so a kit's C is
a function of its .spec.json files: `iwp generate` renders through here, and tests/test_render.py
renders every controller's and c_runtime's C of generated/ from the committed specs and compares
byte for byte.
"""
from . import backend as backends, emit, portable_math, sim_abi, spec_schema

RUNTIME_FOLDER = "sim"  # c_runtime's generated half lives beside its copy, in the kit's sim/


def spec_path(name, precision, c_prefix=spec_schema.IWP_C_PREFIX):
    return f"{name}/{spec_schema.symbol_prefix(name, precision, c_prefix)}.spec.json"


def banner_context(title, precision_text, config, extra=()):
    """emit.with_banner's arguments; config: the spec's ConfigRef (display path and sha256)."""
    return dict(controller_title=title, precision=precision_text, config_path=config.path,
                config_hash=config.sha256, regenerate=config.regenerate, extra=tuple(extra))


def backend_of(spec):
    """The CBackend that renders spec: its precision, calling the portable math under the
    controller's prefix when spec.math.library is "portable"."""
    backend = next(b for b in backends.BACKENDS if b.name == spec.precision)
    return backend.portable(spec.prefix) if spec.math.library == "portable" else backend


def controller_files(spec):
    """[(header path, text), (source path, text)] of one controller in one precision."""
    backend = backend_of(spec)
    p = spec.prefix
    math_block = backends.fold_comment_lines(portable_math.render(p, backend.name, list(spec.math.portable)))
    purity = ("float: every literal, variable and math call is single precision (sinf, tanhf, 1.5f)"
              if backend.real == "float" else "double")
    common = banner_context(f"{spec.title} {spec.equations}", purity, spec.config, spec.banner_notes)
    vector_select = portable_math.uses_vector_select(backend.name, list(spec.math.portable))
    context = dict(spec=spec, kernels=[k.source for k in spec.kernels], interval=lambda i: i.text(),
                   math_block=math_block, fp_guard=portable_math.render_guard(vector_select),
                   storage_reuse=spec.storage_reuse, vector_maps=list(spec.vector_maps))
    header = emit.with_banner(backend.render("controller.h.j2", **context), **common)
    source = emit.with_banner(backend.render("controller.c.j2", **context), **common)
    return [(f"{spec.controller}/{p}.h", header), (f"{spec.controller}/{p}.c", source)]


def runtime_files(specs):
    """c_runtime's generated half: the controller list and the layout table of every struct (the
    controllers' from the specs, the simulator's from codegen/sim_abi.py)."""
    by_precision = {b.name: [s for s in specs if s.precision == b.name] for b in backends.BACKENDS}
    common = banner_context("the generated controllers, for c_runtime/ (simulation, not firmware)", "both",
                            specs[0].config)
    files = [(f"{RUNTIME_FOLDER}/iwp_controllers.h",
              emit.with_banner(backends.DOUBLE.render("controllers.h.j2", by_precision=by_precision,
                                                        option_conditions=sim_abi.options_conditions(),
                                                        config_sha256=specs[0].config.sha256), **common))]
    for b in backends.BACKENDS:
        text = b.render("layout.c.j2", specs=by_precision[b.name], precision=b.name, sim_structs=sim_abi.SIM_STRUCTS,
                        sim_layout_function=sim_abi.LAYOUT_FUNCTION.format(precision=b.name))
        files.append((f"{RUNTIME_FOLDER}/iwp_layout_{b.name}.c", emit.with_banner(text, **common)))
    return files
