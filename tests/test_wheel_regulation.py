"""The PID's wheel-speed regulation and the rig profile (issue 21.6): the derivation of its effect on
the zero dynamics (the period average by Bessel's integral against quadrature, the decay rate, the
sign codegen refuses), the paper's PID left as (67), and minutes of the rig profile's loop through
_step_counts against the paper's: the paper's wheel drifts, the rig's holds (the day is `make
bench-day`)."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from codegen import config as config_module
from codegen import controllers
from derive import control_laws as laws
from derive import internal_dynamics, reference
from derive.symbols import dq2, dqd, ddqd, g, qd, theta, y

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_step_counts import build_loop, run_loop  # noqa: E402

INT32_MAX = 2**31 - 1
PAPER_THETA = (0.377, 0.005, 0.0119, 2.356, 0.00754)


def _values(amplitude, offset, gain=0.0):
    return {**dict(zip(theta, PAPER_THETA)), g: 9.81, reference.amplitude: amplitude, reference.offset: offset,
            laws.wheel_regulation_gain: gain}


@pytest.mark.parametrize("offset", [math.pi, 0.0, 1.0])
def test_the_averaged_output_offset_gain_is_the_period_mean_of_32(offset):
    """G of eta2_rate_per_output_offset (Bessel's integral) against the mean over one period of (69)
    of (32) at a small constant y minus at y = 0, by quadrature on 4096 points (y' = 0)."""
    a, w = 0.25, 10.0
    rate = sp.lambdify((qd, dqd, ddqd, y), internal_dynamics.eq32_eta2_dot().subs({**_values(a, offset),
                                                                                   sp.Symbol("dy", real=True): 0}))
    u = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)
    ref = (a * np.sin(u) + offset, a * w * np.cos(u), -a * w * w * np.sin(u))
    eps = 1e-6
    numeric = (np.mean(rate(*ref, eps)) - np.mean(rate(*ref, -eps))) / (2 * eps)
    derived = float(internal_dynamics.eta2_rate_per_output_offset().subs(_values(a, offset)))
    assert derived == pytest.approx(numeric, rel=1e-6, abs=1e-9)
    if offset == math.pi:
        assert derived > 20.0  # hanging: a mean tilt decelerates a spinning wheel


def test_the_regulated_integral_makes_the_mean_wheel_speed_decay():
    """lambda = G k_w / theta5: 2957 k_w on paper-fit about the hanging position (0.089 1/s for the rig
    profile's k_w = 3e-5), the same G upright with the opposite sign; 0 for k_w = 0 (the paper's
    zero dynamics only integrate)."""
    rate = internal_dynamics.wheel_regulation_rate()
    hanging = float(rate.subs(_values(0.25, math.pi, 3e-5)))
    assert hanging == pytest.approx(2957.24 * 3e-5, rel=1e-4)
    assert float(rate.subs(_values(0.25, 0.0, 3e-5))) == pytest.approx(-hanging)
    assert float(rate.subs(_values(0.25, math.pi, 0.0))) == 0.0
    assert sp.simplify(laws.pid_integrator_wheel_regulated() - laws.pid_integrator()
                       - laws.wheel_regulation_gain * dq2) == 0


def _rig_text(repo, **edits):
    text = (repo / "configs" / "rig.toml").read_text()
    for old, new in edits.items():
        text = text.replace(old, new, 1)
    return text


def test_the_rig_profile_regulates_and_the_paper_keeps_67(repo):
    rig = config_module.load_config(repo / "configs" / "rig.toml")
    paper = config_module.load_config(repo / "configs" / "paper.toml")
    assert rig.gains.wheel_regulation == 3e-5 and rig.rac.projection and rig.nnc.projection
    assert (rig.plant, rig.trajectory, rig.measurement) == (paper.plant, paper.trajectory, paper.measurement)
    regulated, plain = controllers.pid(rig), controllers.pid(paper)
    assert "wheel_regulation" in [p.name for p in regulated.params]
    assert "wheel_regulation" not in [p.name for p in plain.params]
    assert paper.gains.wheel_regulation == 0.0
    assert any("0.0887 1/s" in n for n in regulated.notes)


def test_a_gain_that_would_grow_the_drift_is_refused(repo):
    """Upright (b = 0) the rig's k_w > 0 would make lambda negative: codegen names the key; a gain
    beyond its interval is refused at loading."""
    upright = config_module.load_config_text(_rig_text(repo, **{"offset = 3.141592653589793": "offset = 0.0"}))
    with pytest.raises(ValueError, match=r"gains\.wheel_regulation: expected a k_w .* -0\.0887 1/s"):
        controllers.pid(upright)
    with pytest.raises(config_module.ConfigError, match=r"gains\.wheel_regulation"):
        config_module.load_config_text(_rig_text(repo, **{"wheel_regulation = 3e-5": "wheel_regulation = 0.5"}))


@pytest.fixture(scope="module")
def rig_pid_kit(repo, tmp_path_factory):
    kit = tmp_path_factory.mktemp("rig") / "kit"
    result = subprocess.run([sys.executable, "-m", "app.cli", "generate", "--config", str(repo / "configs" / "rig.toml"),
                             "--out", str(kit), "--controllers", "pid", "--quiet"], cwd=repo, capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stderr
    return kit


def test_minutes_of_the_rig_pid_hold_the_wheel_where_the_papers_drifts(repo, rig_pid_kit, tmp_path):
    """Five minutes through _step_counts (32-bit counters and the tick wrapping), on paper-fit and on
    paper-fit with Coulomb friction (0.002, 0.1): the rig profile's PID ends with the last minute's
    mean wheel speed where derive.internal_dynamics.wheel_regulation_rate puts it for the loop's
    one bias, the pendulum encoder's floor (half a count, pi/4000 rad, of <y>): <q2'> = -(pi/4000)/k_w
    = -26.2 rad/s, within 5 % (27 time constants 1/lambda), and its e1 RMS within 1.01 x the first
    minute's; the paper's PID on the same loop has drifted past 100 rad/s (its day: docs/c-api.md)."""
    steps = 300_000
    cfg = config_module.load_config(repo / "configs" / "rig.toml")
    settled = -(math.pi / cfg.measurement.pendulum_counts_per_rev) / cfg.gains.wheel_regulation
    rig = build_loop(repo, "pid", "f32", tmp_path, kit=rig_pid_kit)
    (tmp_path / "paper").mkdir()
    paper = build_loop(repo, "pid", "f32", tmp_path / "paper")
    for coulomb in ((0.0, 0.0), (0.002, 0.1)):
        out = run_loop(rig, repo, steps, 2**32 - 5000, INT32_MAX - 3000, INT32_MAX - 100, 32, coulomb=coulomb)
        assert int(out["faults"]) == 0
        assert float(out["last_minute_wheel_speed"]) == pytest.approx(settled, rel=0.05), (coulomb, out)
        assert float(out["last_minute_rms"]) <= 1.01 * float(out["first_minute_rms"]), (coulomb, out)
    drift = run_loop(paper, repo, steps, 2**32 - 5000, INT32_MAX - 3000, INT32_MAX - 100, 32)
    assert abs(float(drift["last_minute_wheel_speed"])) > 100.0, drift


def test_the_documented_day_is_the_benchs_and_meets_the_criterion(repo):
    """docs/c-api.md's rig-profile block is what `make bench-day` writes (tests/bench_day.py): every
    controller on both plants, each last minute within 1.01 x its first, no fault."""
    import bench_day
    doc = (repo / "docs" / "c-api.md").read_text()
    block = doc[doc.index(bench_day.BEGIN):doc.index(bench_day.END)]
    rows = [line.split(" | ") for line in block.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert {(r[0].strip("| "), r[1]) for r in rows} == {(c, p) for c in controllers.CONTROLLER_NAMES
                                                        for p in ("0, 0", "0.002, 0.1")}
    assert all(float(r[6]) <= 1.01 and r[7] == "0" for r in rows), rows
    assert "periods of T = 1 ms" in block and "configs/rig.toml" in block
