"""The kit folder `iwp generate --out DIR` writes: self-contained, it depends on nothing of this
repository or package once written.

Beside the controllers' and the plant's C (generate.py) it holds the C++ simulator sources
(sim/, copied from the shipped c_runtime/), the example mains (examples.py), the config it was
generated from (config.toml), manifest.json (every path relative to DIR), README.md, a Makefile,
a CMakeLists.txt and iwp_numerics.mk, the compiler flags the numerics rely on, which both build
systems pass on as usage requirements.
"""
import json
from pathlib import Path

from . import c_printer, controllers as controllers_module, emit, examples, resources

SIM_DIR = "sim"
PLANT_STEM = "plant/iwp_plant_f64"
CONFIG_COPY = "config.toml"
# The flags every compile of the kit's sources needs (GCC/Clang spelling), and why.
NUMERICS_FLAGS = (
    ("-ffp-contract=off", "no fused multiply-add: a contracted a*b + c is rounded once instead of twice, "
                          "which moves every kernel's result in its last bits; the cross-checks against the "
                          "reference, the golden results and the examples' e1 RMS are exact to those bits"),
    ("-fno-fast-math", "IEEE arithmetic: the fault checks rely on isfinite(), which -ffinite-math-only "
                       "(part of -ffast-math) compiles away, and the float builds' compensated sums on "
                       "no reassociation"),
)


def prefix(controller_name, precision_name):
    return f"iwp_{controller_name}_{precision_name}"


def sim_files():
    """sim/<file>: the shipped C++ simulator sources, copied byte for byte."""
    return [(f"{SIM_DIR}/{name}", (resources.C_RUNTIME_DIR / name).read_text()) for name in resources.C_RUNTIME_FILES]


def hashed_sources(c_files):
    """The files the shared libraries are built from, in the order the sources hash reads them."""
    return sorted(name for name, _ in c_files if name.endswith((".c", ".h"))) + [f for f, _ in sim_files()]


def _targets(controllers):
    return [dict(prefix=prefix(c.name, p.name), short=f"{c.name}_{p.name}", dir=c.name, precision=p.name,
                 stem=f"{c.name}/{prefix(c.name, p.name)}")
            for c in controllers for p in c_printer.PRECISIONS]


def manifest(cfg, controllers, c_files):
    entries = {}
    for t in _targets(controllers):
        entries.setdefault(t["dir"], {})[t["precision"]] = {
            "header": f"{t['stem']}.h", "source": f"{t['stem']}.c", "static_library": f"build/lib{t['prefix']}.a",
            "cmake_target": f"iwp::{t['short']}", "example": examples.example_path(t["dir"], t["precision"])}
    return json.dumps({
        "config": {"path": resources.display_path(cfg.source), "sha256": cfg.content_hash, "file": CONFIG_COPY},
        "controllers": entries,
        "plant": {"header": f"{PLANT_STEM}.h", "source": f"{PLANT_STEM}.c", "cmake_target": "iwp::plant_f64"},
        "numerics_flags": [flag for flag, _ in NUMERICS_FLAGS],
        "hashed_sources": hashed_sources(c_files),
        "libraries": {p.name: {"shared": f"build/libiwp_{p.name}.so"} for p in c_printer.PRECISIONS},
    }, indent=2) + "\n"


def _defaults_text(param):
    if param.size == 1:
        return f"{param.default[0]:.9g}"
    if param.size <= 5:
        return ", ".join(f"{v:.6g}" for v in param.default)
    return f"{param.size} values"


def readme(cfg, controllers, example_texts):
    env = emit.environment()
    first = examples.example_path(*examples.README_EXAMPLE)
    reference = [dict(c=c, params=[dict(p=p, default=_defaults_text(p)) for p in c.params]) for c in controllers]
    return env.get_template("kit/README.md.j2").render(
        cfg=cfg, config_path=resources.display_path(cfg.source), targets=_targets(controllers),
        controllers=reference, flags=NUMERICS_FLAGS, status_bits=controllers_module.STATUS_BITS,
        fault_mask=controllers_module.FAULT_MASK, snippet=examples.snippet(example_texts[first]),
        snippet_example=first, state_doc=controllers_module.STATE_DOC)


def files(cfg, controllers, c_files):
    """(path, text) of everything in the kit but the controllers' and the plant's C (c_files)."""
    env = emit.environment()
    targets = _targets(controllers)
    example_files = examples.example_files(cfg, controllers)
    shared = {p.name: [t for t in targets if t["precision"] == p.name] for p in c_printer.PRECISIONS}
    common = dict(static=targets, hashed=hashed_sources(c_files), flags=NUMERICS_FLAGS)
    makefile = env.get_template("kit/Makefile.j2").render(
        **common, prefixes=[t["prefix"] for t in targets], plant_stem=PLANT_STEM,
        include_dirs=[*dict.fromkeys(t["dir"] for t in targets), "plant"],
        shared={prec: [t["stem"] for t in members] for prec, members in shared.items()})
    cmake = env.get_template("kit/CMakeLists.txt.j2").render(**common, shared=shared)
    numerics = env.get_template("kit/iwp_numerics.mk.j2").render(flags=NUMERICS_FLAGS)
    return [*sim_files(), *example_files, (CONFIG_COPY, config_text(cfg)),
            ("Makefile", makefile), ("CMakeLists.txt", cmake), ("iwp_numerics.mk", numerics),
            ("README.md", readme(cfg, controllers, dict(example_files))),
            ("manifest.json", manifest(cfg, controllers, c_files))]


def config_text(cfg):
    """The config file the kit was generated from, byte for byte (its sha256 is in the manifest)."""
    return Path(cfg.source).read_bytes().decode("utf-8")
