"""Experiment configuration: TOML files -> validated, frozen dataclasses.

A config file (configs/paper.toml is the paper's experiment of section 6) names a plant, the
reference trajectory (69), the initial state, the sampling, the gains of every controller and
the measurement chain. ``load_config`` checks every key and value and reports *all* problems it
finds in one ``ConfigError``, one line each, in the form

    configs/x.toml: gains.kp: expected a positive number, got -1.0

The plant is given in exactly one of four ways: a named set from configs/plants.toml (which
stores theta only), theta, phi, or the physical parameters of Table 1. The conversions between
them are the ones lambdified in ``derive.parameters``; nothing here re-types an equation.
"""
from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from derive import parameters

from . import resources

__all__ = [
    "ConfigError", "Config", "Meta", "Plant", "Trajectory", "Initial", "Timing", "Gains",
    "ModelBased", "RAC", "NNC", "Actuator", "Measurement",
    "load_config", "load_config_text", "plant_sets", "PLANTS_FILE", "DEFAULT_GRAVITY",
]

PLANTS_FILE = resources.PLANTS_FILE  # the shipped plant sets, in a checkout or a wheel
DEFAULT_GRAVITY = 9.81
DURATION_TOLERANCE = 1e-9  # relative tolerance of "duration is an integer number of periods"


