"""The spec's types: frozen dataclasses of one controller's spec, its version, and its loading.

Pure (json and dataclasses only: no SymPy, no CasADi), so the spec writer (codegen/spec.py), the
templates (codegen/render.py), the binding (simulation/), the fuzz contract and the kit all read
one typed description. A field's name is its JSON key and the fields' order is the JSON's, so
`to_dict(from_dict(d)) == d` key for key and `spec.to_json` writes the committed bytes.

`load(path)` refuses a file whose `spec_version` is not one this module reads, naming the file,
the version found and the versions supported; any other mismatch (a missing or unknown key, a
wrong type) names the file and the key's path. The classes also answer `spec["key"]` (read only)
so that code written against the JSON dicts keeps working while it moves to attributes.
"""
import dataclasses
import functools
import json
import types
import typing
from dataclasses import dataclass
from pathlib import Path

SPEC_VERSION = 3  # 3: the spec alone renders the C (kernel sources, storage reuse, vector maps, banner notes)
SUPPORTED_VERSIONS = (SPEC_VERSION,)
PARAMS_ARGUMENT = "p"  # the kernel input that is the parameter struct (a Kernel's inputs name it)


IWP_C_PREFIX = "iwp_"  # the paper's plant's; another plant's is its PlantModel's c_prefix


def symbol_prefix(controller, precision, c_prefix=IWP_C_PREFIX):
    """The prefix of every C symbol, file and macro (upper case) of one controller build: the
    plant's C prefix, the controller, the precision."""
    return f"{c_prefix}{controller}_{precision}"


class SpecError(ValueError):
    """A spec file (or dict) that is not a spec of a version this module reads."""


class _Record:
    """Read-only mapping access to a spec record, for code that still reads the JSON's dicts."""

    def __getitem__(self, key):
        if key not in self._keys():
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key, default=None):
        return getattr(self, key) if key in self._keys() else default

    def __contains__(self, key):
        return key in self._keys()

    @classmethod
    def _keys(cls):
        return {f.name for f in dataclasses.fields(cls)}


@dataclass(frozen=True)
class ConfigRef(_Record):
    path: str
    sha256: str
    regenerate: str  # the command line that regenerates the kit from anywhere (the banners say it)


@dataclass(frozen=True)
class CodeKey(_Record):
    key: str
    value: bool | int | float | str
    fixes: str


@dataclass(frozen=True)
class Dimension(_Record):
    name: str
    value: int
    doc: str


@dataclass(frozen=True)
class Interval(_Record):
    lower: float | None          # None: -inf
    lower_inclusive: bool
    upper: float | None          # None: +inf
    upper_inclusive: bool
    why: str

    def text(self):
        """[0, +inf) style text."""
        lo = "-inf" if self.lower is None else f"{self.lower:g}"
        hi = "+inf" if self.upper is None else f"{self.upper:g}"
        return f"{'[' if self.lower_inclusive else '('}{lo}, {hi}{']' if self.upper_inclusive else ')'}"


@dataclass(frozen=True)
class Param(_Record):
    name: str
    ctype: str                   # "real" (the build's float or double) or a C integer type
    dims: tuple[str, ...]        # dimension macros; () for a scalar
    count: int
    unit: str
    default: tuple[float | int, ...]
    interval: Interval
    config_key: str | None       # the config key the value comes from (None: code constant)
    doc: str


@dataclass(frozen=True)
class Constraint(_Record):
    expr: str
    why: str
    index_over: str | None       # the array an expression on field[i] ranges over
    dims: tuple[str, ...]
    c: str                       # the check in C, on the params pointer


@dataclass(frozen=True)
class Field(_Record):
    name: str
    ctype: str
    dims: tuple[str, ...]
    count: int
    doc: str


@dataclass(frozen=True)
class StateField(Field):
    from_params: bool            # _init and _set_params derive it from the parameters


@dataclass(frozen=True)
class StatusBit(_Record):
    name: str
    value: int
    doc: str


@dataclass(frozen=True)
class Bound(_Record):
    param: str
    indexed: bool
    negate: bool


@dataclass(frozen=True)
class Projection(_Record):
    config_key: str
    lower: Bound
    upper: Bound
    status_bit: str
    doc: str


@dataclass(frozen=True)
class Initial(_Record):
    param: str | None
    value: float | None


