"""The fault contract of one generated controller, as the fuzz target checks it.

Read from the generated files, never typed here. The header gives the status bits (every
`#define <PREFIX>_STATUS_*` and `_FAULT_*`, and FAULT_MASK), the parameter and state struct
layouts (its typedefs, array sizes through its #defines) and the step API (whether a step takes the
params or uses the copy init stored in the state; whether there is a _set_params). The spec beside
it (<c>/iwp_<c>_<p>.spec.json, read typed through codegen/spec_schema.py, which refuses a
spec_version it does not know) is required: its status bits and its params and state fields must
equal the header's; its fault_contract names the state fields a fault may move (a counter that
rises by one on a fault of _step or _step_reference, stopping at its maximum) and those a
successful _set_params may change; a kit generated with a projection (configs/projection.toml)
has an adaptive.projection naming the box: the params fields of its lower and upper ends, and the
target then checks the estimates against it. No reading beyond the params' max_angle (where the
params have one), else beyond 2 pi / eps of the precision (where one ulp is a whole revolution,
so the reading carries no angle at all), may become the estimator's reference.

`write_target_header` renders the C glue (fuzz_target.h) the harness fuzz_controller.c includes.
"""
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run as a script: the checkout's codegen
from codegen import spec_schema  # noqa: E402

MOVE_RULES = ("never", "plus1_on_measurement_fault", "plus1_on_fault")
MEASUREMENT_FAULTS = ("FAULT_NONFINITE_INPUT", "FAULT_ENCODER_JUMP")
REQUIRED_BITS = ("STATUS_SATURATED", "FAULT_NOT_INITIALISED", "FAULT_BAD_PARAMS") + MEASUREMENT_FAULTS
# 2 pi / EPSILON is the angle whose rounding is a whole revolution
EPSILON = {"f32": 2.0 ** -23, "f64": 2.0 ** -52}


class ContractError(ValueError):
    """The generated header (or spec) is not what the fuzz target can check."""


@dataclass(frozen=True)
class Field:
    name: str
    ctype: str
    count: int


@dataclass(frozen=True)
class Contract:
    controller: str
    precision: str
    prefix: str
    header: Path
    bits: tuple            # ((name without prefix, value), ...), in header order
    fault_mask: int
    params: tuple          # Field, in struct order
    state: tuple           # Field, in struct order
    moves: dict            # state field -> rule (MOVE_RULES)
    max_abs_angle: float
    source: str            # the spec path: where moves and set_params_moves came from
    step_takes_params: bool  # the step API of main before the spec: step(s, p, ...)
    has_set_params: bool
    set_params_moves: tuple  # the spec's fault_contract.set_params_moves
    projection: "Projection | None" = None  # the spec's adaptive.projection (a kit generated with one)
    has_step_counts: bool = False  # the header has _step_counts (raw counters and a tick)
    channels: tuple = ("pendulum", "wheel")  # the plant's encoder channels (the spec's), in order

    @property
    def real(self):
        return "float" if self.precision == "f32" else "double"

    @property
    def param_scalars(self):
        return sum(f.count for f in self.params)

    def param_index(self, name):
        """(field index, size) of a parameter field, for the corpus encoder."""
        for i, f in enumerate(f for f in self.params if f.ctype == self.real):  # the C table's order
            if f.name == name:
                return i, f.count
        raise KeyError(name)


@dataclass(frozen=True)
class Projection:
    """The box the estimates (the header's _adaptive accessor) must stay in: each end a params
    field, indexed by the estimate's index or one scalar, possibly negated."""
    lower: tuple           # (param, indexed, negate)
    upper: tuple
    count: int             # NUM_ADAPTIVE

    def c_end(self, end):
        param, indexed, negate = end
        return f"({'-' if negate else ''}(p)->{param}{'[i]' if indexed else ''})"


