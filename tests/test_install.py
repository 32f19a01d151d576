"""A new user's workflow, end to end: pip-install the package (not editable) into a fresh venv,
`iwp generate --config paper --out <kit>` from an unrelated directory, build the kit with its
Makefile and with CMake (standalone, and through add_subdirectory from an outside project), run the
examples and check their e1 RMS against `iwp experiment --kit <kit>` in that venv.

The fresh venv has no pip and no packages of its own: a .pth file lends it the test venv's
site-packages for the dependencies (sympy, casadi, ...), so nothing is downloaded, and the test
venv's pip installs this repository's wheel into it with --no-index --no-build-isolation (the
build backend, setuptools and wheel, comes from the test extras). The package itself is built
from a copy of the sources, so the repository's own build/ is not touched, and everything runs
with the copy deleted and from a directory that is neither.
"""
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from codegen import examples
from simulation import experiment

from test_kit import PREFIXES, parse_example_output

PACKAGE_SOURCES = ("pyproject.toml", "README.md", "LICENSE", "derive", "codegen", "simulation", "app", "configs",
                   "c_runtime")
TOOLS = ("gcc", "g++", "make", "cmake")

pytestmark = pytest.mark.skipif(any(shutil.which(t) is None for t in TOOLS),
                                reason=f"{', '.join(TOOLS)} are required (make setup installs them)")


def _run(args, **kwargs):
    result = subprocess.run([str(a) for a in args], capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{' '.join(map(str, args))}:\n{result.stdout}\n{result.stderr}"
    return result.stdout


def _fresh_venv(tmp_path):
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    python = venv / "bin" / "python"
    purelib = _run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).strip()
    (tmp_path / "venv" / purelib.split(str(venv) + "/", 1)[1] / "_iwp_test_deps.pth").write_text(
        sysconfig.get_paths()["purelib"] + "\n")
    return venv, python


def _examples(folder, name):
    return {p: parse_example_output(_run([folder / name.format(p)])) for p in PREFIXES}


class Install:
    """The installed package: venv, its python, the environment of a user's shell (PATH on the
    venv, a user cache of its own), a directory outside everything, the kit it generated."""

    def __init__(self, root, venv, python, env, elsewhere, kit):
        self.root, self.venv, self.python, self.env, self.elsewhere, self.kit = root, venv, python, env, elsewhere, kit

    def iwp(self, *args, expect=0):
        result = subprocess.run(["iwp", *map(str, args)], capture_output=True, text=True, cwd=self.elsewhere,
                                env=self.env)
        assert result.returncode == expect, f"iwp {' '.join(map(str, args))}:\n{result.stdout}\n{result.stderr}"
        return result

    def python_run(self, script, *args):
        return _run([self.python, "-c", script, *args], cwd=self.elsewhere, env=self.env)


@pytest.fixture(scope="module")
def install(repo, tmp_path_factory):
    """pip install (not editable) of a copy of the sources into a fresh venv, the copy deleted;
    `iwp generate --config paper` from an unrelated directory into <root>/firmware/iwp."""
    tmp_path = tmp_path_factory.mktemp("install")
    source = tmp_path / "source"
    source.mkdir()
    for name in PACKAGE_SOURCES:
        if (repo / name).is_dir():
            shutil.copytree(repo / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(repo / name, source / name)
    venv, python = _fresh_venv(tmp_path)
    _run([sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-index", "--no-build-isolation",
          source])
    shutil.rmtree(source)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("IWP_", "PYTHON"))}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), PATH=f"{venv / 'bin'}{os.pathsep}{env['PATH']}")
    kit = tmp_path / "firmware" / "iwp"
    installed = Install(tmp_path, venv, python, env, elsewhere, kit)
    installed.iwp("generate", "--config", "paper", "--out", kit)
    return installed


