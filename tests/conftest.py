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
