"""The Python API of a kit's simulation libraries libiwp_f32.so and libiwp_f64.so (ctypes + numpy):
what a user imports, gathered from the modules that implement it, one job each.

A kit is the folder `iwp generate --out DIR` writes (this checkout's is generated/, whose
libraries `make generate` builds into build/; another kit's are built by `make -C DIR sim` into
DIR/build/). Every path the binding reads comes from the kit's manifest.json.

    from simulation import binding
    lib = binding.load("f64")                        # checks precision, sources hash, layouts
    lib = binding.load("f64", kit="path/to/kit")     # the controllers generated for another rig
    params = lib.default_params("rac")               # ctypes struct, the generated defaults
    ctl = lib.controller("rac", params)              # one controller instance, initialised
    tau, status, out = ctl.step(q1, q2, t)
    opts = binding.sim_options_from_config("configs/paper.toml")
    log = lib.run("rac", opts, 10_000)               # one C call: dict of numpy arrays
    out = lib.batch_step_full("rac", X, A)           # one C call: one step per row of X (n, 6)
    out = lib.batch_step_measured("rac", M, A)       # estimator + law per row of M (n, 9)
    params = lib.params_from_config("rac", "configs/heavy-wheel.toml")

Nothing here is typed by hand and nothing needs SymPy or CasADi: the controllers, their status
bits and every struct come from the specs the kit's manifest.json lists
(<kit>/<c>/iwp_<c>_<p>.spec.json, written by codegen/spec.py). At load the binding checks
that the library is of the precision asked for, that it was built from the kit's current sources
(sha256 of manifest.json's "hashed_sources", as the kit's Makefile and CMakeLists compute it),
that every field of every struct lies at the offset and has the size the library's layout table
(<kit>/sim/iwp_layout_<p>.c) reports, and that its default parameters are the spec's.

Where each part lives: kit_files.py (manifest, sources hash, specs, config), structs.py (the
ctypes structures and the layout check), sim_options.py (a run's options and their checks),
params.py (parameter checks in words, values from a config), controller.py (one controller's
bound functions, Controller), library.py (load, Library), run_calls.py and batch_calls.py
(Library's runs and batches). This module is what users, docs/extending.md, the tests and the
studies (experiment, batch, sweep) import, so it re-exports those modules' public names.
"""
from . import kit_files
from .controller import Controller
from .kit_files import (REPO_KIT, REPO_ROOT, LibraryError, kit_folder, read_manifest, read_specs, rebuild_advice,
                        sources_hash)
from .library import Library, load
from .params import config_value, param_problems
from .sim_options import OPTION_KEYS, make_sim_options, sim_options_array, sim_options_from_config, steps_from_config
from .structs import (OPTIONS_DTYPE, PRECISIONS, RUN_BAD_OPTIONS, RUN_BAD_PARAMS, SimLog, SimOptions, SimSummary,
                      check_layout, struct_to_dict, structures)

__all__ = ["Controller", "REPO_KIT", "REPO_ROOT", "LibraryError", "kit_folder", "read_manifest", "read_specs",
           "rebuild_advice", "sources_hash",
           "Library", "load", "config_value", "param_problems", "OPTION_KEYS", "make_sim_options",
           "sim_options_array", "sim_options_from_config", "steps_from_config", "OPTIONS_DTYPE", "PRECISIONS",
           "RUN_BAD_OPTIONS", "RUN_BAD_PARAMS", "SimLog", "SimOptions", "SimSummary", "check_layout",
           "struct_to_dict", "structures"]


def __getattr__(name):
    """CONTROLLERS, STATUS_* and FAULT_* of this checkout's specs (read on first use; an installed
    package has none: LibraryError, a kit's are lib.controllers and lib.spec(c))."""
    if name != "CONTROLLERS" and not name.startswith(("STATUS_", "FAULT_")):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    specs = kit_files.repo_specs()
    if name == "CONTROLLERS":
        return tuple(specs)
    first = next(iter(specs.values()))
    bits = {b["name"]: b["value"] for b in first["status_bits"]}
    if name in bits:
        return bits[name]
    if name == "FAULT_MASK":
        return first["fault_mask"]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
