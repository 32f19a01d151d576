"""c_runtime/ (copied into the kit as generated/sim/): the build (generated/Makefile), the headers,
the RK4 integrator, the encoder path and the closed-loop batch runner, through the shared libraries."""
import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest

from codegen import sim_abi
from simulation import binding

PRECISIONS = ("f32", "f64")
CONTROLLERS = binding.CONTROLLERS
PAPER = "configs/paper.toml"


@pytest.fixture(scope="module")
def libs(c_build):
    return {p: binding.load(p) for p in PRECISIONS}


@pytest.fixture(scope="module")
def paper_runs(libs, repo):
    """The experiment of section 6 (10 s, encoders, paper.toml) for every controller and precision."""
    options = binding.sim_options_from_config(repo / PAPER)
    n = binding.steps_from_config(repo / PAPER)
    return {(p, c): libs[p].run(c, options, n) for p in PRECISIONS for c in CONTROLLERS}


STATIC = [f"libiwp_{c}_{p}.a" for c in CONTROLLERS for p in PRECISIONS]


def _includes(repo):
    return [f"-I{repo}/generated/{d}" for d in (*CONTROLLERS, "plant", "sim")]


# --- Build --------------------------------------------------------------------------------------

def test_build_produces_every_library(c_build):
    for name in ("libiwp_f32.so", "libiwp_f64.so", *STATIC):
        assert (c_build / name).is_file(), name


def _dry_run(repo, *extra):
    result = subprocess.run(["make", "-n", "-C", str(repo / "generated"), f"BUILD={repo / 'build'}", "all", "sim",
                             *extra],
                            capture_output=True, text=True, check=True)
    return [line for line in result.stdout.splitlines() if line.startswith(("cc ", "gcc ", "g++ ", "c++ ", "rm -f", "ar "))
            or " -c " in line or " -shared " in line]


def test_second_make_rebuilds_nothing(repo, c_build):
    assert _dry_run(repo) == []


def test_static_libraries_do_not_depend_on_c_runtime(repo, c_build):
    for name in ("iwp_runner.cpp", "iwp_sim.hpp", "iwp_runtime.h", "iwp_build_info.c"):
        commands = "\n".join(_dry_run(repo, "-W", str(repo / "generated/sim" / name)))
        assert "ar rcs" not in commands, (name, commands)
        assert "libiwp_f32.so" in commands and "libiwp_f64.so" in commands, (name, commands)


def test_a_controller_source_rebuilds_only_its_precision(repo, c_build):
    """... of the controllers: every library embeds the sources hash, so both relink."""
    commands = _dry_run(repo, "-W", str(repo / "generated/rac/iwp_rac_f32.c"))
    text = "\n".join(commands)
    assert "iwp_rac_f32.o" in text and "ar rcs" in text and "libiwp_rac_f32.a" in text and "libiwp_f32.so" in text
    assert not [c for c in commands if "_f64.o" in c and " -c " in c and "build_info" not in c], commands
    assert not [c for c in commands if "ar rcs" in c and "libiwp_rac_f32.a" not in c], commands


