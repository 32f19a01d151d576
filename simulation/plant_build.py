"""Building a model plant's simulator library from its kit (`iwp generate --config furuta`):
sim/plant_runner.cpp with the kit's controllers and plant, strict warnings as errors, the IEEE
numerics of the kit's iwp_numerics.mk, as build/lib<prefix>f64.so. The IWP's kit builds with its
Makefile (`make sim`); a model plant's kit Makefile has no simulator target yet (issue 25's
controller side), so this is its one build recipe.
"""
import json
import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .kit_files import LibraryError

EIGEN_INCLUDE = "/usr/include/eigen3"
NUMERICS = ("-ffp-contract=off", "-fno-fast-math")
WARNINGS = ("-Wall", "-Wextra", "-Wpedantic", "-Werror")
C_WARNINGS = ("-Wconversion", "-Wdouble-promotion", "-Wmissing-prototypes", "-Wshadow")


class BuildError(LibraryError):
    """A compiler step failed: the command and its output (a LibraryError: no library to simulate on)."""


def _run(command, cwd):
    result = subprocess.run([str(c) for c in command], cwd=cwd, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"{' '.join(map(str, command))} failed:\n{result.stdout}\n{result.stderr}")


def build(kit, build_dir=None, eigen=EIGEN_INCLUDE):
    """Compile the kit's simulator into build_dir (default kit/build); the library's path."""
    kit = Path(kit)
    build_dir = Path(build_dir) if build_dir is not None else kit / "build"
    build_dir.mkdir(parents=True, exist_ok=True)
    spec = json.loads((kit / "plant.spec.json").read_text())
    folders = sorted({p.parent.name for p in kit.glob("*/*.c")} - {"examples", "board"})
    includes = [f"-I{kit / f}" for f in [*folders, "sim"]]
    commands, objects = [], []
    for source in sorted(p for f in folders for p in (kit / f).glob("*.c")):
        obj = build_dir / f"{source.stem}.o"
        commands.append(["gcc", "-std=c99", "-O2", "-fPIC", *WARNINGS, *C_WARNINGS, *NUMERICS, *includes, "-c", source,
                         "-o", obj])
        objects.append(obj)
    runner = build_dir / "plant_runner.o"
    commands.insert(0, ["g++", "-std=c++17", "-O2", "-fPIC", *WARNINGS, "-DEIGEN_NO_MALLOC", *NUMERICS, f"-I{eigen}",
                        *includes, "-c", kit / "sim" / "plant_runner.cpp", "-o", runner])  # the longest first
    with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:  # as make -j: one compiler per core
        for future in [pool.submit(_run, c, kit) for c in commands]:
            future.result()
    library = build_dir / f"lib{spec['c_prefix']}f64.so"
    _run(["g++", "-shared", "-o", library, runner, *objects, "-lm"], kit)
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
