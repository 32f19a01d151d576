"""The tests' shared fixtures: the repository, the C libraries built once per session (c_build),
configs/projection.toml's kit and library; and the --update-golden option (tests/test_golden.py)."""
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite generated/ from the current sources (tests/test_golden.py)")


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def c_build(repo):
    """The C libraries in build/, built once per session by `make -C generated all sim` (a no-op
    when they are up to date); the build directory."""
    import subprocess
    build = repo / "build"
    result = subprocess.run(["make", "-C", str(repo / "generated"), f"BUILD={build}", "IWP_WERROR=-Werror", "all", "sim"], capture_output=True,
                            text=True)
    if result.returncode != 0:
        pytest.fail(f"make -C generated all sim failed:\n{result.stdout}\n{result.stderr}")
    return build


def _run_or_raise(repo, command):
    import subprocess
    result = subprocess.run(command, cwd=repo, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, command))} failed:\n{result.stdout}\n{result.stderr}")


def generate_projection_kit(repo, kit):
    """configs/projection.toml (the projection on, beyond the paper) generated as a kit into the
    folder kit (C sources only); the config's path. RuntimeError with the tool's output on failure."""
    import sys
    config = repo / "configs" / "projection.toml"
    _run_or_raise(repo, [sys.executable, "-m", "app.cli", "generate", "--config", str(config), "--out", str(kit),
                         "--quiet"])
    return config


def build_projection_library(repo, kit, generated=False):
    """generate_projection_kit (unless generated) and its simulator built there (`make -C kit
    sim`): (the config's path, {precision: loaded binding}); RuntimeError if a step fails."""
    from simulation import binding
    config = repo / "configs" / "projection.toml" if generated else generate_projection_kit(repo, kit)
    _run_or_raise(repo, ["make", "-C", str(kit), f"BUILD={kit / 'build'}", "IWP_WERROR=-Werror", "sim"])
    libs = {p: binding.load(p, kit / "build", kit=kit) for p in ("f32", "f64")}
    return config, libs


@pytest.fixture(scope="session")
def projection_kit(repo, tmp_path_factory):
    """The folder of generate_projection_kit, generated once per session (its C sources; the fuzz
    targets of tests/test_fuzz.py build from them, projection_build adds the simulator)."""
    root = tmp_path_factory.mktemp("projection") / "kit"
    try:
        generate_projection_kit(repo, root)
    except RuntimeError as error:
        pytest.fail(str(error))
    return root


@pytest.fixture(scope="session")
def projection_build(repo, projection_kit):
    """(kit folder, config path, {precision: loaded binding}) of build_projection_library."""
    try:
        config, libs = build_projection_library(repo, projection_kit, generated=True)
    except RuntimeError as error:
        pytest.fail(str(error))
    return projection_kit, config, libs


@pytest.fixture(scope="session")
def furuta_build(repo):
    """The committed Furuta kit generated-furuta/ (configs/furuta.toml: pid and model_based;
    tests/test_golden.py keeps it current) and its simulator built once per session by the kit's
    `make sim` into build/golden/generated-furuta (make golden's folder: a no-op when up to date; not
    build/generated-furuta, where `make generate CONFIG=configs/furuta.toml` writes a kit), as c_build
    does for generated/: (kit folder, the loaded simulation.plant_sim.PlantSimulator). Read-only."""
    from simulation import plant_build
    try:
        return repo / "generated-furuta", plant_build.load_kit(repo / "generated-furuta", repo / "build" / "golden" / "generated-furuta")
    except RuntimeError as error:
        pytest.fail(str(error))