def _projection(spec_path, spec, params):
    """The projection of the spec's adaptive entry, or None (no adaptation, or generated without)."""
    adaptive = spec.adaptive
    if adaptive is None or adaptive.projection is None:
        return None
    fields = {f.name: f for f in params}
    ends = []
    for which in ("lower", "upper"):
        end = getattr(adaptive.projection, which)
        if end.param not in fields or (fields[end.param].count != (adaptive.count if end.indexed else 1)):
            raise ContractError(f"{spec_path}: adaptive.projection.{which} = {spec_schema.to_dict(end)!r}: no such "
                                f"params field of {'NUM_ADAPTIVE elements' if end.indexed else 'one element'} "
                                f"(params: {sorted(fields)})")
        ends.append((end.param, end.indexed, end.negate))
    if adaptive.projection.status_bit != "STATUS_PROJECTED":
        raise ContractError(f"{spec_path}: adaptive.projection.status_bit is {adaptive.projection.status_bit!r}, "
                            "expected STATUS_PROJECTED")
    return Projection(ends[0], ends[1], adaptive.count)


def _struct(text, type_name):
    match = re.search(r"typedef struct \{([^{}]*)\}\s*" + re.escape(type_name) + r"\s*;", text, re.S)
    if not match:
        raise ContractError(f"no struct {type_name} in the header")
    body = re.sub(r"/\*.*?\*/", "", match.group(1), flags=re.S)
    defines = {m.group(1): int(m.group(2)) for m in re.finditer(r"#define (\w+) (\d+)u?\b", text)}
    fields = []
    for line in body.splitlines():
        line = line.strip()
        if not line:
            continue
        m = re.fullmatch(r"((?:unsigned\s+)?\w+)\s+(\w+)(?:\[([\w\s*]+)\])?\s*;", line)
        if not m:
            raise ContractError(f"{type_name}: cannot read the field line {line!r}")
        count = 1
        for factor in (m.group(3) or "1").split("*"):  # N, A, or A * B of #defined sizes
            factor = factor.strip()
            if not factor.isdigit() and factor not in defines:
                raise ContractError(f"{type_name}.{m.group(2)}: array size {factor} is not #defined in the header")
            count *= int(factor) if factor.isdigit() else defines[factor]
        fields.append(Field(m.group(2), m.group(1), count))
    return tuple(fields)


def _bits(text, upper):
    bits = tuple((m.group(1), int(m.group(2))) for m in
                 re.finditer(rf"#define {upper}_((?:STATUS|FAULT)_\w+?) (\d+)u", text) if m.group(1) != "FAULT_MASK")
    mask = re.search(rf"#define {upper}_FAULT_MASK (\d+)u", text)
    if not mask:
        raise ContractError(f"no {upper}_FAULT_MASK in the header")
    names = {n for n, _ in bits}
    missing = [b for b in REQUIRED_BITS if b not in names]
    if missing:
        raise ContractError(f"the header declares no {', '.join(missing)}")
    return bits, int(mask.group(1))


def _read_spec(spec_path):
    try:
        return spec_schema.load(spec_path)
    except FileNotFoundError:
        raise ContractError(f"{spec_path} is missing: the fault contract is the spec's (regenerate the kit "
                            "with iwp generate)") from None
    except spec_schema.SpecError as e:
        raise ContractError(str(e)) from None


def _check_against_header(spec_path, spec, bits, params, state):
    """The spec's status bits and its params and state fields (name, count) are the header's."""
    theirs = sorted((b.name, b.value) for b in spec.status_bits)
    if theirs != sorted(bits):
        raise ContractError(f"{spec_path}: status bits {theirs} differ from the header's {sorted(bits)}")
    for what, declared, parsed in (("params", spec.params, params), ("state", spec.state, state)):
        if [(f.name, f.count) for f in declared] != [(f.name, f.count) for f in parsed]:
            raise ContractError(f"{spec_path}: {what} fields {[(f.name, f.count) for f in declared]} differ from "
                                f"the header's {[(f.name, f.count) for f in parsed]}")


def header_path(generated, controller, precision):
    """The kit's header of one build: the manifest's (its plant's C prefix), else <controller>/
    iwp_<controller>_<precision>.h (a folder copied without its manifest)."""
    manifest = Path(generated) / "manifest.json"
    if manifest.is_file():
        builds = json.loads(manifest.read_text())["controllers"]
        if controller in builds and precision in builds[controller]:
            return Path(generated) / builds[controller][precision]["header"]
    return Path(generated) / controller / f"{spec_schema.symbol_prefix(controller, precision)}.h"