def test_pip_install_generate_anywhere_build_with_make_and_cmake_and_simulate(repo, install):
    tmp_path, python, env, elsewhere, kit = install.root, install.python, install.env, install.elsewhere, install.kit
    where = _run([python, "-c", "import codegen; print(codegen.__file__)"], cwd=elsewhere, env=env)
    assert where.startswith(str(install.venv)), where  # the installed copy, not the repository
    assert list((tmp_path / "xdg" / "iwp-codegen" / "derive").glob("*.pkl")), "the derive cache is the user's"
    assert not list(install.venv.rglob(".cache")), "nothing is cached inside the installed package"
    committed = {p.relative_to(repo / "generated"): p.read_bytes() for p in (repo / "generated").rglob("*")
                 if p.is_file()}
    fresh = {p.relative_to(kit): p.read_bytes() for p in kit.rglob("*") if p.is_file() and "build" not in p.parts}
    assert fresh == committed, "the installed package generates other files than the committed generated/"

    # make: C alone for the libraries and the examples; then the simulator for the binding
    _run(["make", "-j2", "-C", kit, "all", "examples", "CXX=/nonexistent/g++", "IWP_WERROR=-Werror"], cwd=elsewhere)
    by_make = {p: parse_example_output(out) for p, out in
               zip(PREFIXES, re.split(r"(?m)^(?=iwp_\w+_example: )",
                                      _run(["make", "-s", "-C", kit, "run-examples"], cwd=elsewhere))[1:])}
    assert list(by_make) == PREFIXES and by_make == _examples(kit / "build" / "examples", "{}_example")
    _run(["make", "-j2", "-C", kit, "sim"], cwd=elsewhere)

    # CMake, standalone, with the simulator: the same examples' output, a library the binding accepts
    standalone = tmp_path / "cmake-standalone"
    _run(["cmake", "-S", kit, "-B", standalone, "-DIWP_BUILD_SIMULATOR=ON"], cwd=elsewhere)
    _run(["cmake", "--build", standalone, "-j2"], cwd=elsewhere)
    _run(["ctest", "--test-dir", standalone], cwd=elsewhere)
    assert _examples(standalone, "{}_example") == by_make

    # CMake, add_subdirectory from an outside project: the README's snippet against iwp::rac_f32
    outside = tmp_path / "outside"
    outside.mkdir()
    snippet = examples.snippet((kit / "examples/iwp_rac_f32_example.c").read_text())
    (outside / "firmware.c").write_text(snippet)
    (outside / "board.c").write_text(BOARD_C)
    (outside / "CMakeLists.txt").write_text(OUTSIDE_CMAKE.format(kit=kit))
    _run(["cmake", "-S", outside, "-B", outside / "build", "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"], cwd=elsewhere)
    _run(["cmake", "--build", outside / "build"], cwd=elsewhere)
    assert _run([outside / "build" / "app"]).strip() == "ok: 100 ticks"
    commands = json.loads((outside / "build" / "compile_commands.json").read_text())
    own = [c["command"] for c in commands if c["file"].endswith(("firmware.c", "board.c"))]
    assert len(own) == 2 and all(flag in c for c in own for flag in ("-ffp-contract=off", "-fno-fast-math"))
    assert not (outside / "build" / "iwp" / "iwp_rac_f32_example").exists(), "no examples in a subproject"

    # the experiment through the installed package on the kit's libraries (make's and CMake's)
    _run(["iwp", "experiment", "--kit", kit, "--runs", "1", "--out",
          elsewhere / "results"], cwd=elsewhere, env=env)
    rows = {r.split(",")[1]: r.split(",") for r in (elsewhere / "results/results.csv").read_text().splitlines()
            if r.startswith("run,")}
    # the examples step _step_counts (the embed API), the experiment the float _step: the same e1
    # RMS within 1 %, as tests/test_kit.py's matching run states (the integer reference phase and
    # the count differences round otherwise than the float time and angles)
    for name in experiment.CONTROLLERS:
        assert float(rows[name][3]) == pytest.approx(by_make[f'iwp_{name}_f64'][0], rel=1e-2), name
    exact = _run([python, "-c", EXACT_CHECK, kit, standalone], cwd=elsewhere, env=env)
    for line in exact.splitlines():
        prefix, e1, faults = line.split()  # make's and CMake's libraries agree exactly (EXACT_CHECK)
        assert float(e1) == pytest.approx(by_make[prefix][0], rel=1e-2) and int(faults) == by_make[prefix][1], line


