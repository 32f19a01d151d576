"""`iwp generate` / `make generate`: validate the config, refuse unstable gains, write the kit.

The output folder (generated/ in this repository, any DIR for `iwp generate --out DIR`) is a
pure function of derive/, codegen/, c_runtime/ and the config: no timestamps, no absolute
paths, so regenerating gives byte-identical files (tests/test_golden.py). The list of (file,
text) pairs is built in `outputs`, in a fixed order. Per controller and precision the spec
(codegen/spec.py, typed by codegen/spec_schema.py) is built first, with the kernels' printed C;
the header, the source, the spec's JSON, c_runtime's controller list and the layout tables are
all rendered from the specs alone (codegen/render.py), and codegen/kit.py adds the kit's build,
examples and documentation around the C.

    from codegen import generate
    for w in generate.generate("configs/paper.toml", "generated", controllers=("pid",)):
        print(w.path, "changed" if w.changed else "unchanged")

A subset of the controllers (`controllers=`) gives their files, the plant and a kit whose build
makes the static (firmware) libraries and examples only; the shared simulation libraries need all
four (c_runtime's runner links every controller).
"""
import dataclasses
from pathlib import Path
from typing import NamedTuple

import casadi as ca

from derive import report
from codegen import stability
from codegen import config as config_module

from . import atomic_output, backend as backends, controllers, emit, kit, portable_math, spec as spec_module, traceability
from . import plant, render, resources, spec_schema, sympy_to_casadi
from . import controllers as controllers_module  # generate()'s argument shadows the module's name

MARKER = "manifest.json"  # every generated folder has it; write_tree replaces no folder without it
RUNTIME_FOLDER = render.RUNTIME_FOLDER


def prefix(controller, precision):
    return spec_schema.symbol_prefix(controller.name, precision.name)


spec_path = render.spec_path


def controller_spec(cfg, controller, precision, violated=()):
    """The typed spec of one controller in one precision (a c_printer Precision or a
    backend.CBackend), with everything its C is rendered from (codegen/render.py). violated: the
    stability conditions it breaks (generated with --allow-unstable), stated in the banners."""
    backend = backends.of(precision)
    p = spec_schema.symbol_prefix(controller.name, backend.name, controller.c_prefix)
    if cfg.codegen.math == "portable":
        backend = backend.portable(p)
    arg_dims = {arg: f"{p.upper()}_{dim}" for arg, dim in controllers.ARG_DIMENSIONS.items()}
    kernels = [backend.kernel_source(k, controller.params, p, f"{p}_params", arg_dims) for k in controller.kernels]
    # the portable functions the kernels call, plus fabs (the templates') and the bit-based finite
    # check, which every build uses (no compiler flag can remove it), and the NCO phase's sin/cos
    # of _step_counts (with either math library: it needs no range reduction, so no libm call)
    called = [f for f in portable_math.FUNCTIONS if f"{p}_{f}(" in "\n".join(kernels)]
    # the float step plan's element-wise maps run the portable function inlined in a loop (speed),
    # with either math library
    loops = list(controller.portable_functions(backend.real))
    if backend.math_prefix:  # the other maps call the portable function too (no libm at all)
        loops += [m.function for m in controller.law if isinstance(m, controllers.Map)]
    math = {"library": cfg.codegen.math,
            "portable": sorted({*called, *loops, "fabs", "finite", "phase_sincos"} if backend.math_prefix
                               else {*loops, "finite", "phase_sincos"}),
            "trig_range": (float(portable_math.constants(backend.name)["trig_range"])
                           if backend.math_prefix else None),
            "phase_error": {f: portable_math.FORMATS[backend.name].measured[f"phase_{f}"] for f in ("sin", "cos")}}
    banner_notes = stability.violation_banner(violated) + (
        "Discretisation: ZOH output, forward-Euler adaptation at T; see the header comment.",)
    vector_maps = [f for f in controller.portable_functions(backend.real) if portable_math.vectorises(f, backend.name)]
    return spec_module.build(cfg, controller, backend, stability.display_path(cfg.source), math, kernels,
                             storage_reuse=storage_reuse(controller), vector_maps=vector_maps,
                             banner_notes=banner_notes)