class ConfigError(ValueError):
    """A configuration (or plant parameter set) that cannot be used.

    ``problems`` holds one line per problem; ``str(err)`` is those lines joined by newlines.
    """

    def __init__(self, problems, source=None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = tuple(problems)
        self.source = source
        super().__init__("\n".join(self.problems))


# ---------------------------------------------------------------------------------------------
# Problem collection and value checking
# ---------------------------------------------------------------------------------------------

class _Bad:
    """Marker for a value that is missing or failed its type check (already reported)."""

    def __repr__(self):
        return "<bad>"


BAD = _Bad()


def _describe(value) -> str:
    """How a found value is shown in a message."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        n = len(value)
        return f"a list of {n} item{'s' if n != 1 else ''} {value!r}"
    if isinstance(value, (int, float)):
        return repr(value)
    return f"a {type(value).__name__} {value!r}"


def _fmt(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


class _Problems:
    def __init__(self, source: str):
        self.source = source
        self.items: list[str] = []

    def add(self, key: str, expected: str, found: str):
        prefix = f"{self.source}: {key}: " if key else f"{self.source}: "
        self.items.append(f"{prefix}expected {expected}, got {found}")

    def raise_if_any(self):
        if self.items:
            raise ConfigError(self.items, self.source)


# A check is (description, predicate); the description completes "expected ...".
Check = tuple[str, Callable[[Any], bool]]
ANY: Check = ("a finite number", lambda x: True)
POSITIVE: Check = ("a positive number", lambda x: x > 0)
NONNEGATIVE: Check = ("a non-negative number", lambda x: x >= 0)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(raw, key, problems, check: Check = ANY):
    expected, ok = check
    if not _is_number(raw):
        problems.add(key, expected, _describe(raw))
        return BAD
    x = float(raw)
    if not math.isfinite(x):
        problems.add(key, expected if check is ANY else f"{expected} (finite)", _describe(raw))
        return BAD
    if not ok(x):
        problems.add(key, expected, _describe(raw))
        return BAD
    return x


def _integer(raw, key, problems, check: Check):
    expected, ok = check
    if not isinstance(raw, int) or isinstance(raw, bool):
        problems.add(key, expected, _describe(raw))
        return BAD
    if not ok(raw):
        problems.add(key, expected, _describe(raw))
        return BAD
    return raw


def _vector(raw, key, problems, n: int, checks, what="entry", expected_list=None):
    """A list of n numbers; checks is one Check or a sequence of n of them; what names an
    entry (a string, numbered from 1, or a function of the 0-based index)."""
    if isinstance(checks, tuple) and len(checks) == 2 and callable(checks[1]):
        checks = [checks] * n
    expected_list = expected_list or f"a list of {n} numbers"
    if not isinstance(raw, list) or len(raw) != n:
        problems.add(key, expected_list, _describe(raw))
        return BAD
    out, ok_all = [], True
    for i, (item, (expected, ok)) in enumerate(zip(raw, checks)):
        label = what(i) if callable(what) else f"{what} {i + 1}"
        if not _is_number(item) or not math.isfinite(float(item)) or not ok(float(item)):
            problems.add(key, f"{label} to be {expected}", f"{label} = {_describe(item)}")
            ok_all = False
        else:
            out.append(float(item))
    return tuple(out) if ok_all else BAD


class _Table:
    """One TOML table: reports unknown and missing keys, hands out checked values."""

    def __init__(self, data, prefix: str, problems: _Problems, required, optional=()):
        self.data = data if isinstance(data, dict) else {}
        self.prefix = prefix
        self.problems = problems
        allowed = list(required) + list(optional)
        for key in self.data:
            if key not in allowed:
                problems.add(self.key(key), f"one of the keys {', '.join(allowed)} of [{prefix}]",
                             "an unknown key")
        self.required = set(required)

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def raw(self, name: str, expected: str, default=BAD):
        if name in self.data:
            return self.data[name]
        if name in self.required:
            self.problems.add(self.key(name), expected, "nothing (missing key)")
        return default

    def number(self, name, check: Check = ANY, default=BAD):
        raw = self.raw(name, check[0], default)
        return raw if raw is BAD or name not in self.data else _number(raw, self.key(name), self.problems, check)

    def integer(self, name, check: Check):
        raw = self.raw(name, check[0])
        return BAD if raw is BAD else _integer(raw, self.key(name), self.problems, check)

    def string(self, name, check: Check = ("a string", lambda s: True)):
        expected, ok = check
        raw = self.raw(name, expected)
        if raw is BAD:
            return BAD
        if not isinstance(raw, str) or not ok(raw):
            self.problems.add(self.key(name), expected, _describe(raw))
            return BAD
        return raw

    def boolean(self, name):
        raw = self.raw(name, "a boolean (true or false)")
        if raw is BAD:
            return BAD
        if not isinstance(raw, bool):
            self.problems.add(self.key(name), "a boolean (true or false)", _describe(raw))
            return BAD
        return raw

    def vector(self, name, n, checks, what="entry"):
        raw = self.raw(name, f"a list of {n} numbers")
        return BAD if raw is BAD else _vector(raw, self.key(name), self.problems, n, checks, what)


def _ok(*values) -> bool:
    return all(v is not BAD for v in values)


# ---------------------------------------------------------------------------------------------
# Plant
# ---------------------------------------------------------------------------------------------

_THETA_CHECKS = [
    ("a positive number", lambda x: x > 0),
    ("a non-negative number (pendulum friction)", lambda x: x >= 0),
    ("a non-negative number (wheel friction)", lambda x: x >= 0),
    ("a positive number", lambda x: x > 0),
    ("a positive number", lambda x: x > 0),
]
_PHI_CHECKS = [
    ("a positive number (total inertia)", lambda x: x > 0),
    ("a positive number (wheel inertia)", lambda x: x > 0),
    ("a positive number", lambda x: x > 0),
    ("a non-negative number (pendulum friction)", lambda x: x >= 0),
    ("a non-negative number (wheel friction)", lambda x: x >= 0),
]
_PHYSICAL_KEYS = ("m1", "I1", "lc1", "l1", "m2", "I2", "fv1", "fv2")  # order of phi_from_physical
_PHYSICAL_CHECKS = {
    "m1": ("a positive mass", lambda x: x > 0),
    "I1": ("a positive inertia", lambda x: x > 0),
    "lc1": ("a positive length", lambda x: x > 0),
    "l1": ("a positive length", lambda x: x > 0),
    "m2": ("a positive mass", lambda x: x > 0),
    "I2": ("a positive inertia", lambda x: x > 0),
    "fv1": ("a non-negative friction", lambda x: x >= 0),
    "fv2": ("a non-negative friction", lambda x: x >= 0),
}


def _check_theta(values, key, problems):
    """theta as a list of 5 numbers with the signs of (14)-(18) and theta5 < theta1."""
    theta = _vector(values, key, problems, 5, _THETA_CHECKS, lambda i: f"theta{i + 1}")
    if theta is not BAD and theta[0] <= theta[4]:
        problems.add(key, "theta1 > theta5 (theta1 <= theta5 is impossible: phi2/phi1 = "
                     "theta5/theta1 must be < 1)",
                     f"theta1 = {_fmt(theta[0])}, theta5 = {_fmt(theta[4])}")
        return BAD
    return theta


def _check_phi(values, key, problems):
    """phi as a list of 5 numbers with the signs of Table 1 and phi2 < phi1."""
    phi = _vector(values, key, problems, 5, _PHI_CHECKS, lambda i: f"phi{i + 1}")
    if phi is not BAD and phi[0] <= phi[1]:
        problems.add(key, "phi1 > phi2 (phi1 = I1 + I2 + ... contains the wheel inertia "
                     "phi2 = I2, so phi2/phi1 must be < 1)",
                     f"phi1 = {_fmt(phi[0])}, phi2 = {_fmt(phi[1])}")
        return BAD
    return phi


def _check_gravity(raw, key, problems):
    return _number(raw, key, problems, POSITIVE)


def _read_plants_file(path: Path):
    """configs/plants.toml -> {name: (theta, description, provenance)}, validated."""
    source = str(path)
    data = _read_toml_file(path, source)
    problems = _Problems(source)
    sets = {}
    for name, table in data.items():
        if not isinstance(table, dict):
            problems.add(name, "a table [name] with theta, description and provenance", _describe(table))
            continue
        t = _Table(table, name, problems, ("theta", "description", "provenance"))
        theta = t.raw("theta", "a list of 5 numbers (theta1..theta5)")
        if theta is not BAD:
            theta = _check_theta(theta, t.key("theta"), problems)
        description = t.string("description")
        provenance = t.string("provenance")
        if _ok(theta, description, provenance):
            sets[name] = (theta, description, provenance)
    if not data:
        problems.add("", "at least one plant set", "an empty file")
    problems.raise_if_any()
    return sets


def plant_sets(path: Path | str | None = None) -> tuple[str, ...]:
    """Names of the plant sets in configs/plants.toml, in file order."""
    return tuple(_read_plants_file(Path(path) if path else PLANTS_FILE))


@dataclass(frozen=True)
class Plant:
    """One plant: theta (14)-(18) and phi (Table 1), always both, consistent with each other."""

    name: str
    theta: tuple[float, float, float, float, float]
    phi: tuple[float, float, float, float, float]
    gravity: float = DEFAULT_GRAVITY
    description: str = ""
    provenance: str = ""

    @property
    def wheel_ratio(self) -> float:
        """phi2/phi1 = theta5/theta1, the wheel's share of the total inertia."""
        return self.phi[1] / self.phi[0]

    @classmethod
    def from_set(cls, name: str, *, gravity: float = DEFAULT_GRAVITY, plants_file=None,
                 _source: str | None = None, _key: str = "name") -> "Plant":
        path = Path(plants_file) if plants_file else PLANTS_FILE
        sets = _read_plants_file(path)
        if name not in sets:
            problems = _Problems(_source or "Plant.from_set")
            problems.add(_key, f"one of the plant sets in {path.name} ({', '.join(sets)})",
                         _describe(name))
            problems.raise_if_any()
        g = _checked_gravity(gravity, "Plant.from_set")
        theta, description, provenance = sets[name]
        return cls(name, theta, parameters.phi_from_theta(theta), g, description, provenance)

    @classmethod
    def from_theta(cls, theta, *, name: str = "custom", gravity: float = DEFAULT_GRAVITY,
                   description: str = "", provenance: str = "given as theta") -> "Plant":
        problems = _Problems("Plant.from_theta")
        th = _check_theta(list(theta), "theta", problems)
        g = _check_gravity(gravity, "gravity", problems)
        problems.raise_if_any()
        return cls(name, th, parameters.phi_from_theta(th), g, description, provenance)

    @classmethod
    def from_phi(cls, phi, *, name: str = "custom", gravity: float = DEFAULT_GRAVITY,
                 description: str = "", provenance: str = "given as phi") -> "Plant":
        problems = _Problems("Plant.from_phi")
        ph = _check_phi(list(phi), "phi", problems)
        g = _check_gravity(gravity, "gravity", problems)
        problems.raise_if_any()
        return cls(name, parameters.theta_from_phi(ph), ph, g, description, provenance)

    @classmethod
    def from_physical(cls, m1, I1, lc1, l1, m2, I2, fv1, fv2, *, name: str = "custom",
                      gravity: float = DEFAULT_GRAVITY, description: str = "",
                      provenance: str = "given as physical parameters (Table 1)") -> "Plant":
        problems = _Problems("Plant.from_physical")
        values = dict(m1=m1, I1=I1, lc1=lc1, l1=l1, m2=m2, I2=I2, fv1=fv1, fv2=fv2)
        checked = {k: _number(values[k], k, problems, _PHYSICAL_CHECKS[k]) for k in _PHYSICAL_KEYS}
        g = _check_gravity(gravity, "gravity", problems)
        problems.raise_if_any()
        ph = parameters.phi_from_physical(*(checked[k] for k in _PHYSICAL_KEYS))
        return cls(name, parameters.theta_from_phi(ph), ph, g, description, provenance)

    def physical(self, m2: float, l1: float, lc1: float) -> dict[str, float]:
        """Physical parameters reproducing phi for a chosen wheel mass m2 and lengths l1, lc1
        (Table 1 maps eight parameters onto five, so three must be chosen)."""
        problems = _Problems(f"plant {self.name}: physical()")
        chosen = {"m2": m2, "l1": l1, "lc1": lc1}
        for k, v in chosen.items():
            chosen[k] = _number(v, k, problems, _PHYSICAL_CHECKS[k])
        problems.raise_if_any()
        out = parameters.physical_from_phi(self.phi, **chosen)
        args = f"m2 = {_fmt(chosen['m2'])}, l1 = {_fmt(chosen['l1'])}, lc1 = {_fmt(chosen['lc1'])}"
        for k in ("m1", "I1", "I2"):
            expected, ok = _PHYSICAL_CHECKS[k]
            if not (math.isfinite(out[k]) and ok(out[k])):
                problems.add(k, f"{expected} (no physical plant has this phi with {args})",
                             _describe(out[k]))
        problems.raise_if_any()
        return out


def _checked_gravity(gravity, source):
    problems = _Problems(source)
    g = _check_gravity(gravity, "gravity", problems)
    problems.raise_if_any()
    return g


def _read_plant(data, problems: _Problems, meta_name) -> Plant | _Bad:
    if "plant" not in data:
        return BAD  # reported with the missing sections
    t = _Table(data["plant"], "plant", problems, (), ("set", "theta", "phi", "physical", "gravity"))
    raw_g = t.data.get("gravity", DEFAULT_GRAVITY)
    gravity = _check_gravity(raw_g, "plant.gravity", problems)
    given = [k for k in ("set", "theta", "phi", "physical") if k in t.data]
    if len(given) != 1:
        problems.add("plant", "exactly one of plant.set, plant.theta, plant.phi, [plant.physical]",
                     ", ".join(f"plant.{k}" for k in given) if given else "none of them")
        return BAD
    (kind,) = given
    raw = t.data[kind]
    name = meta_name if isinstance(meta_name, str) else "custom"
    if kind == "set":
        if not isinstance(raw, str):
            problems.add("plant.set", "the name of a plant set (a string)", _describe(raw))
            return BAD
        try:
            plant = Plant.from_set(raw, _source=problems.source, _key="plant.set")
        except ConfigError as err:
            problems.items.extend(err.problems)
            return BAD
        if gravity is BAD:
            return BAD
        return Plant(plant.name, plant.theta, plant.phi, gravity, plant.description, plant.provenance)
    if kind == "theta":
        theta = _check_theta(raw, "plant.theta", problems)
        if not _ok(theta, gravity):
            return BAD
        return Plant(name, theta, parameters.phi_from_theta(theta), gravity,
                     "", f"given as theta in {problems.source}")
    if kind == "phi":
        phi = _check_phi(raw, "plant.phi", problems)
        if not _ok(phi, gravity):
            return BAD
        return Plant(name, parameters.theta_from_phi(phi), phi, gravity,
                     "", f"given as phi in {problems.source}")
    # [plant.physical]
    if not isinstance(raw, dict):
        problems.add("plant.physical", f"a table [plant.physical] with {', '.join(_PHYSICAL_KEYS)}",
                     _describe(raw))
        return BAD
    pt = _Table(raw, "plant.physical", problems, _PHYSICAL_KEYS)
    values = [pt.number(k, _PHYSICAL_CHECKS[k]) for k in _PHYSICAL_KEYS]
    if not _ok(*values, gravity):
        return BAD
    phi = parameters.phi_from_physical(*values)
    return Plant(name, parameters.theta_from_phi(phi), phi, gravity,
                 "", f"given as physical parameters in {problems.source}")


# ---------------------------------------------------------------------------------------------
# The other sections
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Meta:
    name: str
    description: str


@dataclass(frozen=True)
class Trajectory:
    """(69): qd = amplitude sin(frequency t) + offset."""
    amplitude: float
    frequency: float
    offset: float


@dataclass(frozen=True)
class Initial:
    q1: float
    q2: float
    dq1: float
    dq2: float


@dataclass(frozen=True)
class Timing:
    period: float
    duration: float

    @property
    def steps(self) -> int:
        """Number of sampling periods in the run."""
        return int(round(self.duration / self.period))


@dataclass(frozen=True)
class Gains:
    kp: float
    kd: float
    ki: float
    alpha: float
    delta: float


@dataclass(frozen=True)
class ModelBased:
    sign_argument: str  # "s" or "y": the argument of sgn() in (22)


@dataclass(frozen=True)
class RAC:
    gamma: tuple[float, float, float, float]  # diagonal of Gamma
    theta_hat0: tuple[float, float, float, float]


@dataclass(frozen=True)
class NNC:
    neurons: int
    seed: int
    v_bound: float
    n_gain: float | tuple[float, ...]
    kappa: float
    eps_bar: float
    mu: float

    @property
    def n_diag(self) -> tuple[float, ...]:
        """Diagonal of N, L entries."""
        if isinstance(self.n_gain, tuple):
            return self.n_gain
        return (float(self.n_gain),) * self.neurons

    def input_weights(self) -> np.ndarray:
        """V in R^{5 x L}, uniform in [-v_bound, v_bound] from the recorded seed; row 0 holds
        the thresholds v0i (NOTES: the paper's 4 x L V is this without its first row)."""
        rng = np.random.default_rng(self.seed)
        return rng.uniform(-self.v_bound, self.v_bound, size=(5, self.neurons))


@dataclass(frozen=True)
class Actuator:
    saturation: float  # V


@dataclass(frozen=True)
class Measurement:
    ideal: bool
    pendulum_counts_per_rev: int
    wheel_counts_per_rev: int
    velocity_cutoff_hz: float
    max_pendulum_speed: float  # rad/s: a larger encoder step in one period is a fault
    max_wheel_speed: float     # rad/s


@dataclass(frozen=True)
class Config:
    meta: Meta
    plant: Plant
    trajectory: Trajectory
    initial: Initial
    timing: Timing
    gains: Gains
    model_based: ModelBased
    rac: RAC
    nnc: NNC
    actuator: Actuator
    measurement: Measurement
    source: Path = field(compare=False)
    content_hash: str = field(compare=False)  # sha256 of the file's bytes

    SECTIONS = ("meta", "plant", "trajectory", "initial", "timing", "gains", "model_based",
                "rac", "nnc", "actuator", "measurement")

    def to_dict(self, *, include_source: bool = True) -> dict:
        """Plain dict (lists, floats, strings): every section, the plant with theta AND phi,
        and, unless include_source=False, the file path and content hash."""
        out = {name: _plain(getattr(self, name)) for name in self.SECTIONS}
        out["timing"]["steps"] = self.timing.steps
        out["nnc"]["n_diag"] = list(self.nnc.n_diag)
        if include_source:
            out["source"] = str(self.source)
            out["content_hash"] = self.content_hash
        return out


def _plain(obj):
    if is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _read_sections(data: dict, problems: _Problems) -> dict:
    out = {}
    for name in data:
        if name not in Config.SECTIONS:
            problems.add(name, f"one of the sections {', '.join(Config.SECTIONS)}", "an unknown section")
    for name in Config.SECTIONS:
        if name not in data:
            problems.add(name, f"the section [{name}]", "nothing (missing section)")
        elif not isinstance(data[name], dict):
            problems.add(name, f"the section [{name}] (a table)", _describe(data[name]))

    def table(name, required, optional=()):
        return _Table(data.get(name, {}), name, problems,
                      required if isinstance(data.get(name), dict) else (), optional)

    def build(cls, values):
        return cls(**values) if _ok(*values.values()) and isinstance(data.get(cls_section[cls]), dict) else BAD

    cls_section = {Meta: "meta", Trajectory: "trajectory", Initial: "initial", Timing: "timing",
                   Gains: "gains", ModelBased: "model_based", RAC: "rac", NNC: "nnc",
                   Actuator: "actuator", Measurement: "measurement"}

    t = table("meta", ("name", "description"))
    out["meta"] = build(Meta, dict(name=t.string("name", ("a non-empty string", bool)),
                                   description=t.string("description")))

    meta_name = out["meta"].name if out["meta"] is not BAD else None
    if isinstance(data.get("plant"), dict):
        out["plant"] = _read_plant(data, problems, meta_name)
    else:
        out["plant"] = BAD

    t = table("trajectory", ("amplitude", "frequency", "offset"))
    out["trajectory"] = build(Trajectory, {k: t.number(k) for k in ("amplitude", "frequency", "offset")})

    t = table("initial", ("q1", "q2", "dq1", "dq2"))
    out["initial"] = build(Initial, {k: t.number(k) for k in ("q1", "q2", "dq1", "dq2")})

    t = table("timing", ("period", "duration"))
    period = t.number("period", ("a positive number of seconds", lambda x: x > 0))
    duration = t.number("duration", ("a positive number of seconds", lambda x: x > 0))
    if _ok(period, duration):
        n = duration / period
        if n < 1 - DURATION_TOLERANCE:
            problems.add("timing.duration", f"at least one period (timing.period = {_fmt(period)} s)",
                         _describe(duration))
            duration = BAD
        elif abs(n - round(n)) > DURATION_TOLERANCE * n:
            problems.add("timing.duration",
                         f"an integer number of periods (timing.period = {_fmt(period)} s)",
                         f"{_describe(duration)} ({n:.6g} periods)")
            duration = BAD
    out["timing"] = build(Timing, dict(period=period, duration=duration))

    t = table("gains", ("kp", "kd", "ki", "alpha", "delta"))
    out["gains"] = build(Gains, dict(kp=t.number("kp", POSITIVE), kd=t.number("kd", POSITIVE),
                                     ki=t.number("ki", NONNEGATIVE), alpha=t.number("alpha", POSITIVE),
                                     delta=t.number("delta", POSITIVE)))

    t = table("model_based", ("sign_argument",))
    out["model_based"] = build(ModelBased, dict(sign_argument=t.string(
        "sign_argument", ('"s" or "y" (the argument of sgn() in (22))', lambda s: s in ("s", "y")))))

    t = table("rac", ("gamma", "theta_hat0"))
    out["rac"] = build(RAC, dict(
        gamma=t.vector("gamma", 4, ("a positive number (Gamma must be positive definite)", lambda x: x > 0)),
        theta_hat0=t.vector("theta_hat0", 4, ANY)))

    t = table("nnc", ("neurons", "seed", "v_bound", "n_gain", "kappa", "eps_bar", "mu"))
    neurons = t.integer("neurons", ("a positive integer number of neurons L", lambda n: n >= 1))
    seed = t.integer("seed", ("a non-negative integer seed", lambda n: n >= 0))
    v_bound = t.number("v_bound", POSITIVE)
    n_gain = _read_n_gain(t, neurons, problems)
    out["nnc"] = build(NNC, dict(neurons=neurons, seed=seed, v_bound=v_bound, n_gain=n_gain,
                                 kappa=t.number("kappa", POSITIVE),
                                 eps_bar=t.number("eps_bar", NONNEGATIVE),
                                 mu=t.number("mu", POSITIVE)))

    t = table("actuator", ("saturation",))
    out["actuator"] = build(Actuator, dict(saturation=t.number("saturation", ("a positive voltage", lambda x: x > 0))))

    t = table("measurement", ("ideal", "pendulum_counts_per_rev", "wheel_counts_per_rev", "velocity_cutoff_hz",
                              "max_pendulum_speed", "max_wheel_speed"))
    counts = ("an integer number of counts per revolution >= 1", lambda n: n >= 1)
    ideal = t.boolean("ideal")
    pend = t.integer("pendulum_counts_per_rev", counts)
    wheel = t.integer("wheel_counts_per_rev", counts)
    cutoff = t.number("velocity_cutoff_hz", ("a positive frequency in Hz", lambda x: x > 0))
    if _ok(cutoff, period):
        nyquist = 1.0 / (2.0 * period)
        if cutoff >= nyquist:
            problems.add("measurement.velocity_cutoff_hz",
                         f"a frequency below the Nyquist frequency 1/(2 timing.period) = {_fmt(nyquist)} Hz",
                         _describe(cutoff))
            cutoff = BAD
    speed = ("a positive speed in rad/s (encoder steps above speed x period are faults)", lambda x: x > 0)
    out["measurement"] = build(Measurement, dict(ideal=ideal, pendulum_counts_per_rev=pend,
                                                 wheel_counts_per_rev=wheel, velocity_cutoff_hz=cutoff,
                                                 max_pendulum_speed=t.number("max_pendulum_speed", speed),
                                                 max_wheel_speed=t.number("max_wheel_speed", speed)))
    return out


def _read_n_gain(t: _Table, neurons, problems):
    expected = "a positive number or a list of L = nnc.neurons positive numbers (diagonal of N)"
    raw = t.raw("n_gain", expected)
    if raw is BAD:
        return BAD
    if isinstance(raw, list):
        if neurons is BAD:
            return BAD  # the length cannot be checked; neurons is already reported
        return _vector(raw, "nnc.n_gain", problems, neurons, ("a positive number", lambda x: x > 0),
                       expected_list=f"a list of L = nnc.neurons = {neurons} positive numbers")
    if not _is_number(raw):
        problems.add("nnc.n_gain", expected, _describe(raw))
        return BAD
    return _number(raw, "nnc.n_gain", problems, ("a positive number (diagonal of N)", lambda x: x > 0))


# ---------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------

def _parse_toml(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError([f"{source}: expected valid TOML, got a syntax error: {err}"], source) from None


def _decode(raw: bytes, source: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError([f"{source}: expected a UTF-8 TOML file, got undecodable bytes ({err})"],
                          source) from None


def _read_toml_file(path: Path, source: str) -> dict:
    return _parse_toml(_decode(_read_bytes(path, source), source), source)


def _read_bytes(path: Path, source: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise ConfigError([f"{source}: expected an existing config file, got no such file"], source) from None
    except IsADirectoryError:
        raise ConfigError([f"{source}: expected a config file, got a directory"], source) from None
    except OSError as err:
        raise ConfigError([f"{source}: expected a readable config file, got {err.strerror}"], source) from None


def _config_from_data(data: dict, source: str, content_hash: str) -> Config:
    problems = _Problems(source)
    sections = _read_sections(data, problems)
    problems.raise_if_any()
    return Config(**sections, source=Path(source), content_hash=content_hash)


def load_config(path) -> Config:
    """Read, validate and freeze one experiment config; every problem found is reported."""
    source = str(path)
    raw = _read_bytes(Path(path), source)
    data = _parse_toml(_decode(raw, source), source)
    return _config_from_data(data, source, hashlib.sha256(raw).hexdigest())


def load_config_text(text: str, source: str = "<string>") -> Config:
    """As load_config, from a string (content_hash = sha256 of its UTF-8 encoding)."""
    data = _parse_toml(text, source)
    return _config_from_data(data, source, hashlib.sha256(text.encode("utf-8")).hexdigest())