# The e1 RMS of run 1, summed in time order as the example mains do, for both precisions, on the
# Makefile's and on CMake's libraries (the binding checks both against the kit's sources), which
# must agree to the bit; the examples' own _step_counts loop agrees within 1 % (tests/test_kit.py).
EXACT_CHECK = """
import math, sys
from codegen import run_protocol as runs
from simulation import binding, experiment
kit, cmake_build = sys.argv[1], sys.argv[2]
for precision in ("f32", "f64"):
    seen = set()
    for build in (None, cmake_build):
        lib = binding.load(precision, build, kit=kit)
        exp = experiment.run_experiment(kit + "/config.toml", runs=1, precision=precision, lib=lib)
        for name in lib.controllers:  # the kit's (an installed package has no checkout's generated/)
            (run,) = exp.results[name]
            y = run.log["y"][runs.in_window(run.log["t"])]
            total = 0.0
            for v in y:
                total += float(v) * float(v)
            seen.add(f"iwp_{name}_{precision} {math.sqrt(total / len(y))!r} {run.faults}")
    assert len(seen) == len(lib.controllers), seen  # make's and CMake's libraries agree
    print("\\n".join(sorted(seen)))
"""

BOARD_C = """#include <stdio.h>
#include "iwp_rac_f32.h"

int controller_setup(void);
void controller_tick(void);
void board_read_counters(int32_t *pendulum_count, int32_t *wheel_count);
uint32_t board_period_count(void);
void board_write_voltage(float volts);

static uint32_t ticks;
static float voltage;

void board_read_counters(int32_t *pendulum_count, int32_t *wheel_count)
{
  *pendulum_count = 2000;  /* hanging: half a revolution of the 4000-count encoder from upright */
  *wheel_count = 0;
}

uint32_t board_period_count(void)
{
  return ticks;
}

void board_write_voltage(float volts)
{
  voltage = volts;
}

int main(void)
{
  if (controller_setup() != 0) {
    return 1;
  }
  for (ticks = 1u; ticks <= 100u; ++ticks) {
    controller_tick();
  }
  printf("ok: %u ticks\\n", (unsigned)(ticks - 1u));
  return voltage == voltage ? 0 : 2;  /* a finite voltage */
}
"""

OUTSIDE_CMAKE = """cmake_minimum_required(VERSION 3.16)
project(outside_firmware C)
add_subdirectory({kit} iwp)
add_executable(app firmware.c board.c)
target_link_libraries(app PRIVATE iwp::rac_f32)
"""


@pytest.fixture(scope="module")
def simulating(install):
    """The install, its kit's simulator built (`make -C kit sim`, a no-op when built)."""
    _run(["make", "-s", "-j2", "-C", install.kit, "sim"], cwd=install.elsewhere)
    return install


def test_the_wheel_carries_the_data_files(install):
    data = install.python_run("from codegen import resources; print(resources.C_RUNTIME_DIR); "
                              "print(resources.CONFIGS_DIR)").split()
    c_runtime, configs = (Path(p) for p in data)
    assert str(c_runtime).startswith(str(install.venv)) and not c_runtime.is_symlink()
    for name in ("target/mps2_an386.ld", "target/startup.c", "fuzz/known_open.txt", "fuzz/fuzz_controller.c"):
        assert (c_runtime / name).is_file(), name
    assert (configs / "sweeps" / "robustness.toml").is_file()


def test_every_subcommand_from_the_install(simulating):
    """Each subcommand of `iwp --help`, run as a user would from a directory outside the repository."""
    i, kit, here = simulating, simulating.kit, simulating.elsewhere
    commands = re.search(r"\{([a-z,]+)\}", i.iwp("--help").stdout).group(1).split(",")
    assert set(commands) == set(COMMANDS), commands  # a new subcommand needs its line here
    for name in commands:
        helped = i.iwp(name, "--help").stdout
        assert "example:" in helped and f"iwp {name}" in helped.split("example:")[1], name
    assert "paper" in i.iwp("configs").stdout and "robustness" in i.iwp("configs").stdout
    assert "(46)" in i.iwp("stability", "--config", "paper").stdout
    i.iwp("report", "--out", here / "report.md")
    assert "| (39) |" in (here / "report.md").read_text() or "(39)" in (here / "report.md").read_text()
    i.iwp("excite", "--config", "paper", "--out", here / "exc", "--kit", kit)
    i.iwp("record", "--config", "heavy-wheel", "--excitation", here / "exc" / "excitation.csv", "--out",
          here / "rig.csv", "--kit", kit)
    out = i.iwp("identify", "--log", here / "rig.csv", "--config", "paper", "--out", here / "ident" / "plant.toml",
                "--kit", kit).stdout
    assert "replay NRMSE" in out and (here / "ident" / "plant_fit.png").is_file()
    out = i.iwp("sweep", "--config", "robustness", "--runs", "2", "--out", here / "sweep", "--kit", kit,
                "--no-progress").stdout
    assert (here / "sweep" / "sweep.md").is_file() and "tracked" in out
    # a misspelt option or config name: advice, not a traceback
    assert "did you mean --config" in i.iwp("stability", "--confg", "paper", expect=2).stderr
    assert "did you mean 'paper'" in i.iwp("stability", "--config", "papr", expect=2).stderr


