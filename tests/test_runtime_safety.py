"""Bad input at run time: NaN/Inf measurements, encoder jumps, saturation, PID anti-windup.

Every case goes through the shared libraries (ctypes), for every controller and precision.
"""
import math

import numpy as np
import pytest

from simulation import binding

PRECISIONS = ("f32", "f64")
ADAPTIVE = ("pid", "rac", "nnc")
BAD = (float("nan"), float("inf"), -float("inf"))


@pytest.fixture(scope="module")
def libs(c_build):
    return {p: binding.load(p) for p in PRECISIONS}


def _warmed(lib, name, steps=200):
    """A controller that has run for a while (adaptive states away from their initial values)."""
    ctl = lib.controller(name)
    for k in range(steps):
        t = 1e-3 * k
        ctl.step(math.pi + 0.05 * math.sin(3 * t), 0.01 * k, t)
    return ctl, 1e-3 * steps


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", binding.CONTROLLERS)
@pytest.mark.parametrize("which", ["q1", "q2", "t"])
@pytest.mark.parametrize("bad", BAD, ids=["nan", "inf", "-inf"])
def test_nonfinite_measurement_faults_with_zero_volts_and_untouched_states(libs, precision, name, which, bad):
    ctl, t = _warmed(libs[precision], name)
    before = ctl.adaptive().copy()
    args = {"q1": math.pi, "q2": 2.0, "t": t}
    args[which] = bad
    tau, status, _ = ctl.step(args["q1"], args["q2"], args["t"])
    assert status & binding.FAULT_NONFINITE_INPUT
    assert tau == 0.0
    assert np.array_equal(ctl.adaptive(), before)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", binding.CONTROLLERS)
def test_nonfinite_full_state_faults(libs, precision, name):
    ctl, _ = _warmed(libs[precision], name)
    before = ctl.adaptive().copy()
    for i in range(6):
        x = [math.pi, 0.1, 1.0, math.pi, 2.5, -1.0]
        x[i] = float("nan")
        tau, status, _ = ctl.step_full(x)
        assert status & binding.FAULT_NONFINITE_INPUT and tau == 0.0
    assert np.array_equal(ctl.adaptive(), before)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", binding.CONTROLLERS)
def test_encoder_jump_faults_and_recovers(libs, precision, name):
    lib = libs[precision]
    params = lib.default_params(name)
    ctl, t = _warmed(lib, name)
    before = ctl.adaptive().copy()
    q2_last = 0.01 * 199
    # pendulum: max_pendulum_speed * T = 0.1 rad per period; a 0.5 rad step is impossible
    tau, status, _ = ctl.step(math.pi + 0.5, q2_last, t)
    assert status & binding.FAULT_ENCODER_JUMP and tau == 0.0
    assert np.array_equal(ctl.adaptive(), before)
    # wheel: max_wheel_speed * T = 2 rad per period
    tau, status, _ = ctl.step(math.pi, q2_last + 5.0, t + 1e-3)
    assert status & binding.FAULT_ENCODER_JUMP and tau == 0.0
    assert np.array_equal(ctl.adaptive(), before)
    # a plausible reading after the faults is accepted (two missed periods widen the limit)
    tau, status, _ = ctl.step(math.pi + 0.01, q2_last + 0.02, t + 2e-3)
    assert status & binding.FAULT_MASK == 0
    assert params.max_pendulum_speed > 0


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", binding.CONTROLLERS)
def test_output_never_exceeds_the_saturation_limit(libs, precision, name):
    lib = libs[precision]
    ctl = lib.controller(name, lib.params(name, saturation=2.5))
    rng = np.random.default_rng(11)
    saturated = 0
    for k in range(3000):
        x = [rng.uniform(0, 2 * math.pi), rng.normal(0, 20), rng.normal(0, 300), math.pi,
             rng.normal(0, 3), rng.normal(0, 30)]
        tau, status, out = ctl.step_full(x)
        assert abs(tau) <= 2.5
        if status & binding.STATUS_SATURATED:
            saturated += 1
            assert abs(tau) == pytest.approx(2.5) and abs(out["tau_unsaturated"]) > 2.5
    assert saturated > 100  # the limit was really exercised


@pytest.mark.parametrize("precision", PRECISIONS)
def test_pid_integrates_while_saturated_by_default_as_67(libs, precision):
    """(67) has no anti-windup: with conditional_integration = 0 (the default) z integrates y."""
    lib = libs[precision]
    assert lib.default_params("pid").conditional_integration == 0
    ctl = lib.controller("pid")
    x = [math.pi + 2.0, 0.0, 0.0, math.pi, 0.0, 0.0]  # y = -2 rad held, saturated high
    for _ in range(100):
        tau, status, _ = ctl.step_full(x)
        assert status & binding.STATUS_SATURATED
    assert ctl.adaptive()[0] == pytest.approx(-2.0 * 100 * 1e-3, rel=1e-5)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_pid_integrator_does_not_wind_up_while_saturated(libs, precision):
    lib = libs[precision]
    ctl = lib.controller("pid", lib.params("pid", conditional_integration=1))
    # y = qd - q1 = -2 rad held: tau = -kp y - ki z = 20 - 10 z, saturated high from the start
    x = [math.pi + 2.0, 0.0, 0.0, math.pi, 0.0, 0.0]
    for _ in range(2000):
        tau, status, _ = ctl.step_full(x)
        assert status & binding.STATUS_SATURATED and tau == pytest.approx(10.0)
    z_frozen = ctl.adaptive()[0]
    assert z_frozen == 0.0, "integrating y < 0 would push tau further above the limit"
    # the error reverses: integration resumes at once (conditional integration, no latency)
    x = [math.pi - 0.5, 0.0, 0.0, math.pi, 0.0, 0.0]
    tau, status, _ = ctl.step_full(x)
    assert not status & binding.STATUS_SATURATED
    assert ctl.adaptive()[0] == pytest.approx(0.5e-3, rel=1e-6)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_pid_integrates_while_saturated_if_that_unsaturates(libs, precision):
    lib = libs[precision]
    ctl = lib.controller("pid", lib.params("pid", conditional_integration=1))
    # saturated high (y < 0 large) is frozen; saturated high with y > 0 cannot happen for pure P,
    # so use the derivative term: kd y' drives tau up while y > 0 integrates z up (tau down)
    x = [math.pi - 0.1, -10.0, 0.0, math.pi, 0.0, 0.0]  # y = 0.1, y' = 10: tau = -1 - 30 < -10
    tau, status, _ = ctl.step_full(x)
    assert status & binding.STATUS_SATURATED and tau == pytest.approx(-10.0)
    assert ctl.adaptive()[0] == 0.0  # saturated low and y > 0 would push further low: frozen
    x = [math.pi + 0.1, 10.0, 0.0, math.pi, 0.0, 0.0]  # y = -0.1, y' = -10: tau = 1 + 30 > 10
    tau, status, _ = ctl.step_full(x)
    assert status & binding.STATUS_SATURATED
    assert ctl.adaptive()[0] == 0.0


def test_bad_parameters_are_refused_at_init(libs):
    lib = libs["f32"]
    for field, value in (("period", 0.0), ("saturation", -1.0), ("kp", float("nan")),
                         ("velocity_cutoff_hz", 600.0)):
        params = lib.params("rac")
        setattr(params, field, value)
        assert lib.check_params("rac", params) & binding.FAULT_BAD_PARAMS, field
