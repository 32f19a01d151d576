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
    result = subprocess.run(["make", "-C", str(repo / "generated"), f"BUILD={build}", "all", "sim"], capture_output=True,
                            text=True)
    if result.returncode != 0:
        pytest.fail(f"make -C generated all sim failed:\n{result.stdout}\n{result.stderr}")
    return build


def build_projection_library(repo, kit):
    """configs/projection.toml (the projection on, beyond the paper) generated as a kit into the
    folder kit and built there (`make -C kit sim`): (the config's path, {precision: loaded
    binding}); RuntimeError with the tool's output if a step fails."""
    import subprocess
    import sys
    from simulation import binding
    steps = ([sys.executable, "-m", "codegen.cli", "generate", "--config", str(repo / "configs" / "projection.toml"),
              "--out", str(kit)], ["make", "-C", str(kit), f"BUILD={kit / 'build'}", "sim"])
    for command in steps:
        result = subprocess.run(command, cwd=repo, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} failed:\n{result.stdout}\n{result.stderr}")
    libs = {p: binding.load(p, kit / "build", kit=kit) for p in ("f32", "f64")}
    return repo / "configs" / "projection.toml", libs


@pytest.fixture(scope="session")
def projection_build(repo, tmp_path_factory):
    """(kit folder, config path, {precision: loaded binding}) of build_projection_library."""
    root = tmp_path_factory.mktemp("projection") / "kit"
    try:
        config, libs = build_projection_library(repo, root)
    except RuntimeError as error:
        pytest.fail(str(error))
    return root, config, libs
