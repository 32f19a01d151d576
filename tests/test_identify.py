"""Identification (issue 14): the regressor from derive/, the filter, the open-loop replay, the
excitation, and `iwp identify` on logs the project's own simulator records with the measurement
chain (4000/2000-count encoders, raw counts, no low-pass)."""
import math
import re
import subprocess

import numpy as np
import pytest
import sympy as sp

from app import cli
from codegen import config as config_module
from derive import identification, model
from derive.symbols import ddq1, ddq2, phi, tau
from simulation import binding, excite, identify, identify_results, open_loop, rig_log

CONFIGS = {"paper-fit": "configs/paper.toml", "heavy-wheel": "configs/heavy-wheel.toml"}
PHASE = (0.37, 0.61)           # encoder count edges off the true zero, as on a rig
TOLERANCE = (0.02, 0.05, 0.05, 0.02, 0.02)   # theta1..theta5; theta2, theta3 are the frictions
COUNTS = (4000, 2000)


def _within(theta, truth):
    return [abs(a / b - 1) <= tol for a, b, tol in zip(theta, truth, TOLERANCE)]


# --- derive: the regressor -------------------------------------------------------------------

def test_regressor_times_phi_is_the_model():
    assert identification.regressor_residual() == sp.zeros(2, 1)
    assert identification.parts_residual() == sp.zeros(2, 5)


def test_regressor_holds_on_the_accelerations_of_eq2():
    """Y phi = [0, tau] when q'' is (2)'s, a check through a second route of derive/."""
    acc = model.eq2_accelerations()
    lhs = identification.eq1_regressor().subs({ddq1: acc[0], ddq2: acc[1]}) * sp.Matrix(phi)
    assert (lhs - sp.Matrix([0, tau])).applyfunc(sp.simplify) == sp.zeros(2, 1)


def test_input_row_and_unexcited_parameters():
    assert identification.input_row() == 1
    assert identification.unexcited_parameters("pendulum") == (0, 2, 3)   # phi1, phi3, phi4
    assert identification.unexcited_parameters("wheel") == (4,)           # phi5


# --- the filter ------------------------------------------------------------------------------

def test_filter_matches_the_continuous_filter():
    lam, period, w = 20.0, 1e-3, 8.0
    svf = identify.StateVariableFilter(lam, period)
    t = period * np.arange(8000)
    outputs = svf.run(np.sin(w * t)[:, None], "first")
    h = lam ** 3 / (1j * w + lam) ** 3
    late = t > 2.0
    for power, out in enumerate(outputs):
        exact = np.imag((1j * w) ** power * h * np.exp(1j * w * t))
        assert np.max(np.abs(out[late, 0] - exact[late])) < 1e-5 * w ** power
    step = svf.run(np.r_[0.0, np.ones(t.size - 1)][:, None], "zero")[0][:, 0]
    x = lam * (t - period)
    exact = np.where(t >= period, 1 - np.exp(-x) * (1 + x + x * x / 2), 0.0)
    assert np.max(np.abs(step - exact)) < 1e-12  # exact for a held input


def test_fft_filter_equals_the_recurrence():
    svf = identify.StateVariableFilter(20.0, 1e-3)
    u = np.cumsum(np.random.default_rng(0).standard_normal((3000, 3)), axis=0) * 0.01 + 3.0
    for hold in ("first", "zero"):
        for a, b in zip(svf.run(u, hold), svf.run_recurrence(u, hold)):
            assert np.max(np.abs(a - b)) <= 1e-11 * np.max(np.abs(b))


# --- the open-loop replay --------------------------------------------------------------------

def test_replay_is_the_plant_under_zoh(c_build):
    lib = binding.load("f64")
    theta = (0.377, 0.005, 0.0119, 2.356, 0.00754)
    taus = np.sin(np.arange(50) * 0.3)
    out = open_loop.replay(theta, taus, period=1e-3, x0=(3.0, 0.1, 0.2, -1.0), counts=COUNTS, phase=PHASE)
    x = np.array([3.0, 0.1, 0.2, -1.0])
    h = 1e-4
    for k, u in enumerate(taus):
        assert np.allclose(out["q"][k], x[:2], rtol=0, atol=1e-13)
        assert out["qm"][k, 0] == lib.encoder(x[0], COUNTS[0], PHASE[0])
        assert out["qm"][k, 1] == lib.encoder(x[1], COUNTS[1], PHASE[1])
        for _ in range(10):  # RK4 with 10 sub-steps, as iwp_sim.hpp
            f = lambda y: lib.plant_derivative(theta, 9.81, y, u)  # noqa: E731
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_replay_refuses_non_finite_input(c_build):
    with pytest.raises(ValueError, match="tau: expected finite"):
        open_loop.replay((0.377, 0.005, 0.0119, 2.356, 0.00754), [0.0, math.nan], period=1e-3,
                         x0=open_loop.hanging())


