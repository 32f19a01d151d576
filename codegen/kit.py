"""The kit folder `iwp generate --out DIR` writes: self-contained, it depends on nothing of this
repository or package once written.

Beside the controllers' C and specs, the plant and c_runtime's generated half (generate.py) it
holds the C++ simulator sources (sim/, copied from the shipped c_runtime/), the example mains
(examples.py), the config it was generated from (config.toml), manifest.json (every path
relative to DIR), README.md (its C API reference rendered from the specs), a Makefile, a
CMakeLists.txt and iwp_numerics.mk, the compiler flags the numerics rely on, which both build
systems pass on as usage requirements.
"""
import json
from pathlib import Path

from . import backend as backends, board, escape, examples, resources, stability
from .render import RUNTIME_FOLDER as SIM_DIR
PLANT_STEM = "plant/iwp_plant_f64"  # the IWP's; plant_stem(cfg) for any plant


def plant_stem(cfg):
    return f"plant/{getattr(cfg, 'c_prefix', 'iwp_')}plant_f64"
CONFIG_COPY = "config.toml"
TOOLCHAIN_FILE = "cmake/arm-none-eabi-cortex-m4f.cmake"
# The flags every compile of the kit's sources needs (GCC/Clang spelling), and why.
NUMERICS_FLAGS = (
    ("-ffp-contract=off", "no fused multiply-add: a contracted a*b + c is rounded once instead of twice, "
                          "which moves every kernel's result in its last bits; the cross-checks against the "
                          "reference, the golden results and the examples' e1 RMS are exact to those bits"),
    ("-fno-fast-math", "IEEE arithmetic: the float builds' compensated sums and the portable math rely on "
                       "no reassociation, and the headers refuse -ffast-math / -ffinite-math-only with "
                       "#error (the finiteness check itself reads the bits, so no flag removes it)"),
)


def sim_files():
    """sim/<file>: the shipped C++ simulator sources, copied byte for byte."""
    return [(f"{SIM_DIR}/{name}", (resources.C_RUNTIME_DIR / name).read_text()) for name in resources.C_RUNTIME_FILES]


def hashed_sources(c_files, simulator=True):
    """The files the shared libraries are built from (and the specs describing them), in the order
    the sources hash reads them."""
    return sorted(name for name, _ in c_files) + ([f for f, _ in sim_files()] if simulator else [])


def _targets(specs):
    return [dict(prefix=s["prefix"], short=f"{s['controller']}_{s['precision']}", dir=s["controller"],
                 precision=s["precision"], stem=f"{s['controller']}/{s['prefix']}", spec=s) for s in specs]


def manifest(cfg, specs, c_files, violations, simulator):
    entries = {}
    for t in _targets(specs):
        entries.setdefault(t["dir"], {})[t["precision"]] = {
            "header": f"{t['stem']}.h", "source": f"{t['stem']}.c", "spec": f"{t['stem']}.spec.json",
            "static_library": f"build/lib{t['prefix']}.a", "cmake_target": f"iwp::{t['short']}",
            "example": examples.example_path(t["dir"], t["precision"], cfg.c_prefix)}
    despite = {name: stability.violation_note(v) for name, v in violations.items() if v and name in entries}
    return json.dumps({
        "generator": {"name": "iwp-codegen", "version": resources.generator_version(),
                      "regenerate": resources.regenerate_command(cfg.source)},
        "config": {"path": resources.display_path(cfg.source), "sha256": cfg.content_hash, "file": CONFIG_COPY},
        "controllers": entries,
        **({"generated_despite_violated_conditions": despite} if despite else {}),
        "plant": {"header": f"{plant_stem(cfg)}.h", "source": f"{plant_stem(cfg)}.c", "cmake_target": "iwp::plant_f64",
                  **({} if cfg.plant.model == "iwp" else {"model": cfg.plant.model, "spec": "plant.spec.json"})},
        **({} if cfg.plant.model == "iwp" else {"stability": {
            name: {"gate": status, "note": note, "generated": name in entries}
            for name, (status, note) in stability.gate(cfg).items()}}),
        "numerics_flags": [flag for flag, _ in NUMERICS_FLAGS],
        "hashed_sources": hashed_sources(c_files, simulator),
        "libraries": {b.name: {"shared": f"build/libiwp_{b.name}.so"} for b in backends.BACKENDS} if simulator else {},
        **({"plant_simulator": {"shared": f"build/lib{sim['library']}", "spec": "plant.spec.json"}}
           if (sim := _plant_simulator(cfg, c_files)) else {}),
    }, indent=2) + "\n"


def _default_text(param):
    values = param["default"]
    if len(values) == 1:
        return f"{values[0]:.9g}"
    if len(values) <= 5:
        return ", ".join(f"{v:.6g}" for v in values)
    return f"{len(values)} values"


def by_precision(specs):
    """The first spec of each precision, in order."""
    first = {}
    for s in specs:
        first.setdefault(s["precision"], s)
    return list(first.values())


