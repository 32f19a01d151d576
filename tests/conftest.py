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


def build_projection_library(repo, root):
    """configs/projection.toml (the projection on, beyond the paper) generated and built in root, a
    copy of the repository's configs/ and c_runtime/: (config path, {precision: loaded binding});
    RuntimeError with the tool's output if a step fails."""
    import shutil
    import subprocess
    import sys
    from simulation import binding
    for folder in ("configs", "c_runtime"):
        shutil.copytree(repo / folder, root / folder)
    steps = ([sys.executable, "-m", "codegen.cli", "generate", "--config", "configs/projection.toml", "--out",
              "generated"], ["make", "-C", str(root / "generated"), f"BUILD={root / 'build'}"])
    for command in steps:
        result = subprocess.run(command, cwd=root, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} failed:\n{result.stdout}\n{result.stderr}")
    config = root / "configs" / "projection.toml"
    return config, {p: binding.load(p, root / "build", root=root, config=config) for p in ("f32", "f64")}


@pytest.fixture(scope="session")
def projection_build(repo, tmp_path_factory):
    """(root, config path, {precision: loaded binding}) of build_projection_library."""
    root = tmp_path_factory.mktemp("projection") / "root"
    try:
        config, libs = build_projection_library(repo, root)
    except RuntimeError as error:
        pytest.fail(str(error))
    return root, config, libs