def test_clean_build_from_scratch(repo, tmp_path):
    """From an empty build folder, warning-free (-Werror), in parallel."""
    result = subprocess.run(["make", "-j2", "-C", str(repo / "generated"), f"BUILD={tmp_path}", "IWP_WERROR=-Werror", "all", "sim"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "warning" not in result.stderr
    for name in ("libiwp_f32.so", "libiwp_f64.so", *STATIC):
        assert (tmp_path / name).is_file()


def test_runtime_header_compiles_as_c99_and_cxx17(repo, tmp_path):
    """iwp_runtime.h as C99 with each IWP_PRECISION (none, 32, 64: the declarations each selects),
    and with iwp_sim.hpp as C++17 once with none (both precisions declared: the superset of the
    other two; an Eigen parse is ~7 s, so not three)."""
    (tmp_path / "t.c").write_text('#include "iwp_runtime.h"\n')
    (tmp_path / "t.cpp").write_text('#include "iwp_runtime.h"\n#include "iwp_sim.hpp"\n')
    c = ["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion",
         "-Wfloat-conversion", "-Wmissing-prototypes", "-Wshadow", "-Werror", "-fsyntax-only"]
    for flags in ([], ["-DIWP_PRECISION=32"], ["-DIWP_PRECISION=64"]):
        subprocess.run([*c, *flags, *_includes(repo), str(tmp_path / "t.c")], check=True)
    cxx = ["g++", "-std=c++17", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fsyntax-only", "-DEIGEN_NO_MALLOC",
           "-I/usr/include/eigen3"]
    subprocess.run([*cxx, *_includes(repo), str(tmp_path / "t.cpp")], check=True)


def test_header_declares_only_its_precision(repo, tmp_path):
    """With IWP_PRECISION=32 the f64 functions are not declared (calling one is an error)."""
    (tmp_path / "t.c").write_text('#include "iwp_runtime.h"\nint f(void);\nint f(void) { return iwp_f64_precision_bits(); }\n')
    result = subprocess.run(["gcc", "-std=c99", "-Werror", "-Wall", "-DIWP_PRECISION=32", "-fsyntax-only",
                             *_includes(repo), str(tmp_path / "t.c")], capture_output=True, text=True)
    assert result.returncode != 0 and "iwp_f64_precision_bits" in result.stderr


def test_no_heap_in_runner_or_controllers(c_build):
    if shutil.which("nm") is None:
        pytest.skip("nm not available")
    heap = {"malloc", "calloc", "realloc", "free", "_Znwm", "_Znam", "_ZdlPv", "_ZdaPv", "_ZdlPvm"}
    for obj in [c_build / "sim/runner_f32.o", c_build / "sim/runner_f64.o", *(c_build / name for name in STATIC)]:
        undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
        assert not heap & set(undefined), (obj, heap & set(undefined))


def test_precision_and_sources_hash(libs, repo):
    manifest = binding.read_manifest(repo / "generated")
    expected = binding.sources_hash(repo / "generated", manifest["hashed_sources"])
    for p, lib in libs.items():
        bits = getattr(lib._dll, f"iwp_{p}_precision_bits")
        bits.restype = ctypes.c_int
        assert bits() == (32 if p == "f32" else 64)
        assert lib.sources_hash == expected


# --- RK4 and the plant -----------------------------------------------------------------------------

def _free_swing(lib, substeps, period=0.02, n=100):
    """The plant alone: a PID with every gain 1e-12 applies |tau| ~ 1e-11 V."""
    params = lib.params("pid", kp=1e-12, kd=1e-12, ki=0.0, alpha=1e-12, period=period,
                        velocity_cutoff_hz=0.25 / period)  # below Nyquist; unused with ideal measurement
    options = dict(binding.sim_options_from_config(PAPER, ideal=True), x0=(math.pi - 1.0, 0.0, 0.0, 5.0),
                   period=period, substeps=substeps)
    log = lib.run("pid", options, n, params=params)
    assert np.abs(log["tau"]).max() < 1e-10
    return log, options


def test_rk4_error_falls_by_16_when_substeps_double(libs):
    lib = libs["f64"]
    x = {s: np.hstack([_free_swing(lib, s)[0][k] for k in ("q", "dq")]) for s in (2, 4, 8, 16)}
    for coarse, mid, fine in ((2, 4, 8), (4, 8, 16)):
        ratio = np.abs(x[coarse] - x[mid]).max() / np.abs(x[mid] - x[fine]).max()
        assert 14.5 < ratio < 17.0, (coarse, ratio)


def test_runner_integrates_exactly_classic_rk4_with_zoh(libs):
    """The runner's trajectory equals a Python RK4 over the C derivative with the logged tau held."""
    lib = libs["f64"]
    substeps = 3
    log, options = _free_swing(lib, substeps, n=50)
    theta, g, h = np.array(options["theta"]), options["gravity"], options["period"] / substeps

    def f(state, tau):
        return lib.plant_derivative(theta, g, state, tau)

    x = np.array(options["x0"])
    for k in range(50):
        assert np.allclose(np.r_[log["q"][k], log["dq"][k]], x, rtol=0, atol=1e-12), k
        tau = log["tau"][k]
        for _ in range(substeps):
            k1 = f(x, tau)
            k2 = f(x + h / 2 * k1, tau)
            k3 = f(x + h / 2 * k2, tau)
            k4 = f(x + h * k3, tau)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_plant_hangs_at_rest(libs):
    lib = libs["f64"]
    theta = binding.sim_options_from_config(PAPER)["theta"]
    assert np.allclose(lib.plant_derivative(theta, 9.81, [math.pi, 0, 0, 0], 0.0), 0, atol=1e-12)
    # the voltage accelerates the wheel relative to the pendulum, and the pendulum the other way
    xdot = lib.plant_derivative(theta, 9.81, [math.pi, 0, 0, 0], 1.0)
    assert xdot[3] > 0 > xdot[2]


# --- The closed loop ---------------------------------------------------------------------------------

@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_paper_run_is_finite_and_bounded(paper_runs, precision, controller):
    log = paper_runs[precision, controller]
    n = 10_000
    assert log["t"].shape == (n,) and log["q"].shape == (n, 2) and log["dq"].shape == (n, 2)
    for key in ("t", "q", "dq", "qd", "y", "tau", "adaptive"):
        assert np.all(np.isfinite(log[key])), key
    assert np.allclose(log["t"], np.arange(n) * 1e-3, rtol=0, atol=1e-12)
    assert np.abs(log["tau"]).max() <= 10.0
    assert np.abs(log["dq"][:, 1]).max() < 1000.0  # 10 V against theta3 = 0.0119 saturates near 840 rad/s
    assert np.abs(log["y"]).max() < 1.0
    assert not np.any(log["status"] & binding.FAULT_MASK)
    assert np.allclose(log["y"], log["qd"] - log["q"][:, 0], rtol=0, atol=1e-12)


def test_paper_run_tracks_as_the_paper_reports(paper_runs):
    """e1 RMS over 5..10 s: PID near Table 2's 0.0809, which paper-fit was fitted to (so the band
    checks the kit's libraries reproduce the fit, in both precisions, not the paper's rig); the
    adaptive and model-based controllers at least four times below it."""
    rms = {key: float(np.sqrt(np.mean(log["y"][5000:] ** 2))) for key, log in paper_runs.items()}
    for p in PRECISIONS:
        assert 0.06 < rms[p, "pid"] < 0.1, rms
        for c in ("model_based", "rac", "nnc"):
            assert rms[p, c] < rms[p, "pid"] / 4, rms
        for c in CONTROLLERS:
            assert abs(rms["f32", c] - rms["f64", c]) < 0.05 * rms["f64", c] + 1e-4, rms


def test_adaptive_log_holds_the_estimates_before_each_update(libs, repo):
    lib = libs["f64"]
    options = binding.sim_options_from_config(repo / PAPER, ideal=True)
    for controller in ("pid", "rac", "nnc"):
        params = lib.params("rac", theta_hat0=[0.3, 0.01, 0.02, 2.0]) if controller == "rac" else None
        log = lib.run(controller, options, 3, params=params)
        ctl = lib.controller(controller, params)
        assert np.array_equal(log["adaptive"][0], ctl.adaptive())
        x = options["x0"]
        tau, status, _ = ctl.step_full([x[0], x[2], x[3], *ctl.reference(0.0)])
        assert tau == log["tau"][0] and status == log["status"][0]
        assert np.array_equal(log["adaptive"][1], ctl.adaptive())
    assert lib.run("model_based", options, 3)["adaptive"].shape == (3, 0)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_encoder_path_matches_stepping_by_hand(libs, precision):
    """ideal_measurement = 0: the controller gets the quantised angles through _step(q1m, q2m, t)."""
    lib = libs[precision]
    options = dict(binding.sim_options_from_config(PAPER, ideal=False), x0=(math.pi + 0.01, 0.3, 0.0, 0.0),
                   encoder_phase=(0.25, 0.5))
    log = lib.run("rac", options, 1)
    ctl = lib.controller("rac")
    q1m = lib.encoder(options["x0"][0], options["pendulum_counts"], 0.25)
    q2m = lib.encoder(options["x0"][1], options["wheel_counts"], 0.5)
    assert q1m != options["x0"][0]
    tau, status, out = ctl.step(q1m, q2m, 0.0)
    assert tau == log["tau"][0] and status == log["status"][0]
    assert out["x"][3] == log["qd"][0]


def test_ideal_and_encoder_runs_differ_but_agree_roughly(libs):
    lib = libs["f64"]
    ideal = lib.run("pid", binding.sim_options_from_config(PAPER, ideal=True), 2000)
    measured = lib.run("pid", binding.sim_options_from_config(PAPER, ideal=False), 2000)
    assert not np.array_equal(ideal["tau"], measured["tau"])
    assert np.abs(ideal["q"][:, 0] - measured["q"][:, 0]).max() < 0.05


def test_a_fault_applies_zero_volts_and_the_run_goes_on(libs):
    """An encoder step above max_wheel_speed x T is a fault: tau = 0 for that period, no stop.
    (5 rad/s: the lowest limit _check_params accepts is one wheel count per period, pi rad/s.)"""
    lib = libs["f64"]
    params = lib.params("pid", max_wheel_speed=5.0)
    options = dict(binding.sim_options_from_config(PAPER, ideal=False), x0=(math.pi + 0.1, 0.0, 0.0, 50.0))
    log = lib.run("pid", options, 500, params=params)
    faults = (log["status"] & binding.FAULT_ENCODER_JUMP) != 0
    assert faults[1] and faults.any() and not faults.all()
    assert np.all(log["tau"][faults] == 0.0)
    assert np.all(np.isfinite(log["q"]))


# --- The C entry points' own validation -----------------------------------------------------------

def _c_run(lib, controller, options, n, params=None, log=True):
    kind = lib.kind(controller)
    params = lib.default_params(controller) if params is None else params
    sim_log = binding.SimLog()  # every pointer NULL: nothing is logged
    return kind.run(ctypes.byref(options) if options is not None else None, ctypes.byref(params), n,
                    ctypes.byref(sim_log) if log else None)


def _c_options(**changes):
    opt = binding.make_sim_options(binding.sim_options_from_config(PAPER))
    for key, value in changes.items():
        if isinstance(value, tuple):
            getattr(opt, key)[:] = value
        else:
            setattr(opt, key, value)
    return opt


@pytest.mark.parametrize("precision", PRECISIONS)
def test_c_run_validates_its_options(libs, precision):
    lib = libs[precision]
    nan = float("nan")
    assert _c_run(lib, "nnc", _c_options(), 100) == 100  # a NULL log pointer skips that signal
    assert _c_run(lib, "nnc", _c_options(), 0) == 0
    bad = [dict(substeps=0), dict(period=0.0), dict(period=-1e-3), dict(period=nan), dict(period=math.inf),
           dict(theta=(0.377, nan, 0.0119, 2.356, 0.00754)), dict(x0=(math.pi, 0.0, math.inf, 0.0)),
           dict(pendulum_counts=0.5), dict(wheel_counts=0.0), dict(encoder_phase=(1.0, 0.0)), dict(gravity=nan)]
    for change in bad:
        assert _c_run(lib, "rac", _c_options(**change), 10) == binding.RUN_BAD_OPTIONS, change
    assert _c_run(lib, "rac", _c_options(), -1) == binding.RUN_BAD_OPTIONS
    assert _c_run(lib, "rac", None, 10) == binding.RUN_BAD_OPTIONS
    assert _c_run(lib, "rac", _c_options(), 10, log=False) == binding.RUN_BAD_OPTIONS
    # counts are not needed with ideal measurement
    assert _c_run(lib, "rac", _c_options(ideal_measurement=1, pendulum_counts=0.0, wheel_counts=0.0), 10) == 10
    params = lib.params("rac", kp=-1.0)
    assert _c_run(lib, "rac", _c_options(), 10, params=params) == binding.RUN_BAD_PARAMS


def _violations(rule):
    """Values a sim_abi.OptionRule refuses: with encoders, and (only where it binds) without."""
    out = [(float("nan"), rule.finite), (math.inf, rule.finite)]
    if rule.low is not None:
        out.append((rule.low if not rule.low_inclusive else rule.low - 0.5, not rule.encoders_only))
    if rule.high is not None:
        out.append((rule.high if not rule.high_inclusive else rule.high + 0.5, not rule.encoders_only))
    return out


def test_python_and_c_refuse_the_same_options_by_the_one_rule_table(libs):
    """Every value codegen/sim_abi.py's rules refuse is refused by make_sim_options and by the
    C++ simulator (IWP_SIM_OPTIONS_VALID), with encoders; without them exactly those whose rule
    binds every run are, in both."""
    lib = libs["f64"]
    for key, entries, rule_name in sim_abi.REAL_OPTIONS:
        for value, binds_ideal in _violations(sim_abi.OPTION_RULES[rule_name]):
            for ideal in (0, 1):
                base = binding.sim_options_from_config(PAPER, ideal=bool(ideal))
                bad = tuple([value] + list(base[key][1:])) if entries else value
                refused = ideal == 0 or binds_ideal
                try:
                    binding.make_sim_options({**base, key: bad})
                    python_refused = False
                except ValueError as error:
                    python_refused = True
                    assert key in str(error)
                c_code = _c_run(lib, "pid", _c_options(ideal_measurement=ideal, **{key: bad}), 3)
                assert python_refused == refused and (c_code == binding.RUN_BAD_OPTIONS) == refused, \
                    (key, value, ideal, python_refused, c_code)


@pytest.mark.parametrize("target,override,message", [
    ("all", "CC=/nonexistent/gcc", "C compiler '/nonexistent/gcc' not found: install build-essential"),
    ("sim", "CC=/nonexistent/gcc", "C compiler '/nonexistent/gcc' not found: install build-essential"),
    ("sim", "CXX=/nonexistent/g++", "C++ compiler '/nonexistent/g++' not found: install build-essential"),
    ("sim", "EIGEN_INCLUDE=/nonexistent/eigen3", "Eigen not found in /nonexistent/eigen3: install libeigen3-dev"),
])
def test_a_missing_toolchain_is_a_clear_error(repo, tmp_path, target, override, message):
    result = subprocess.run(["make", "-s", "-C", str(repo / "generated"), f"BUILD={tmp_path}", target, override],
                            capture_output=True, text=True)
    assert result.returncode != 0
    assert message in result.stderr
    assert not any(tmp_path.iterdir()), "nothing is built without the toolchain"