def readme(cfg, specs, example_texts, violations=None):
    first = examples.example_path(*examples.README_EXAMPLE, cfg.c_prefix)
    if first not in example_texts:  # a subset without it: the first example generated
        first = next(iter(example_texts))
    by_controller = {}
    for s in specs:  # one reference per controller (the defaults are the config's, in both precisions)
        by_controller.setdefault(s["controller"], s)
    reference = [dict(s=s, params=[dict(p=p, default=_default_text(p), interval=p.interval.text())
                                   for p in s["params"]]) for s in by_controller.values()]
    any_spec = specs[0]
    targets = _targets(specs)
    shown = next((t for t in targets if (t["dir"], t["precision"]) == examples.README_EXAMPLE), targets[0])
    model_plant = cfg.plant.model != "iwp"
    return backends.DOUBLE.render(
        "kit/README.md.j2", cfg=cfg, regenerate=resources.regenerate_command(cfg.source), config_path=escape.md_code(resources.display_path(cfg.source)),
        plant_name=escape.md_code(cfg.plant.name), plant_provenance=escape.md_text(cfg.plant.provenance), targets=targets,
        kit_title=f"{cfg.plant.description} controllers" if model_plant else "IWP controllers",
        plant_model=cfg.plant.model if model_plant else None, plant_title=cfg.plant.description,
        generated_names=", ".join(f"`{name}`" for name in by_controller), shown=shown, c_prefix=cfg.c_prefix,
        plant_stem=plant_stem(cfg), channels=cfg.channels,
        controllers=reference, flags=NUMERICS_FLAGS, status_bits=any_spec["status_bits"],
        fault_mask=any_spec["fault_mask"], fault_contract=any_spec["fault_contract"],
        snippet=examples.snippet(example_texts[first]), snippet_example=first,
        unstable=[escape.md_text(line) for line in stability.unstable_lines(cfg, list(by_controller))]
        if any((violations or {}).values()) else [],
        dimensions=[d for d in any_spec["dimensions"] if d["name"] in ("NUM_STATE", "NUM_REF", "NUM_ENCODERS")],
        trig_ranges={s["precision"]: s["math"]["trig_range"] for s in by_precision(specs)
                     if s["math"].get("trig_range")})


def _plant_simulator(cfg, c_files):
    """A model plant's kit with its simulator's sources (sim/plant_runner.cpp): the library `make sim`
    builds, {library}; None for the IWP (its simulator is sim/iwp_runner.cpp) or without them."""
    if cfg.plant.model == "iwp" or not any(name == f"{SIM_DIR}/plant_runner.cpp" for name, _ in c_files):
        return None
    return {"library": f"{cfg.c_prefix}f64.so", "plant_source": f"{plant_stem(cfg)}.c",
            "dirs": list(dict.fromkeys(name.split("/")[0] for name, _ in c_files if name.endswith(".spec.json")))}


def config_text(cfg):
    """The config file the kit was generated from, byte for byte (its sha256 is in the manifest)."""
    return Path(cfg.source).read_bytes().decode("utf-8")


def files(cfg, specs, c_files, violations, simulator=True):
    """(path, text) of everything in the kit but the C and specs generate.py writes (c_files);
    violations: {controller: the stability conditions it was generated despite}; simulator: the
    kit holds every controller, so its build can make the shared simulation libraries."""
    render = backends.DOUBLE.render
    targets = _targets(specs)
    example_files = examples.example_files(cfg, specs, cfg.c_prefix)
    shared = {b.name: [t for t in targets if t["precision"] == b.name] for b in backends.BACKENDS}
    regenerate = resources.regenerate_command(cfg.source)
    common = dict(static=targets, hashed=hashed_sources(c_files, simulator), flags=NUMERICS_FLAGS, sim_dir=SIM_DIR,
                  simulator=simulator, regenerate=regenerate, version=resources.generator_version(),
                  config_sha256=cfg.content_hash, c_prefix=cfg.c_prefix)
    makefile = render("kit/Makefile.j2", **common, prefixes=[t["prefix"] for t in targets], plant_stem=plant_stem(cfg),
                      include_dirs=[*dict.fromkeys(t["dir"] for t in targets), "plant"],
                      shared={prec: [t["stem"] for t in members] for prec, members in shared.items()},
                      plant_simulator=_plant_simulator(cfg, c_files))
    board_spec = board.board_spec(specs) if board.files(cfg, specs) else None
    cmake = render("kit/CMakeLists.txt.j2", **common, shared=shared, plant_simulator=_plant_simulator(cfg, c_files),
                   board=None if board_spec is None else f"{board_spec['controller']}_{board_spec['precision']}")
    toolchain = render("kit/arm-none-eabi-cortex-m4f.cmake.j2", regenerate=regenerate)
    numerics = render("kit/iwp_numerics.mk.j2", flags=NUMERICS_FLAGS, regenerate=regenerate)
    return [*(sim_files() if simulator else []), *example_files, (CONFIG_COPY, config_text(cfg)),
            *board.files(cfg, specs), (TOOLCHAIN_FILE, toolchain),
            ("Makefile", makefile), ("CMakeLists.txt", cmake), ("iwp_numerics.mk", numerics),
            ("README.md", readme(cfg, specs, dict(example_files), violations)),
            ("manifest.json", manifest(cfg, specs, c_files, violations, simulator))]
