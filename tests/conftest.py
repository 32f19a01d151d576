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
    """The C libraries in build/, built once per session by `make -C generated` (a no-op when they
    are up to date); the build directory."""
    import subprocess
    build = repo / "build"
    result = subprocess.run(["make", "-C", str(repo / "generated"), f"BUILD={build}"], capture_output=True,
                            text=True)
    if result.returncode != 0:
        pytest.fail(f"make -C generated failed:\n{result.stdout}\n{result.stderr}")
    return build


@pytest.fixture(scope="session")
def projection_build(repo, tmp_path_factory):
    """configs/projection.toml (the projection on, beyond the paper) generated and built in a copy of
    the repository's configs/ and c_runtime/: (root, config path, {precision: loaded binding})."""
    import shutil
    import subprocess
    import sys
    from simulation import binding
    root = tmp_path_factory.mktemp("projection") / "root"
    for folder in ("configs", "c_runtime"):
        shutil.copytree(repo / folder, root / folder)
    generate = subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--config", "configs/projection.toml",
                               "--out", "generated"], cwd=root, capture_output=True,
                              text=True)
    if generate.returncode != 0:
        pytest.fail(f"generate from configs/projection.toml failed:\n{generate.stdout}\n{generate.stderr}")
    build = subprocess.run(["make", "-C", str(root / "generated"), f"BUILD={root / 'build'}"], capture_output=True,
                           text=True)
    if build.returncode != 0:
        pytest.fail(f"make -C generated failed:\n{build.stdout}\n{build.stderr}")
    config = root / "configs" / "projection.toml"
    libs = {p: binding.load(p, root / "build", root=root, config=config) for p in ("f32", "f64")}
    return root, config, libs