# --- the excitation and the logs -------------------------------------------------------------

@pytest.fixture(scope="module")
def recorded(c_build, repo, tmp_path_factory):
    """Per plant set: (config, excitation, folder, count log) from `iwp excite` and the simulated rig."""
    out = {}
    for name, path in CONFIGS.items():
        folder = tmp_path_factory.mktemp(name)
        assert cli.main(["excite", "--config", str(repo / path), "--out", str(folder / "exc")]) == 0
        cfg = config_module.load_config(repo / path)
        log = excite.record_simulated(cfg, folder / "exc" / "excitation.csv", folder / "log.csv", phase=PHASE)
        out[name] = (cfg, excite.read_plan(folder / "exc" / "excitation.csv"), folder, log)
    return out


@pytest.mark.parametrize("name", CONFIGS)
def test_excitation_within_saturation_and_swing(recorded, name):
    cfg, (t, u), folder, _ = recorded[name]
    assert np.max(np.abs(u)) <= excite.SATURATION_SHARE * cfg.actuator.saturation + 1e-6
    assert abs(u[0]) < 1e-6 and abs(u[-1]) < 1e-3   # faded: the rig starts and ends at rest
    sim = open_loop.replay(cfg.plant.theta, u, period=cfg.timing.period, x0=open_loop.hanging())
    swing = np.max(np.abs(sim["q"][:, 0] - math.pi))
    assert 0.9 * excite.DEFAULT_MAX_SWING <= swing <= excite.DEFAULT_MAX_SWING * 1.001
    md = (folder / "exc" / "excitation.md").read_text()
    assert "hanging down" in md and f"{swing:.3f} rad" in md


def test_excitation_c_table_compiles_strict_and_plays_the_csv(recorded, tmp_path):
    _, (t, u), folder, _ = recorded["paper-fit"]
    for name in ("iwp_excitation.h", "iwp_excitation.c"):
        assert "SPDX-License-Identifier: BSD-3-Clause" in (folder / "exc" / name).read_text().splitlines()[0]
    main = tmp_path / "main.c"
    main.write_text('#include <stdio.h>\n#include "iwp_excitation.h"\nint main(void)\n{\n  unsigned long k;\n'
                    '  for (k = 0; k <= IWP_EXCITATION_SAMPLES; ++k) printf("%.9g\\n", (double)iwp_excitation_tau(k));\n'
                    '  return 0;\n}\n')
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion",
             "-Wfloat-conversion", "-Wmissing-prototypes", "-Wshadow", "-Werror"]
    exe = tmp_path / "play"
    subprocess.run(["gcc", *flags, "-I", str(folder / "exc"), str(folder / "exc" / "iwp_excitation.c"), str(main),
                    "-o", str(exe)], check=True, capture_output=True)
    played = np.array([float(v) for v in subprocess.run([str(exe)], check=True, capture_output=True,
                                                        text=True).stdout.split()])
    assert played.size == u.size + 1 and played[-1] == 0.0
    assert np.array_equal(played[:-1].astype(np.float32), u.astype(np.float32))


def test_excite_refuses_a_bad_band(repo, tmp_path, capsys):
    code = cli.main(["excite", "--config", str(repo / "configs/paper.toml"), "--out", str(tmp_path),
                     "--band", "2", "900"])
    assert code == cli.EXIT_BAD_CONFIG
    assert "Nyquist" in capsys.readouterr().err


# --- identification --------------------------------------------------------------------------