def load(generated, controller, precision):
    """The contract of generated/<controller>/<prefix><controller>_<precision>.h and its .spec.json."""
    header = header_path(generated, controller, precision)
    prefix = header.stem
    text = header.read_text()
    bits, mask = _bits(text, prefix.upper())
    params = _struct(text, f"{prefix}_params")
    state = _struct(text, f"{prefix}_state")
    if "saturation" not in {f.name for f in params}:
        raise ContractError(f"{header}: the params have no saturation field")
    for name in ("initialised", "q_prev", "primed"):
        if name not in {f.name for f in state}:
            raise ContractError(f"{header}: the state has no {name} field")
    spec_path = header.with_suffix(".spec.json")
    spec = _read_spec(spec_path)
    _check_against_header(spec_path, spec, bits, params, state)
    moves = {m.field: "plus1_on_fault" for m in spec.fault_contract.moves}
    state_names = {f.name for f in state}
    for name in (*moves, *spec.fault_contract.set_params_moves):
        if name not in state_names:
            raise ContractError(f"{spec_path}: fault_contract names {name!r}, no state field "
                                f"(state fields: {sorted(state_names)})")
    projection = _projection(spec_path, spec, params)
    if "STATUS_PROJECTED" in {n for n, _ in bits} and projection is None:
        raise ContractError(f"{header}: STATUS_PROJECTED is declared but {spec_path.name} has no adaptive.projection")
    max_abs_angle = 2 * 3.141592653589793 / EPSILON[precision]
    takes_params = re.search(rf"\b{prefix}_step\(\s*{prefix}_state \*s,\s*const {prefix}_params \*p", text)
    has_set_params = re.search(rf"\b{prefix}_set_params\(", text) is not None
    has_step_counts = re.search(rf"\b{prefix}_step_counts\(\s*{prefix}_state \*s,\s*int32_t \w+,\s*int32_t \w+,"
                                rf"\s*uint32_t \w+,\s*{prefix}_output \*out\)", text) is not None
    return Contract(controller, precision, prefix, header, bits, mask, params, state, moves,
                    max_abs_angle, str(spec_path), takes_params is not None, has_set_params,
                    tuple(spec.fault_contract.set_params_moves), projection, has_step_counts, spec.channels)


def _projection_glue(contract):
    """FZ_HAS_PROJECTION and, with a projection, the box ends of estimate i from the params p."""
    box = contract.projection
    if box is None:
        return ["#define FZ_HAS_PROJECTION 0"]
    upper = contract.prefix.upper()
    return ["#define FZ_HAS_PROJECTION 1",
            f"#define FZ_PROJECTED {upper}_STATUS_PROJECTED",
            f"#define FZ_NUM_ADAPTIVE {box.count}u",
            "#define FZ_ADAPTIVE(s, estimate) FZ(adaptive)(s, estimate)",
            f"#define FZ_BOX_LOW(p, i) {box.c_end(box.lower)}",
            f"#define FZ_BOX_HIGH(p, i) {box.c_end(box.upper)}"]