@dataclass(frozen=True)
class Adaptive(_Record):
    name: str
    doc: str
    dim: str
    count: int
    initial: Initial
    discretisation: str
    compensated: bool
    compensation_note: str
    hold_param: str | None
    projection: Projection | None


@dataclass(frozen=True)
class Argument(_Record):
    name: str
    kind: str                    # "params" (the struct pointer) or "scalar"


@dataclass(frozen=True)
class ArrayArgument(Argument):   # kind "array"
    dim: str
    count: int


@dataclass(frozen=True)
class Kernel(_Record):
    name: str
    equations: str
    doc: str
    inputs: tuple[Argument | ArrayArgument, ...]
    outputs: tuple[Argument | ArrayArgument, ...]
    returns: str | None          # the single scalar output a kernel returns
    inline: bool
    source: str                  # the printed C function (codegen/backend.py kernel_source)


@dataclass(frozen=True)
class KernelCall(_Record):
    kernel: str
    args: tuple[str, ...]
    results: tuple[str, ...]


@dataclass(frozen=True)
class MapCall(_Record):
    map: str
    arg: str
    result: str
    dim: str


@dataclass(frozen=True)
class Local(_Record):
    name: str
    dim: str


@dataclass(frozen=True)
class StepPlan(_Record):
    calls: tuple[KernelCall | MapCall, ...]
    locals: tuple[Local, ...]


@dataclass(frozen=True)
class Move(_Record):
    field: str
    when: str
    why: str


@dataclass(frozen=True)
class Recovery(_Record):
    bit: str   # a fault bit's name
    next: str  # what it does to the following periods, with the bound after which good readings count


@dataclass(frozen=True)
class FaultContract(_Record):
    on_fault: str
    moves: tuple[Move, ...]
    commit: str
    reference: str
    reprime: str
    recovery: tuple[Recovery, ...]
    counts: str
    contexts: str
    params: str
    set_params_moves: tuple[str, ...]
    count_meaning: tuple[str, ...]  # the parameters whose change in _set_params re-primes the counts


@dataclass(frozen=True)
class Math(_Record):
    library: str                 # "portable" or "libm" (config codegen.math)
    portable: tuple[str, ...]    # the portable functions the C emits
    trig_range: float | None
    phase_error: dict[str, float]


@dataclass(frozen=True)
class ParamFactor(_Record):
    param: str


@dataclass(frozen=True)
class ValueFactor(_Record):
    value: float


@dataclass(frozen=True)
class ReferenceNco(_Record):
    phase_bits: int
    factors: tuple[ParamFactor | ValueFactor, ...]
    increment: int
    increment_signed: int
    frequency: float
    realised_frequency: float
    frequency_error: float
    quantisation_bound: float
    drift_per_day: float


@dataclass(frozen=True)
class Reuse(_Record):
    name: str                    # the kernel input whose storage the output takes
    storage: str                 # that input's own array


@dataclass(frozen=True)
class Spec(_Record):
    spec_version: int
    controller: str
    precision: str
    real: str
    prefix: str
    macro_prefix: str
    title: str
    equations: str
    config: ConfigRef
    code_keys: tuple[CodeKey, ...]
    dimensions: tuple[Dimension, ...]
    params: tuple[Param, ...]
    constraints: tuple[Constraint, ...]
    state: tuple[StateField, ...]
    output: tuple[Field, ...]
    status_bits: tuple[StatusBit, ...]
    fault_mask: int
    adaptive: Adaptive | None
    kernels: tuple[Kernel, ...]
    portable_math: tuple[str, ...]
    step_plan: StepPlan
    fault_contract: FaultContract
    math: Math
    reference_nco: ReferenceNco
    notes: tuple[str, ...]
    storage_reuse: dict[str, Reuse]   # output array -> the input whose storage it takes
    vector_maps: tuple[str, ...]      # the step plan's maps run as vector loops
    banner_notes: tuple[str, ...]     # lines of the C files' banners (violated conditions, discretisation)

    @property
    def channels(self):
        """The plant's encoder channels in order (the passive coordinate's first), read off the
        <channel>_counts_per_rev parameters: what the measurement chain's template loops over."""
        return tuple(p.name.removesuffix("_counts_per_rev") for p in self.params if p.name.endswith("_counts_per_rev"))

    def dimension_values(self):
        return {d.name: d.value for d in self.dimensions}

    def param(self, name):
        return next(p for p in self.params if p.name == name)

    def to_json(self):
        """The spec's file text: deterministic (field order, repr floats, one trailing newline)."""
        return json.dumps(to_dict(self), indent=1, allow_nan=False) + "\n"


