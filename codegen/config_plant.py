"""The [plant] section of a config: a named set from configs/plants.toml (or the file
``plants_file`` names), theta, phi, or the physical parameters of Table 1 -> one validated Plant
(theta, gravity, Coulomb levels, where it came from).

The conversions are derive/parameters.py's closed forms, printed into codegen/plant_maps.py, so
reading a plant imports no SymPy and runs no solver; the rules of each number are
codegen/value_rules.py's (the one parameter table's intervals). codegen/config.py reads the other
sections and re-exports Plant, plant_sets, PLANTS_FILE and DEFAULT_GRAVITY.
"""
import dataclasses
from pathlib import Path
from typing import Optional

from pydantic.dataclasses import dataclass as model
from pydantic_core import PydanticCustomError

from codegen import config_toml, plant_maps, value_rules
from codegen.config_fields import (SECTION, ConfigError, Problems, String, Vector, did_you_mean,
                                   number_type, validate, vector_check)
from codegen.value_rules import Spec, describe, fmt, is_number

from . import resources

PLANTS_FILE = resources.PLANTS_FILE  # the shipped plant sets, in a checkout or a wheel
DEFAULT_GRAVITY = 9.81
Text = String("a string")

_PHYSICAL_SPECS = {
    "m1": Spec("a positive mass", "mass"), "I1": Spec("a positive inertia", "inertia"),
    "lc1": Spec("a positive length", "length"), "l1": Spec("a positive length", "length"),
    "m2": Spec("a positive mass", "mass"), "I2": Spec("a positive inertia", "inertia"),
    "fv1": Spec("a non-negative friction", "friction"),
    "fv2": Spec("a non-negative friction", "friction"),
}
_GRAVITY = value_rules.GRAVITY
SetName = String("the name of a plant set (a string)")
PlantModelName = String("the name of a plant model (derive/plants)", bool)
PlantsFile = String("a path to a plant set file, relative to the config file", bool)
Mass = number_type(_PHYSICAL_SPECS["m1"])
Inertia = number_type(_PHYSICAL_SPECS["I1"])
Length = number_type(_PHYSICAL_SPECS["l1"])
Friction = number_type(_PHYSICAL_SPECS["fv1"])
Gravity = number_type(_GRAVITY)


_THETA_SPECS = value_rules.THETA_SPECS  # pure Python there: the binding checks a run's plant by them
_PHI_SPECS = (
    Spec("a positive number (total inertia)", "phi", positive=True),
    Spec("a positive number (wheel inertia)", "phi", positive=True),
    Spec("a positive number", "phi", positive=True),
    Spec("a non-negative number (pendulum friction)", "phi"),
    Spec("a non-negative number (wheel friction)", "phi"),
)
_PHYSICAL_KEYS = tuple(_PHYSICAL_SPECS)  # the argument order of plant_maps.phi_of_physical


_theta_problem = value_rules.theta_problem


def _phi_problem(phi) -> tuple[str, str] | None:
    if phi[0] <= phi[1]:
        return ("phi1 > phi2 (phi1 = I1 + I2 + ... contains the wheel inertia phi2 = I2, so "
                "phi2/phi1 must be < 1)", f"phi1 = {fmt(phi[0])}, phi2 = {fmt(phi[1])}")
    return None


_COULOMB_SPECS = (Spec("a non-negative Coulomb level (in the units of tau)", "coulomb"),) * 2
Coulomb = Vector(_COULOMB_SPECS, lambda i: ("pendulum", "wheel")[i], what="numbers [pendulum, wheel] (V)")
NO_COULOMB = (0.0, 0.0)  # the paper's plant: viscous friction only
IWP_MODEL = "iwp"        # [plant] model: the paper's inertia wheel pendulum unless a config names another
IWP_CHANNELS = ("pendulum", "wheel")  # its encoder channels, in the order of derive/plants/iwp.py
IWP_C_PREFIX = "iwp_"                 # its C prefix (derive/plants/iwp.py's c_prefix)

Theta = Vector(_THETA_SPECS, lambda i: f"theta{i + 1}", what="numbers (theta1..theta5)",
               whole=_theta_problem)
Phi = Vector(_PHI_SPECS, lambda i: f"phi{i + 1}", what="numbers (phi1..phi5)", whole=_phi_problem)


@model(frozen=True, config=SECTION)
class _PlantSet:
    """One table of a plant set file."""
    theta: Theta
    description: Text
    provenance: Text
    fitted_to: Optional[Text] = None  # the published data the set was fitted to (then not measured)
    coulomb: Coulomb = NO_COULOMB


