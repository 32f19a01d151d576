"""One package per plant, each a PlantModel (derive/plant_model.py) built from its own derivation.

iwp: the paper's inertia wheel pendulum, read from derive/model.py (not moved yet: issue 25, part 1).
furuta: the Furuta pendulum (Cazzolato and Prime 2011) with the Quanser QUBE-Servo 2's parameters.

`load(name)` imports a plant's module by name, so that this package imports no plant itself (the
plants import derive's generic modules, never the other way round).
"""
import importlib
import json
from pathlib import Path

PLANTS = {"iwp": "derive.plants.iwp", "furuta": "derive.plants.furuta.plant"}
# A plant package's plant.spec.json, committed beside its derivation (`python -m derive.plants NAME >
# derive/plants/NAME/plant.spec.json`; tests/test_furuta.py keeps it current): config loading reads
# a plant's theta, intervals and encoder channels from it with json alone (no SymPy at a run).
DECLARATIONS = {"furuta": Path(__file__).parent / "furuta" / "plant.spec.json"}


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
