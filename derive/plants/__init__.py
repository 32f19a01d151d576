"""One package per plant, each a PlantModel (derive/plant_model.py) built from its own derivation.

iwp: the paper's inertia wheel pendulum, read from derive/model.py (not moved yet: issue 25, part 1).
Every other plant is a package of its own here (docs/extending.md, "Add a plant").

`load(name)` imports a plant's module by name, so that this package imports no plant itself (the
plants import derive's generic modules, never the other way round).
"""
import importlib
import json
from pathlib import Path

HERE = Path(__file__).parent
# The paper's plant is a module (derive/model.py's, read by iwp.py); every other plant is a package
# derive/plants/NAME/ whose plant.py has plant() and beside it its plant.spec.json, committed
# (`python -m derive.plants NAME > derive/plants/NAME/plant.spec.json`; tests keep it current): config
# loading reads a plant's theta, intervals and encoder channels from it with json alone (no SymPy).
# A new plant package is found here by its folder: nothing in this file names it.
DECLARATIONS = {p.parent.name: p for p in sorted(HERE.glob("*/plant.spec.json")) if (p.parent / "plant.py").is_file()}
PLANTS = {"iwp": "derive.plants.iwp", **{name: f"derive.plants.{name}.plant" for name in DECLARATIONS}}


def load(name):
    """The PlantModel of the plant called `name` (one of PLANTS)."""
    if name not in PLANTS:
        raise KeyError(f"plant {name!r}: expected one of {sorted(PLANTS)}")
    return importlib.import_module(PLANTS[name]).plant()


def declaration(name):
    """The committed plant.spec.json of the plant called `name`, as plain JSON (no SymPy)."""
    if name not in DECLARATIONS:
        raise KeyError(f"plant {name!r}: expected one of {sorted(DECLARATIONS)}")
    return json.loads(DECLARATIONS[name].read_text())