COMMANDS = ("generate", "report", "stability", "configs", "experiment", "excite", "record", "identify", "sweep")


def test_without_kit_a_kit_is_built_once_into_the_user_cache(simulating):
    """No --kit and no checkout: the kit of the config is generated and built into the user
    cache on first use, announced on stderr, and reused."""
    i, here = simulating, simulating.elsewhere
    first = i.iwp("excite", "--config", "paper", "--out", here / "exc-cache")
    assert "building the kit of" in first.stderr and "pass --kit DIR" in first.stderr
    kits = list((i.root / "xdg" / "iwp-codegen" / "kits").glob("paper-*/manifest.json"))
    assert len(kits) == 1
    again = i.iwp("record", "--config", "paper", "--excitation", here / "exc-cache" / "excitation.csv", "--out",
                  here / "rig-cache.csv")
    assert "building" not in again.stderr and (here / "rig-cache.csv").is_file()
    i.iwp("excite", "--config", "paper", "--out", here / "exc-kit", "--kit", i.kit)  # the same sources
    assert (here / "exc-cache" / "excitation.csv").read_bytes() == (here / "exc-kit" / "excitation.csv").read_bytes()


BLOCKED_RUN = """
import sys
for name in sys.argv[1].split(","):
    sys.modules[name] = None  # import raises ModuleNotFoundError: as if not installed
from app import cli
sys.exit(cli.main(sys.argv[2:]))
"""


def test_the_base_install_generates_c_without_the_study_extras(install):
    """Without matplotlib, tqdm, pyarrow or Dask (the [sim] and [study] extras) generate works; a
    command that needs them says which extra to install."""
    extras = "matplotlib,tqdm,pyarrow,dask,distributed"
    out = install.root / "base-kit"
    result = subprocess.run([install.python, "-c", BLOCKED_RUN, extras, "generate", "--config", "paper", "--out",
                             out, "--quiet"], capture_output=True, text=True, cwd=install.elsewhere, env=install.env)
    assert result.returncode == 0, result.stderr
    assert (out / "manifest.json").read_bytes() == (install.kit / "manifest.json").read_bytes()
    result = subprocess.run([install.python, "-c", BLOCKED_RUN, extras, "experiment", "--kit", install.kit, "--runs",
                             "1", "--out", install.root / "no-results"], capture_output=True, text=True,
                            cwd=install.elsewhere, env=install.env)
    assert result.returncode == 4 and "pip install 'iwp-codegen[sim]'" in result.stderr, result.stderr
    metadata = install.python_run("from importlib import metadata; print('\\n'.join(metadata.requires('iwp-codegen')))")
    base = [r for r in metadata.splitlines() if "extra ==" not in r]
    assert not any(r.startswith(("matplotlib", "tqdm", "pyarrow", "distributed", "dask")) for r in base), base
    assert any(r.startswith("matplotlib") and 'extra == "sim"' in r for r in metadata.splitlines())


NUMPY_ONLY_RUN = """
import json, sys
for name in ("sympy", "casadi", "jinja2", "pydantic", "mpmath", "matplotlib", "tqdm", "scipy"):
    sys.modules[name] = None
from simulation import binding
lib = binding.load("f64", kit=sys.argv[1])
log = lib.run("rac", json.loads(sys.argv[2]), 2000)
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("derive", "sympy", "casadi", "pydantic") and sys.modules[m])
print(len(log["t"]), float(abs(log["y"]).max()), heavy)
"""


def test_running_a_kit_through_the_binding_needs_numpy_only(simulating):
    options = json.loads(simulating.python_run(
        "import json, sys\nfrom simulation import binding\n"
        "o = binding.sim_options_from_config(sys.argv[1] + '/config.toml')\n"
        "print(json.dumps({k: list(v) if isinstance(v, tuple) else v for k, v in o.items()}))", simulating.kit))
    n, peak, heavy = simulating.python_run(NUMPY_ONLY_RUN, simulating.kit, json.dumps(options)).split(" ", 2)
    assert int(n) == 2000 and float(peak) < 1.0 and heavy.strip() == "[]"