def _read_plants_file(path: Path):
    """A plant set file -> {name: (theta, description, provenance, fitted_to)}, validated."""
    source = str(path)
    data = config_toml.read_toml_file(path, source, "plant set file")
    problems = Problems(source)
    sets = {}
    for name, table in data.items():
        if not isinstance(table, dict):
            problems.add(name, "a table [name] with theta, description and provenance", describe(table))
            continue
        entry = validate(_PlantSet, table, name, problems)
        if entry is not None:
            sets[name] = (entry.theta, entry.description, entry.provenance, entry.fitted_to or "", entry.coulomb)
    if not data:
        problems.add("", "at least one plant set", "an empty file")
    problems.raise_if_any()
    return sets


def plant_sets(path: Path | str | None = None) -> tuple[str, ...]:
    """Names of the plant sets in configs/plants.toml (or ``path``), in file order."""
    return tuple(_read_plants_file(Path(path) if path else PLANTS_FILE))


def _one(source: str, key: str, spec: Spec, raw):
    problems = Problems(source)
    problem = spec.problem(raw)
    if problem is not None:
        problems.add(key, problem, describe(raw))
    problems.raise_if_any()
    return spec.convert(raw)


def _checked_vector(source, key, raw, specs, label, problem_of):
    try:
        return vector_check(specs, label, f"a list of {len(specs)} numbers", problem_of)(list(raw))
    except PydanticCustomError as err:
        problems = Problems(source)
        problems.add(key, err.context["expected"], err.context.get("found") or describe(list(raw)))
        problems.raise_if_any()


@model(frozen=True)
class Plant:
    """One plant: theta (14)-(18) and phi (Table 1), always both, consistent with each other."""

    name: str
    theta: tuple[float, ...]  # the IWP's five of (14)-(18), or the plant model's NTHETA
    phi: tuple[float, ...]    # Table 1's five (the IWP); () for another plant model
    gravity: float = DEFAULT_GRAVITY
    description: str = ""
    provenance: str = ""
    # the published data the parameters were fitted to ("Table 2's PID row"); "": not a fit to them
    fitted_to: str = ""
    # Coulomb friction levels (V), pendulum then wheel: c tanh(q'/eps) of derive/friction.py, beyond
    # the paper (0: the paper's plant); the simulator's, not the controllers' (they model none)
    coulomb: tuple[float, float] = NO_COULOMB
    # the plant model (derive/plants): "iwp", the paper's, or another plant package by name
    model: str = IWP_MODEL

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
            problems = Problems(_source or "Plant.from_set")
            problems.add(_key, f"one of the plant sets in {path.name} ({', '.join(sets)})",
                         describe(name) + did_you_mean(str(name), sets))
            problems.raise_if_any()
        g = _one(_source or "Plant.from_set", "gravity", _GRAVITY, gravity)
        theta, description, provenance, fitted_to, coulomb = sets[name]
        return cls(name, theta, plant_maps.phi_of_theta(*theta), g, description, provenance, fitted_to, coulomb)

    @classmethod
    def from_theta(cls, theta, *, name: str = "custom", gravity: float = DEFAULT_GRAVITY,
                   description: str = "", provenance: str = "given as theta", coulomb=NO_COULOMB) -> "Plant":
        th = _checked_vector("Plant.from_theta", "theta", theta, _THETA_SPECS,
                             lambda i: f"theta{i + 1}", _theta_problem)
        c = _checked_vector("Plant.from_theta", "coulomb", coulomb, _COULOMB_SPECS,
                            lambda i: ("pendulum", "wheel")[i], lambda v: None)
        g = _one("Plant.from_theta", "gravity", _GRAVITY, gravity)
        return cls(name, th, plant_maps.phi_of_theta(*th), g, description, provenance, coulomb=c)

    @classmethod
    def from_phi(cls, phi, *, name: str = "custom", gravity: float = DEFAULT_GRAVITY,
                 description: str = "", provenance: str = "given as phi") -> "Plant":
        ph = _checked_vector("Plant.from_phi", "phi", phi, _PHI_SPECS,
                             lambda i: f"phi{i + 1}", _phi_problem)
        g = _one("Plant.from_phi", "gravity", _GRAVITY, gravity)
        return cls._from_phi(ph, name, g, description, provenance, "Plant.from_phi", "phi")

    @classmethod
    def _from_phi(cls, ph, name, g, description, provenance, source, key) -> "Plant":
        theta = plant_maps.theta_of_phi(*ph)
        problems = Problems(source)
        for i, (x, spec) in enumerate(zip(theta, _THETA_SPECS)):
            problem = spec.problem(x)
            if problem is not None:
                problems.add(key, f"a phi whose theta{i + 1} of (14)-(18) is {problem}",
                             f"theta{i + 1} = {fmt(x)}")
        problems.raise_if_any()
        return cls(name, theta, tuple(ph), g, description, provenance)

    @classmethod
    def from_physical(cls, m1, I1, lc1, l1, m2, I2, fv1, fv2, *, name: str = "custom",
                      gravity: float = DEFAULT_GRAVITY, description: str = "",
                      provenance: str = "given as physical parameters (Table 1)") -> "Plant":
        values = dict(m1=m1, I1=I1, lc1=lc1, l1=l1, m2=m2, I2=I2, fv1=fv1, fv2=fv2)
        problems = Problems("Plant.from_physical")
        for k, spec in _PHYSICAL_SPECS.items():
            problem = spec.problem(values[k])
            if problem is not None:
                problems.add(k, problem, describe(values[k]))
        problems.raise_if_any()
        g = _one("Plant.from_physical", "gravity", _GRAVITY, gravity)
        ph = plant_maps.phi_of_physical(*(float(values[k]) for k in _PHYSICAL_KEYS))
        return cls._from_phi(ph, name, g, description, provenance, "Plant.from_physical", "physical")

    def physical(self, m2: float, l1: float, lc1: float) -> dict[str, float]:
        """Physical parameters reproducing phi for a chosen wheel mass m2 and lengths l1, lc1
        (Table 1 maps eight parameters onto five, so three must be chosen)."""
        source = f"plant {self.name}: physical()"
        chosen = {k: _one(source, k, _PHYSICAL_SPECS[k], v)
                  for k, v in {"m2": m2, "l1": l1, "lc1": lc1}.items()}
        solved = plant_maps.physical_of_phi(*self.phi, chosen["m2"], chosen["l1"], chosen["lc1"])
        out = dict(zip(plant_maps.PHYSICAL_OF_PHI_NAMES, (float(v) for v in solved)))
        out.update(chosen)
        args = f"m2 = {fmt(chosen['m2'])}, l1 = {fmt(chosen['l1'])}, lc1 = {fmt(chosen['lc1'])}"
        problems = Problems(source)
        for k in ("m1", "I1", "I2"):
            problem = _PHYSICAL_SPECS[k].problem(out[k])
            if problem is not None:
                problems.add(k, f"{problem} (no physical plant has this phi with {args})",
                             describe(out[k]))
        problems.raise_if_any()
        return out