_SCALARS = {int: (int,), float: (float, int), str: (str,), bool: (bool,), type(None): (type(None),)}


def _alternatives(tp):
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return typing.get_args(tp)
    return (tp,)


@functools.lru_cache(maxsize=None)
def _record(cls):
    """(field names, {name: type}) of a spec dataclass: get_type_hints each time was a tenth of a
    warm `iwp generate`."""
    return frozenset(f.name for f in dataclasses.fields(cls)), typing.get_type_hints(cls)


def _convert(tp, value, where):
    """value (JSON data) as type tp, or SpecError naming where (the key's path)."""
    options = _alternatives(tp)
    records = [t for t in options if dataclasses.is_dataclass(t)]
    if isinstance(value, dict) and records:
        keys = set(value)
        match = [t for t in records if keys == _record(t)[0]]
        if not match:
            expected = " or ".join(str(sorted(f.name for f in dataclasses.fields(t))) for t in records)
            raise SpecError(f"{where}: keys {sorted(keys)}, expected {expected}")
        cls = match[0]
        hints = _record(cls)[1]
        return cls(**{f.name: _convert(hints[f.name], value[f.name], f"{where}.{f.name}")
                      for f in dataclasses.fields(cls)})
    for t in options:
        origin = typing.get_origin(t)
        if origin is tuple and isinstance(value, list):
            item = typing.get_args(t)[0]
            return tuple(_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value))
        if origin is dict and isinstance(value, dict):
            item = typing.get_args(t)[1]
            return {k: _convert(item, v, f"{where}.{k}") for k, v in value.items()}
        if t in _SCALARS and isinstance(value, _SCALARS[t]) and not (t is not bool and isinstance(value, bool)):
            return value
    names = " or ".join(getattr(t, "__name__", str(t)) for t in options)
    raise SpecError(f"{where}: {value!r} is not {names}")


def from_dict(data, source="spec"):
    """The typed Spec of spec data (a dict as json.loads gives it); source names it in errors."""
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a spec is a JSON object, not {type(data).__name__}")
    version = data.get("spec_version")
    if version not in SUPPORTED_VERSIONS:
        raise SpecError(f"{source}: spec_version {version!r}, this iwp-codegen reads spec_version "
                        f"{', '.join(map(str, SUPPORTED_VERSIONS))}: regenerate the kit with iwp generate")
    try:
        return _convert(Spec, data, source)
    except SpecError as e:
        raise SpecError(f"{e} (spec_version {version})") from None


def coerce(spec, source="spec"):
    """A Spec as it is, or a spec dict checked into one."""
    return spec if isinstance(spec, Spec) else from_dict(spec, source)


def loads(text, source="spec"):
    """The typed Spec of a spec file's text; source names it in errors."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise SpecError(f"{source}: not JSON ({e})") from None
    return from_dict(data, str(source))


def load(path):
    """The typed Spec of a .spec.json file; SpecError naming the file for anything else."""
    return loads(Path(path).read_text(), path)


def argument_kind(name, count, dims):
    """How a kernel argument of `count` entries is passed, decided once for the spec and the C
    signature (codegen/backend.py): PARAMS_ARGUMENT is the params struct ("params"), a name with a
    dimension macro (dims) an array ("array"), any other a scalar ("scalar", one entry)."""
    if name == PARAMS_ARGUMENT:
        return "params"
    if name in dims:
        return "array"
    if count != 1:
        raise SpecError(f"kernel argument {name} has {count} entries but no dimension")
    return "scalar"


def returned_output(outputs, dims):
    """The name of a kernel's output the C function returns (a single scalar output), else None;
    outputs: (name, count) pairs."""
    if len(outputs) == 1 and argument_kind(*outputs[0], dims) == "scalar":
        return outputs[0][0]
    return None


def to_dict(value):
    """JSON data of a spec (or any part of one), in field order."""
    if dataclasses.is_dataclass(value):
        return {f.name: to_dict(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [to_dict(v) for v in value]
    if isinstance(value, dict):
        return {k: to_dict(v) for k, v in value.items()}
    return value