@pytest.mark.parametrize("name", CONFIGS)
def test_identify_recovers_theta_and_writes_a_plant_set(recorded, name, capsys):
    cfg, _, folder, log = recorded[name]
    out = folder / "plant.toml"
    code = cli.main(["identify", "--log", str(log), "--config", str(cfg.source), "--out", str(out),
                     "--name", f"{name}-identified", "--date", "2026-01-01"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    plant = config_module.Plant.from_set(f"{name}-identified", plants_file=out)
    assert all(_within(plant.theta, cfg.plant.theta)), (plant.theta, cfg.plant.theta)
    assert plant.description == "identified from log.csv on 2026-01-01"
    text = out.read_text()
    assert "# phi (Table 1) = [" in text and "# standard errors of theta = [" in text
    report = (folder / "plant.md").read_text()
    for needle in ("NRMSE", "plant_fit.png", "condition number", "(50)/(66)", f"`{name}-identified`"):
        assert needle.lower() in report.lower(), needle
    assert (folder / "plant_fit.png").stat().st_size > 10_000
    nrmse = [float(line.split("NRMSE q1 ")[1].split(",")[0]) for line in printed.splitlines() if "NRMSE q1" in line]
    assert nrmse and nrmse[0] < 0.02, printed   # the replay of the identified plant follows the log


@pytest.mark.parametrize("name", CONFIGS)
def test_iwp_generate_accepts_the_written_entry_as_a_plant_set(recorded, name, tmp_path, capsys):
    """A config naming the written entry ([plant] set + plants_file) generates, on the new plant."""
    cfg, _, folder, log = recorded[name]
    result = identify.identify([rig_log.read_log(log, counts=COUNTS)])
    (tmp_path / "plant.toml").write_text(identify_results.plant_entry(result, "rig", date="2026-01-01"))
    text = cfg.source.read_text()
    assert text.count(f'set = "{name}"') == 1
    (tmp_path / "rig.toml").write_text(text.replace(f'set = "{name}"', 'set = "rig"\nplants_file = "plant.toml"'))
    assert config_module.load_config(tmp_path / "rig.toml").plant.theta == tuple(
        float(f"{v:.7g}") for v in result.theta)
    code = cli.main(["generate", "--config", str(tmp_path / "rig.toml"), "--out", str(tmp_path / "gen"), "--quiet"])
    assert code == cli.EXIT_OK, capsys.readouterr().err
    assert f"theta1 = {float(f'{result.theta[0]:.7g}'):g}" in (tmp_path / "gen" / "stability.md").read_text()
    assert (tmp_path / "gen" / "model_based" / "iwp_model_based_f64.c").is_file()


def test_no_wheel_motion_is_refused_with_the_reason(recorded, tmp_path, capsys):
    _, _, _, log = recorded["paper-fit"]
    lines = log.read_text().splitlines()
    locked = [lines[0]] + [",".join(row.split(",")[:2] + ["17"] + row.split(",")[3:]) for row in lines[1:]]
    bad = tmp_path / "locked.csv"
    bad.write_text("\n".join(locked) + "\n")
    code = cli.main(["identify", "--log", str(bad), "--pendulum-counts", "4000", "--wheel-counts", "2000",
                     "--out", str(tmp_path / "p.toml")])
    err = capsys.readouterr().err
    assert code == cli.EXIT_NOT_EXCITED
    assert "no wheel motion" in err and "phi5 (wheel friction; enters theta3)" in err
    assert "Traceback" not in err and not (tmp_path / "p.toml").exists()


def test_pendulum_at_rest_is_refused(recorded, tmp_path):
    _, _, _, log = recorded["paper-fit"]
    lines = log.read_text().splitlines()
    still = [lines[0]] + [",".join(row.split(",")[:1] + ["2000"] + row.split(",")[2:]) for row in lines[1:]]
    bad = tmp_path / "still.csv"
    bad.write_text("\n".join(still) + "\n")
    with pytest.raises(identify.NotExcitedError, match=r"pendulum does not swing.*phi1 .*phi3 .*phi4"):
        identify.identify([rig_log.read_log(bad, counts=COUNTS)])


def test_a_single_sine_does_not_excite_every_parameter(c_build):
    """One frequency in steady state: q1'' and sin q1 are nearly proportional (only the cubic of
    sin separates them), so phi1 and phi3 are not separated: refused, not printed."""
    theta = (0.377, 0.005, 0.0119, 2.356, 0.00754)
    t = 1e-3 * np.arange(200000)
    u = 1.0 * np.sin(2 * math.pi * 1.0 * t)
    sim = open_loop.replay(theta, u, period=1e-3, x0=open_loop.hanging(), counts=COUNTS)
    tail = slice(150000, None)   # the lightly damped free response at the hanging mode has died out
    timing, segments = rig_log.check_timing(t[tail])
    log = rig_log.RigLog("sine", t[tail], sim["qm"][tail], u[tail], timing, COUNTS, segments)
    with pytest.raises(identify.NotExcitedError, match=r"condition number .* does not separate") as err:
        identify.identify([log])
    assert "phi1 (total inertia" in str(err.value) and "phi3 (gravity moment" in str(err.value)


def _angles_log(recorded, name, tmp_path, noise=0.0, seed=3):
    cfg, (t, u), _, _ = recorded[name]
    sim = open_loop.replay(cfg.plant.theta, u, period=cfg.timing.period, x0=open_loop.hanging(),
                           counts=COUNTS, phase=PHASE)
    q = sim["qm"] + noise * np.random.default_rng(seed).standard_normal(sim["qm"].shape)
    return rig_log.write_log(tmp_path / f"{name}-angles.csv", t, u, q=q), cfg


@pytest.mark.parametrize("name", CONFIGS)
def test_angle_noise_is_tolerated(recorded, name, tmp_path):
    """White noise of 1e-3 rad on both angles (4x a pendulum count): still within the tolerances."""
    path, cfg = _angles_log(recorded, name, tmp_path, noise=1e-3)
    result = identify.identify([rig_log.read_log(path)])
    assert all(_within(result.theta, cfg.plant.theta)), result.theta
    clean = identify.identify([rig_log.read_log(_angles_log(recorded, name, tmp_path)[0])])
    assert result.theta_se[1] > clean.theta_se[1]   # the errors say the log is noisier


def test_missing_samples_split_the_log_and_are_reported(recorded, tmp_path):
    cfg, _, _, log = recorded["paper-fit"]
    lines = log.read_text().splitlines()
    del lines[20001]                                     # a lost sample: a gap in t
    fields = lines[40001].split(",")
    lines[40001] = ",".join(fields[:2] + [""] + fields[3:])   # an empty field
    path = tmp_path / "gappy.csv"
    path.write_text("\n".join(lines) + "\n")
    parsed = rig_log.read_log(path, counts=COUNTS)
    assert len(parsed.segments) == 3 and parsed.timing.missing_samples == 2
    summary = parsed.timing.summary()
    assert "2 gap(s), 2 missing sample(s)" in summary and "1 row(s) with a missing value dropped" in summary
    result = identify.identify([parsed])
    assert all(_within(result.theta, cfg.plant.theta)), result.theta
    validation = identify_results.validate(result, parsed)
    assert validation.nrmse_q1 < 0.02


def test_jitter_is_reported(tmp_path):
    t = 1e-3 * np.arange(500)
    t[1:-1] += 0.05e-3 * np.sin(np.arange(1, 499))   # steps differ by up to 2 sin(1/2) 0.05 ms
    timing, segments = rig_log.check_timing(t, "jittery")
    assert segments == ((0, 500),) and not timing.gaps
    assert 0.045 < timing.max_jitter < 0.05
    assert "jitter max 4.9" in timing.summary()


def test_pooled_logs(recorded):
    """Two logs of one rig (here the two halves of one recording) are pooled into one fit."""
    cfg, _, _, path = recorded["paper-fit"]
    whole = rig_log.read_log(path, counts=COUNTS)
    n = whole.t.size // 2
    parts = []
    for a, b in ((0, n), (n, whole.t.size)):
        timing, segments = rig_log.check_timing(whole.t[a:b])
        parts.append(rig_log.RigLog(f"part{a}", whole.t[a:b], whole.q[a:b], whole.tau[a:b], timing, COUNTS, segments))
    pooled = identify.identify(parts)
    assert pooled.sources == ("part0", f"part{n}")
    assert pooled.samples == sum(identify.filtered_regression([p]).samples for p in parts)
    assert all(_within(pooled.theta, cfg.plant.theta)), pooled.theta


@pytest.mark.parametrize("text, counts, expected", [
    ("a,b,c\n", None, "expected the header t,q1,q2,tau or t,pendulum_count,wheel_count,tau"),
    ("t,q1,q2,tau\n0,1,2\n", None, "line 2: expected 4 fields"),
    ("t,q1,q2,tau\n0,1,x,0\n", None, "line 2: q2: expected a number, got 'x'"),
    ("t,pendulum_count,wheel_count,tau\n" + "".join(f"{k * 1e-3},1,2,0\n" for k in range(200)), None,
     "expected the counts per revolution"),
    ("t,q1,q2,tau\n" + "".join(f"{k * 1e-3},1,2,0\n" for k in range(50)), None, "at least 100 complete samples"),
    ("t,q1,q2,tau\n" + "".join(f"{(k if k != 99 else 50) * 1e-3},1,2,0\n" for k in range(200)), None,
     "repeated or decreasing times"),
])
def test_bad_logs_are_refused_with_a_clear_message(tmp_path, text, counts, expected):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(rig_log.LogError, match="bad.csv") as err:
        rig_log.read_log(path, counts=counts)
    assert expected in str(err.value)


def test_cli_bad_log_exits_without_traceback(tmp_path, capsys):
    code = cli.main(["identify", "--log", str(tmp_path / "none.csv"), "--out", str(tmp_path / "p.toml")])
    err = capsys.readouterr().err
    assert code == cli.EXIT_BAD_LOG and "none.csv: expected an existing log file" in err and "Traceback" not in err


def test_cli_record_refuses_a_missing_excitation(repo, tmp_path, capsys):
    code = cli.main(["record", "--config", str(repo / "configs/paper.toml"), "--excitation",
                     str(tmp_path / "none.csv"), "--out", str(tmp_path / "log.csv")])
    err = capsys.readouterr().err
    assert code == cli.EXIT_BAD_LOG and "none.csv: expected a readable excitation CSV" in err


def test_pendulum_zero_hanging(recorded, tmp_path):
    """A rig that zeroes its pendulum encoder hanging down: count - 2000, read with pendulum_zero."""
    _, _, _, log = recorded["paper-fit"]
    lines = log.read_text().splitlines()
    shifted = [lines[0]] + [",".join([r.split(",")[0], str(int(r.split(",")[1]) - COUNTS[0] // 2)] + r.split(",")[2:])
                            for r in lines[1:]]
    path = tmp_path / "hanging.csv"
    path.write_text("\n".join(shifted) + "\n")
    a = rig_log.read_log(log, counts=COUNTS)
    b = rig_log.read_log(path, counts=COUNTS, pendulum_zero="hanging")
    assert np.allclose(a.q, b.q, rtol=0, atol=1e-12)


def test_a_zero_friction_is_refused_as_consistent_with_zero(recorded):
    """spong-2001 has theta2 = 0: its relative error is unbounded, so it is refused by default, with
    the hint; a larger --max-relative-error accepts it and the rest stays within the tolerances."""
    spong = config_module.Plant.from_set("spong-2001")
    _, (t, u), _, _ = recorded["paper-fit"]
    sim = open_loop.replay(spong.theta, 1.3 * u, period=1e-3, x0=open_loop.hanging(), counts=COUNTS, phase=PHASE)
    timing, segments = rig_log.check_timing(t)
    log = rig_log.RigLog("spong", t, sim["qm"], 1.3 * u, timing, COUNTS, segments)
    with pytest.raises(identify.NotExcitedError, match=r"phi4 \(pendulum friction.* is consistent with 0"):
        identify.identify([log])
    result = identify.identify([log], max_relative_error=math.inf)
    assert abs(result.theta[1]) < 3 * result.theta_se[1]
    others = [i for i in range(5) if i != 1]
    assert all(abs(result.theta[i] / spong.theta[i] - 1) <= TOLERANCE[i] for i in others), result.theta


# --- cross-checks of the home-made numerics against scipy and statsmodels (issue 22) ----------
# identify.py keeps its own 20-term scaling-and-squaring exponential and Newey-West sum so that a
# run needs neither package; these tests hold them to the libraries' results.

def _filter_exponent(bandwidth, period):
    svf = identify.StateVariableFilter(bandwidth, period)
    a, b = svf._continuous()
    n = svf.order
    m = np.zeros((n + 2, n + 2))
    m[:n, :n], m[:n, n], m[n, n + 1] = a, b, 1.0
    return m * period


@pytest.mark.parametrize("bandwidth, period", [(5.0, 1e-3), (20.0, 1e-3), (40.0, 5e-3), (40.0, 0.01)])
def test_the_filter_matrix_exponential_matches_scipy(bandwidth, period):
    """lambda T up to 0.4 (the default 20 rad/s at 1 ms is 0.02): within 1e-12 of scipy's expm."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    m = _filter_exponent(bandwidth, period)
    mine, theirs = identify._expm(m), scipy_linalg.expm(m)
    assert np.max(np.abs(mine - theirs)) <= 1e-12 * np.max(np.abs(theirs))


def test_the_filter_matrix_exponential_far_beyond_its_use_against_50_digits():
    """lambda T = 4 (200 rad/s at 20 ms), ten times the largest in use: the squarings cost
    accuracy (3.2e-11 of the largest element, measured; scipy's Pade: 8e-15), still far below the
    filter's own discretisation question."""
    mpmath = pytest.importorskip("mpmath")
    m = _filter_exponent(200.0, 0.02)
    with mpmath.workdps(50):
        exact = np.array(mpmath.expm(mpmath.matrix(m.tolist())).tolist(), dtype=float)
    assert np.max(np.abs(identify._expm(m) - exact)) <= 1e-10 * np.max(np.abs(exact))


@pytest.mark.parametrize("scale", [1e-3, 0.3, 1.0, 7.0, 60.0])
def test_the_matrix_exponential_matches_scipy_on_random_matrices(scale):
    scipy_linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(22)
    for _ in range(20):
        a = rng.normal(size=(5, 5))
        a *= scale / np.linalg.norm(a, 1)
        a -= np.eye(5) * scale  # stable, as the filter's: exp stays of order 1
        mine, theirs = identify._expm(a), scipy_linalg.expm(a)
        assert np.max(np.abs(mine - theirs)) <= 1e-11 * max(1.0, np.max(np.abs(theirs))), scale


@pytest.mark.parametrize("lags", [0, 1, 6, 40])
def test_newey_west_covariance_matches_statsmodels_wls_hac(lags):
    """One equation per time: statsmodels' WLS with the HAC covariance (Bartlett kernel, no
    small-sample correction) on an autocorrelated, heteroscedastic residual."""
    sm = pytest.importorskip("statsmodels.api")
    rng = np.random.default_rng(lags)
    n, c = 600, 3
    x = rng.normal(size=(n, c))
    e = np.convolve(rng.normal(size=n + 9), np.ones(10) / 10, mode="valid") * (1 + np.abs(x[:, 0]))
    y = x @ np.array([1.0, -2.0, 0.5]) + e
    weights = np.array([1.3])
    fit = sm.WLS(y, x, weights=weights[0] ** 2).fit(cov_type="HAC",
                                                     cov_kwds={"maxlags": lags, "use_correction": False})
    beta = identify._solve(x[:, None, :], y[:, None], weights)
    assert np.allclose(beta, fit.params, rtol=1e-12, atol=0)
    residual = (y - x @ beta)[:, None]
    mine = identify._hac_covariance(x[:, None, :], residual, weights, lags)
    assert np.allclose(mine, fit.cov_params(), rtol=1e-10, atol=0)


def test_newey_west_with_two_equations_per_time_matches_statsmodels_s_hac():
    """The identification stacks two equations (pendulum, wheel) per time and sums their scores:
    the same covariance as statsmodels' Bartlett S_hac_simple of the summed scores."""
    sandwich = pytest.importorskip("statsmodels.stats.sandwich_covariance")
    rng = np.random.default_rng(2)
    n, r, c, lags = 500, 2, 4, 7
    x = rng.normal(size=(n, r, c))
    residual = np.cumsum(rng.normal(size=(n, r)), axis=0) * 0.05 + rng.normal(size=(n, r))
    weights = np.array([0.7, 2.0])
    scores = np.einsum("nrc,nr,r->nc", x, residual, weights ** 2)
    hessian = np.einsum("nrc,nrd,r->cd", x, x, weights ** 2)
    inv = np.linalg.inv(hessian)
    theirs = inv @ sandwich.S_hac_simple(scores, nlags=lags) @ inv
    mine = identify._hac_covariance(x, residual, weights, lags)
    assert np.allclose(mine, theirs, rtol=1e-10, atol=0)


def test_the_demo_rig_config_is_the_paper_config_naming_the_identified_set(repo):
    """results/identification/rig.toml is what `make identify-demo` writes from configs/paper.toml
    (it went stale when the config grew keys); the demo's date is fixed (IDENT_DATE), so a rerun on
    an unchanged tree leaves results/identification/ as committed."""
    paper = (repo / "configs" / "paper.toml").read_text()
    expected = re.sub(r"(?m)^set = .*$", 'set = "identified"\nplants_file = "plant.toml"', paper)
    assert (repo / "results" / "identification" / "rig.toml").read_text() == expected, "run make identify-demo"
    assert "IDENT_DATE ?=" in (repo / "Makefile").read_text()
    date = re.search(r"(?m)^IDENT_DATE \?= (\S+)", (repo / "Makefile").read_text()).group(1)
    assert f"on {date}" in (repo / "results" / "identification" / "plant.md").read_text()