@model(frozen=True, config=SECTION)
class _Physical:
    m1: Mass
    I1: Inertia
    lc1: Length
    l1: Length
    m2: Mass
    I2: Inertia
    fv1: Friction
    fv2: Friction


@model(frozen=True, config=SECTION)
class _PlantTable:
    """[plant]: exactly one of set, theta, phi, [plant.physical]; gravity; plants_file."""
    set: Optional[SetName] = None
    theta: Optional[Theta] = None
    phi: Optional[Phi] = None
    physical: Optional[_Physical] = None
    gravity: Gravity = DEFAULT_GRAVITY
    plants_file: Optional[PlantsFile] = None
    coulomb: Optional[Coulomb] = None   # beyond the paper; for plant.set, in place of the set's own
    model: Optional[PlantModelName] = None  # another plant than the paper's (derive/plants/<model>/)


_PLANT_KINDS = ("set", "theta", "phi", "physical")


def plant_declaration(model_name):
    """The plant.spec.json of a plant model other than the IWP (derive/plants), plain JSON."""
    from derive import plants  # json only: derive/plants/__init__ imports no plant and no SymPy
    return plants.declaration(model_name)


def plant_models():
    from derive import plants
    return (IWP_MODEL, *sorted(plants.DECLARATIONS))


def channel_names(plant_model=IWP_MODEL):
    """The encoder channels of a plant model, in order (the passive coordinate's first)."""
    if plant_model == IWP_MODEL:
        return IWP_CHANNELS
    return tuple(c["name"] for c in plant_declaration(plant_model)["channels"])