def controller_files(cfg, controller, precision, violated=()):
    """The spec (JSON), header and source of one controller in one precision (controller_spec)."""
    spec = controller_spec(cfg, controller, precision, violated)
    return [(spec_path(controller.name, spec.precision, controller.c_prefix), spec.to_json()),
            *render.controller_files(spec)]


def storage_reuse(controller):
    """{output array: {"name": input, "storage": its array}} for the step: the last kernel's
    increment output may use the storage of a map's result it reads (the NNC's sigma, in z) when
    every read of that input comes before the first write of the output (one array fewer on a
    firmware stack). Read from the kernel's CasADi instruction list, in the order the C printer
    emits it (one statement per instruction), so a different order only loses the reuse."""
    maps = [m for m in controller.law if isinstance(m, controllers.Map)]
    calls = [c for c in controller.law if isinstance(c, controllers.Call)]
    if not maps or not calls or "increment" not in calls[-1].results:
        return {}
    call = calls[-1]
    kernel = next(k for k in controller.kernels if k.name == call.kernel)
    function = sympy_to_casadi.sx_function(kernel.name, [(n, list(s)) for n, s in kernel.inputs],
                                           [(n, list(e)) for n, e in kernel.outputs], None)
    ops = [(function.instruction_id(k), function.instruction_input(k), function.instruction_output(k))
           for k in range(function.n_instructions())]
    increment = [name for name, _ in kernel.outputs].index("increment")
    write = [k for k, (op, _, outs) in enumerate(ops) if op == ca.OP_OUTPUT and outs[0] == increment]
    sizes = {name: value for name, value, _doc in controller.dimensions}
    for m in maps:
        if m.result not in call.args or sizes.get(m.dim, 0) < controller.n_adaptive:
            continue
        argument = call.args.index(m.result)  # the kernel's input it is passed as
        reads = [k for k, (op, ins, _) in enumerate(ops) if op == ca.OP_INPUT and ins[0] == argument]
        if reads and write and max(reads) < min(write):
            return {"increment": {"name": m.result, "storage": m.arg}}
    return {}


def runtime_files(cfg, specs):
    """c_runtime's generated half (codegen/render.py runtime_files)."""
    return render.runtime_files(specs)


def plant_files(cfg, kernels=None):
    """The plant model's header and source; kernels: plant.kernels(), if already built."""
    backend = backends.DOUBLE
    kernels = kernels or plant.kernels()
    inline = [backend.kernel_source(dataclasses.replace(k, inline=True), (), "iwp_plant_f64", "", plant.DIMENSIONS)
              for k in kernels if k.name in plant.HEADER_KERNELS]
    static = [backend.kernel_source(k, (), "iwp_plant_f64", "", plant.DIMENSIONS)
              for k in kernels if k.name not in plant.HEADER_KERNELS]
    config = spec_schema.ConfigRef(stability.display_path(cfg.source), cfg.content_hash,
                                    resources.regenerate_command(cfg.source))
    common = render.banner_context("IWP plant and encoder model for simulation", "double", config)
    context = dict(kernels=static, header_kernels=inline, n_coefficients=len(plant.COEFFICIENTS),
                   n_factors=len(plant.FACTORS), factors=plant.FACTOR_TEXT, coulomb_width=plant.COULOMB_WIDTH_TEXT,
                   config_sha256=cfg.content_hash)
    return [("plant/iwp_plant_f64.h", emit.with_banner(backend.render("plant.h.j2", **context), **common)),
            ("plant/iwp_plant_f64.c", emit.with_banner(backend.render("plant.c.j2", **context), **common))]


def _silent(message):
    pass


def _plant_model(cfg):
    return getattr(cfg.plant, "model", "iwp")


