"""Every ctypes structure the binding passes to a kit's libraries: each controller's params,
state and output, built field by field from its spec; the layout table's row and the check of
those structures against it; the simulator's iwp_sim_options, iwp_sim_log and iwp_sim_summary.

The controllers' come from the specs, the simulator's three from codegen/sim_abi.py; all are
checked against the library's layout table at load, field by field.
"""
import ctypes

import numpy as np

from codegen import sim_abi

from .kit_files import LibraryError

PRECISIONS = {"f32": "float", "f64": "double"}

# the simulator's return codes (c_runtime/iwp_runtime.h)
RUN_BAD_OPTIONS = -1
RUN_BAD_PARAMS = -2

C_REAL = {"float": ctypes.c_float, "double": ctypes.c_double}
NP_REAL = {"float": np.float32, "double": np.float64}
_C_INT = {"uint32_t": ctypes.c_uint32, "int32_t": ctypes.c_int32, "uint8_t": ctypes.c_uint8}


def dims(spec):
    return {d["name"]: d["value"] for d in spec["dimensions"]}


def _ctype(field, real, params_struct=None):
    t = field["ctype"]
    base = real if t == "real" else params_struct if t == "params" else _C_INT[t]
    return base * field["count"] if field["dims"] else base


def structures(spec):
    """(Params, State, Output) ctypes structures of one spec, field by field in the spec's order."""
    real = C_REAL[spec["real"]]

    def make(suffix, fields, params=None):
        cls = type(f"{spec['prefix']}_{suffix}", (ctypes.Structure,),
                   {"_fields_": [(f["name"], _ctype(f, real, params)) for f in fields]})
        cls._iwp_spec = spec
        return cls

    params = make("params", spec["params"])
    return params, make("state", spec["state"], params), make("output", spec["output"])


class LayoutRow(ctypes.Structure):
    """iwp_layout_field of c_runtime/iwp_runtime.h."""
    _fields_ = [("structure", ctypes.c_char_p), ("field", ctypes.c_char_p), ("offset", ctypes.c_size_t),
                ("size", ctypes.c_size_t)]


def check_layout(path, spec, structs, rows):
    """LibraryError unless every (struct, field, offset, size) row of the library's layout table
    equals the ctypes structures' (field "" = sizeof the struct), with no field missing or extra."""
    _compare_layout(path, dict(zip(("params", "state", "output"), structs)), rows,
                    lambda struct: f"{spec['prefix']}_{struct}", "the spec", "spec")


def check_sim_layout(path, rows):
    """check_layout of the simulator's structs (codegen/sim_abi.py) against iwp_P_layout_sim's rows."""
    _compare_layout(path, SIM_STRUCTURES, rows, lambda struct: struct, "codegen/sim_abi.py", "sim_abi")


def _compare_layout(path, structs, rows, shown, ours, short):
    """structs: {the rows' structure name: ctypes structure}; shown(name): its C name; ours, short:
    where the ctypes structures come from, in the messages."""
    mine = {}
    for key, struct in structs.items():
        for name, _ in struct._fields_:
            descriptor = getattr(struct, name)
            mine[(key, name)] = (descriptor.offset, descriptor.size)
        mine[(key, "")] = (0, ctypes.sizeof(struct))
    theirs = {(r.structure.decode(), r.field.decode()): (r.offset, r.size) for r in rows}
    for key in sorted(set(mine) | set(theirs), key=lambda k: (k[0], k[1] == "", k[1])):
        what = shown(key[0]) + (f".{key[1]}" if key[1] else "")
        if key not in theirs or key not in mine:
            side = "the library" if key not in theirs else ours
            raise LibraryError(f"{path}: {what} is missing from {side}'s layout: {short} and library disagree: "
                               "run make generate")
        if mine[key] != theirs[key]:
            raise LibraryError(f"{path}: {what} is at offset {theirs[key][0]} with {theirs[key][1]} bytes in C, "
                               f"at offset {mine[key][0]} with {mine[key][1]} bytes in {ours}'s ctypes structure: "
                               f"{short} and library disagree: run make generate")


SIM_CTYPES = {"double": ctypes.c_double, "int": ctypes.c_int, "long": ctypes.c_long, "uint32_t": ctypes.c_uint32,
               "uint8_t": ctypes.c_uint8, "uint64_t": ctypes.c_uint64}


def _sim_ctype(ctype, count):
    base = ctype.removesuffix(" *")
    t = SIM_CTYPES[base] if base == ctype else ctypes.POINTER(SIM_CTYPES[base])
    return t * count if count > 1 else t


def _sim_structure(name, fields):
    return type(name, (ctypes.Structure,), {"_fields_": [(f, _sim_ctype(t, n)) for f, t, n in fields],
                                            "__doc__": f"{name} of c_runtime/iwp_runtime.h (codegen/sim_abi.py)."})


SIM_STRUCTURES = {name: _sim_structure(name, fields) for name, fields in sim_abi.SIM_STRUCTS}
SimOptions, SimLog, SimSummary = (SIM_STRUCTURES[n] for n in ("iwp_sim_options", "iwp_sim_log", "iwp_sim_summary"))
PD = ctypes.POINTER(ctypes.c_double)


OPTIONS_DTYPE = np.dtype(SimOptions)  # an array of iwp_sim_options, one per run of a batch


def struct_to_dict(struct):
    """A ctypes struct as {field: number or numpy array} (nested structs as dicts)."""
    out = {}
    for name, ctype in struct._fields_:
        value = getattr(struct, name)
        if isinstance(value, ctypes.Array):
            out[name] = np.array(value[:])
        elif isinstance(value, ctypes.Structure):
            out[name] = struct_to_dict(value)
        else:
            out[name] = value
    return out