def _read_model_plant(data: dict, problems: Problems, meta_name) -> Plant | None:
    """[plant] of a plant model other than the IWP: model, theta (its NTHETA grouped parameters, each
    in the interval its plant.spec.json declares), gravity, coulomb."""
    model_name = data["model"]
    if not isinstance(model_name, str) or model_name not in plant_models():
        problems.add("plant.model", f"one of the plant models {', '.join(plant_models())}",
                     describe(model_name) + (did_you_mean(model_name, plant_models())
                                             if isinstance(model_name, str) else ""))
        return None
    declared = plant_declaration(model_name)
    channels = tuple(c["name"] for c in declared["channels"])
    allowed = ("model", "theta", "gravity", "coulomb")
    for key in data:
        if key not in allowed:
            problems.add(f"plant.{key}", f"one of {', '.join('plant.' + k for k in allowed)} for plant.model = "
                         f"{model_name!r}", "an unknown key" + did_you_mean(key, allowed))
    entries = declared["theta"]
    raw = data.get("theta")
    names = [e["symbol"]["name"] for e in entries]
    if not isinstance(raw, list) or len(raw) != len(entries):
        problems.add("plant.theta", f"a list of {len(entries)} numbers ({', '.join(names)}) of the "
                     f"{declared['name']}", describe(raw) if raw is not None else "nothing (missing key)")
        return None
    theta = []
    for name, entry, x in zip(names, entries, raw):
        low, high = entry["interval"]
        positive = entry["symbol"]["assumption"] == "positive"
        ok = is_number(x) and low <= x <= high and (x > 0 if positive else x >= 0)
        if not ok:
            problems.add("plant.theta", f"{name} a {'positive' if positive else 'non-negative'} number in "
                         f"[{fmt(low)}, {fmt(high)}] {entry['unit']} ({entry['why']})", f"{name} = {describe(x)}")
        theta.append(float(x) if is_number(x) else float("nan"))
    gravity = data.get("gravity", DEFAULT_GRAVITY)
    problem = _GRAVITY.problem(gravity)
    if problem is not None:
        problems.add("plant.gravity", problem, describe(gravity))
    coulomb = data.get("coulomb", list(NO_COULOMB))
    try:
        coulomb = vector_check(_COULOMB_SPECS, lambda i: channels[i], "a list of 2 numbers [" + ", ".join(channels)
                               + "] (V)")(coulomb)
    except PydanticCustomError as err:
        problems.add("plant.coulomb", err.context["expected"], err.context.get("found") or describe(coulomb))
        return None
    if problems.items:
        return None
    name = meta_name if isinstance(meta_name, str) else model_name
    return Plant(name, tuple(theta), (), float(gravity), declared["name"],
                 f"{declared['name']} (derive/plants/{model_name}), theta given in "
                 f"{resources.display_path(problems.source)}",
                 coulomb=tuple(float(c) for c in coulomb), model=model_name)


def _read_plant(data: dict, problems: Problems, meta_name, base_dir: Path) -> Plant | None:
    if data.get("model", IWP_MODEL) != IWP_MODEL:
        return _read_model_plant(data, problems, meta_name)
    data = {k: v for k, v in data.items() if k != "model"}
    given = [k for k in _PLANT_KINDS if k in data]
    if len(given) != 1:
        problems.add("plant", "exactly one of plant.set, plant.theta, plant.phi, [plant.physical]",
                     ", ".join(f"plant.{k}" for k in given) if given else "none of them")
    if "physical" in data and not isinstance(data["physical"], dict):
        problems.add("plant.physical", f"a table [plant.physical] with {', '.join(_PHYSICAL_KEYS)}",
                     describe(data["physical"]))
        data = {k: v for k, v in data.items() if k != "physical"}
        given = []
    table = validate(_PlantTable, data, "plant", problems)
    if table is None or len(given) != 1:
        return None
    (kind,) = given
    name = meta_name if isinstance(meta_name, str) else "custom"
    if table.plants_file is not None and kind != "set":
        problems.add("plant.plants_file", "plant.set naming a set of that file (plants_file is only "
                     "read for plant.set)", f"plant.{kind}")
        return None
    if kind == "set":
        plants_file = base_dir / table.plants_file if table.plants_file else None
        if plants_file is not None and not plants_file.is_file():
            problems.add("plant.plants_file", "an existing plant set file (relative to the config "
                         "file)", f"{describe(table.plants_file)}, which is "
                         f"{'a directory' if plants_file.is_dir() else 'not a file'} ({plants_file})")
            return None
        try:
            plant = Plant.from_set(table.set, gravity=table.gravity, plants_file=plants_file,
                                   _source=problems.source, _key="plant.set")
        except ConfigError as err:
            problems.items.extend(err.problems)
            return None
        return plant if table.coulomb is None else dataclasses.replace(plant, coulomb=table.coulomb)
    coulomb = NO_COULOMB if table.coulomb is None else table.coulomb
    if kind == "theta":
        return Plant(name, table.theta, plant_maps.phi_of_theta(*table.theta), table.gravity,
                     "", f"given as theta in {problems.source}", coulomb=coulomb)
    phi = table.phi if kind == "phi" else plant_maps.phi_of_physical(
        *(getattr(table.physical, k) for k in _PHYSICAL_KEYS))
    how = "phi" if kind == "phi" else "physical parameters"
    try:
        plant = Plant._from_phi(phi, name, table.gravity, "", f"given as {how} in {problems.source}",
                                problems.source, f"plant.{kind}")
        return dataclasses.replace(plant, coulomb=coulomb)
    except ConfigError as err:
        problems.items.extend(err.problems)
        return None