def target_header(contract):
    """The C glue for fuzz_controller.c: names, bits, layouts and the move rules of one build."""
    p, upper, real = contract.prefix, contract.prefix.upper(), contract.real
    declared = 0
    for _, value in contract.bits:
        declared |= value
    meas = " | ".join(f"{upper}_{b}" for b in MEASUREMENT_FAULTS)
    suffix = "f" if real == "float" else ""
    lines = [
        f"/* Written by c_runtime/fuzz/contract.py from {contract.header.name}; contract source: "
        f"{Path(contract.source).name}. */",
        f'#include "{p}.h"',
        "#include <float.h>",
        "#include <stddef.h>",
        f"#define FZ(name) {p}_##name",
        f'#define FZ_NAME "{p}"',
        f"typedef {real} fz_real;",
        f"#define FZ_IS_FLOAT {1 if real == 'float' else 0}",
        f"#define FZ_REAL_MAX {'FLT_MAX' if real == 'float' else 'DBL_MAX'}",
        f"#define FZ_REAL_TRUE_MIN {'FLT_TRUE_MIN' if real == 'float' else 'DBL_TRUE_MIN'}",
        f"#define FZ_REAL_MIN {'FLT_MIN' if real == 'float' else 'DBL_MIN'}",
        f"#define FZ_HUGE ((fz_real)1e{30 if real == 'float' else 300})",
        f"#define FZ_DECLARED_BITS {declared}u",
        f"#define FZ_FAULT_MASK {upper}_FAULT_MASK",
        f"#define FZ_SATURATED {upper}_STATUS_SATURATED",
        f"#define FZ_NOT_INITIALISED {upper}_FAULT_NOT_INITIALISED",
        f"#define FZ_BAD_PARAMS {upper}_FAULT_BAD_PARAMS",
        f"#define FZ_MEASUREMENT_FAULTS ({meas})",
        f"#define FZ_MAX_ABS_ANGLE ((fz_real){contract.max_abs_angle!r}{suffix})",
        f"#define FZ_HAS_MAX_ANGLE {1 if any(f.name == 'max_angle' for f in contract.params) else 0}",
        f"#define FZ_HAS_SET_PARAMS {1 if contract.has_set_params else 0}",
        f"#define FZ_HAS_STEP_COUNTS {1 if contract.has_step_counts else 0}",
        # the largest valid speed of encoder i (0 the passive coordinate's), by the plant's channel names
        "#define FZ_MAX_SPEED(p, i) ((i) == 0 ? (p)->max_" + contract.channels[0] + "_speed : (p)->max_"
        + contract.channels[1] + "_speed)",
        *(["#define FZ_STEP_COUNTS(s, p, pendulum, wheel, tick, out) ((void)(p), FZ(step_counts)(s, pendulum, wheel, "
           "tick, out))"] if contract.has_step_counts else []),
        *(["#define FZ_STEP(s, p, q1, q2, t, out) FZ(step)(s, p, q1, q2, t, out)",
           "#define FZ_STEP_REFERENCE(s, p, q1, q2, ref, out) FZ(step_reference)(s, p, q1, q2, ref, out)",
           "#define FZ_STEP_FULL(s, p, x, out) FZ(step_full)(s, p, x, out)"] if contract.step_takes_params else
          ["/* the steps use the params init copied into the state */",
           "#define FZ_STEP(s, p, q1, q2, t, out) ((void)(p), FZ(step)(s, q1, q2, t, out))",
           "#define FZ_STEP_REFERENCE(s, p, q1, q2, ref, out) ((void)(p), FZ(step_reference)(s, q1, q2, ref, out))",
           "#define FZ_STEP_FULL(s, p, x, out) ((void)(p), FZ(step_full)(s, x, out))"]),
        *_projection_glue(contract),
        "enum { FZ_MOVE_NEVER = 0, FZ_MOVE_PLUS1_ON_MEASUREMENT_FAULT = 1, FZ_MOVE_PLUS1_ON_FAULT = 2 };",
        "typedef struct { const char *name; size_t offset; size_t size; size_t count; int real; int move; "
        "int set_params_moves; } fz_field;",
        f"typedef {p}_params fz_params;",
        f"typedef {p}_state fz_state;",
        f"typedef {p}_output fz_output;",
        "static const fz_field fz_param_fields[] = {",
    ]
    for f in contract.params:
        if f.ctype != real:
            continue  # the edits change real fields only
        lines.append(f'  {{"{f.name}", offsetof(fz_params, {f.name}), sizeof(((fz_params *)0)->{f.name}), '
                     f"{f.count}, 1, FZ_MOVE_NEVER, 0}},")
    lines += ["};", "static const fz_field fz_state_fields[] = {"]
    rules = {"never": "FZ_MOVE_NEVER", "plus1_on_measurement_fault": "FZ_MOVE_PLUS1_ON_MEASUREMENT_FAULT",
             "plus1_on_fault": "FZ_MOVE_PLUS1_ON_FAULT"}
    for f in contract.state:
        rule = rules[contract.moves.get(f.name, "never")]
        is_real = 1 if f.ctype == real else 0
        lines.append(f'  {{"{f.name}", offsetof(fz_state, {f.name}), sizeof(((fz_state *)0)->{f.name}), '
                     f"{f.count}, {is_real}, {rule}, {1 if f.name in contract.set_params_moves else 0}}},")
    lines += ["};",
              "#define FZ_N_PARAM_FIELDS (sizeof fz_param_fields / sizeof fz_param_fields[0])",
              "#define FZ_N_STATE_FIELDS (sizeof fz_state_fields / sizeof fz_state_fields[0])", ""]
    return "\n".join(lines)


def write_target_header(contract, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = target_header(contract)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    return path