def model_outputs(cfg, names, progress=_silent):
    """outputs() for a plant model other than the IWP (derive/plants/<model>): its plant.spec.json
    and stability gate, the controllers whose derivation carries over, the plant's simulation C
    (codegen/plant_kernels.py) and the kit. No derivation report (the IWP paper's) and no shared
    simulation libraries (c_runtime's simulator is the IWP's): the kit's build makes the firmware
    libraries and the closed-loop examples."""
    from derive import plants
    from . import plant_kernels  # the plant side's kernels of any PlantModel
    progress(f"building the controllers of the {cfg.plant.description} from derive/plants/{_plant_model(cfg)}")
    built = [c for c in controllers.all_controllers(cfg) if c.name in names]
    files = [("plant.spec.json", plants.DECLARATIONS[_plant_model(cfg)].read_text()),
             ("stability.md", stability.table_markdown(cfg))]
    violations = stability.violations_by_controller(cfg, names)
    c_files, specs = [], []
    for controller in built:
        progress(f"emitting C for {controller.name} {controller.equations}: "
                 f"{len(controller.kernels)} kernels through CasADi, f32 and f64")
        for backend in backends.BACKENDS:
            more = controller_files(cfg, controller, backend, violations[controller.name])
            specs.append(spec_schema.loads(more[0][1], more[0][0]))
            c_files += more
    progress("emitting C for the plant and the encoder model (simulation only)")
    config = spec_schema.ConfigRef(stability.display_path(cfg.source), cfg.content_hash,
                                    resources.regenerate_command(cfg.source))
    c_files += plant_kernels.plant_files_for(plants.load(_plant_model(cfg)), config)
    c_files += plant_kernels.simulator_files(plants.load(_plant_model(cfg)), config, specs)
    progress("writing the kit: examples, Makefile, CMakeLists.txt, README.md, manifest.json")
    return files + c_files + kit.files(cfg, specs, c_files, violations, simulator=False)


def outputs(cfg, names=controllers.CONTROLLER_NAMES, progress=_silent):
    """The (relative path, text) pairs written to the output folder, in a fixed order.
    progress(message) is told each step (the derivation takes ~20 s with a cold cache)."""
    if _plant_model(cfg) != "iwp":
        return model_outputs(cfg, names, progress)
    built = {}  # the controllers and the plant kernels, built once (slow) for the report and the C

    def build():
        if not built:
            progress("building the controllers' and the plant's expressions from derive/")
            built["controllers"] = [c for c in controllers.all_controllers(cfg) if c.name in names]
            built["plant"] = plant.kernels()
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
            specs.append(spec_schema.loads(more[0][1], more[0][0]))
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


def generate(config_path, out_dir, *, allow_unstable=False, controllers=None, progress=_silent):
    """Load and validate the config, apply the stability gate to `controllers`, write the output.

    Returns a Written(path, changed) per output file. Raises ConfigError for a bad config,
    StabilityError when a condition a requested controller needs is violated (unless
    allow_unstable: the affected files then say so in their banners and in manifest.json), OutputError
    when out_dir cannot be written (codegen/atomic_output.py)."""
    atomic_output.check_target(out_dir, MARKER)  # before the long work: a bad --out fails at once
    cfg = config_module.load_config(config_path)
    order = controllers_module.controller_names(_plant_model(cfg))  # the plant model's (the IWP's four)
    controllers = order if controllers is None else controllers
    refused = [n for n in controllers if n not in order]
    if refused:  # a controller whose derivation does not carry over to this plant (its stability gate says why)
        why = "; ".join(f"{n}: {stability.gate(cfg)[n][1]}" for n in refused if n in stability.gate(cfg))
        raise config_module.ConfigError(
            [f"{cfg.source}: --controllers: expected some of {', '.join(order)} for the {cfg.plant.description} "
             f"(plant.model = {_plant_model(cfg)!r}), got {', '.join(refused)}, not derived for it ({why})"],
            str(cfg.source))
    stability.require_stable(cfg, allow_unstable=allow_unstable, controllers=tuple(controllers))
    names = tuple(n for n in order if n in controllers)
    # the whole folder or nothing (a full disk or an interrupt leaves the old one); a subset drops
    # the other controllers' files of an earlier run with it
    return [Written(path, state != "unchanged", state == "removed")
            for path, state in atomic_output.write_tree(out_dir, outputs(cfg, names, progress), marker=MARKER)]
