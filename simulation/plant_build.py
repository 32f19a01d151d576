"""Building a model plant's simulator library from its kit (`iwp generate --config furuta`) with
the kit's own Makefile (`make -C KIT BUILD=DIR IWP_WERROR=-Werror sim`: sim/plant_runner.cpp with
the kit's controllers and plant, strict, the IEEE numerics of iwp_numerics.mk): the one recipe,
which manifest.json's plant_simulator names the result of; and loading it (simulation/plant_sim.py).
"""
import json
import os
import subprocess
from pathlib import Path

from .kit_files import LibraryError


class BuildError(LibraryError):
    """The kit's build failed or makes no plant simulator (a LibraryError: nothing to simulate on)."""


def build(kit, build_dir=None, werror=True):
    """`make sim` of the kit into build_dir (default kit/build); the library's path."""
    kit = Path(kit)
    build_dir = Path(build_dir) if build_dir is not None else kit / "build"
    manifest = json.loads((kit / "manifest.json").read_text())
    simulator = manifest.get("plant_simulator")
    if simulator is None:
        raise BuildError(f"{kit}: manifest.json names no plant_simulator: not a model plant's kit with its "
                         "simulator (regenerate it with iwp generate)")
    command = ["make", f"-j{os.cpu_count() or 1}", "-C", str(kit), f"BUILD={build_dir.resolve()}", "sim"]
    if werror:
        command.insert(-1, "IWP_WERROR=-Werror")
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"{' '.join(command)} failed:\n{result.stdout}\n{result.stderr}")
    library = build_dir / Path(simulator["shared"]).name
    if not library.is_file():
        raise BuildError(f"{' '.join(command)} made no {library}")
    return library


def load_kit(kit, build_dir=None):
    """build(kit) and the loaded simulation.plant_sim.PlantSimulator with every controller's spec."""
    from . import plant_sim
    kit = Path(kit)
    return plant_sim.load(build(kit, build_dir), kit / "plant.spec.json", sorted(kit.glob("*/*.spec.json")))


def kit_simulator(config_path, kit=None, controllers=None):
    """The PlantSimulator of a model plant's config: the kit `kit` (generated from it) built here,
    else the config's kit generated now (every controller its plant has, codegen.controllers.
    controller_names) into a temporary folder removed with the simulator."""
    import tempfile
    if kit is not None:
        return load_kit(kit)
    from codegen import config as config_module, controllers as controller_module, generate  # SymPy: this step only
    cfg = config_module.load_config(config_path)
    names = controllers or controller_module.controller_names(cfg.plant.model)
    folder = tempfile.TemporaryDirectory(prefix="iwp-plant-kit-")
    generate.generate(config_path, Path(folder.name) / "kit", controllers=tuple(names))
    sim = load_kit(Path(folder.name) / "kit")
    sim._folder = folder  # the kit lives as long as the simulator (its library is loaded from it)
    return sim
