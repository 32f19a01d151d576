"""The fault contract the specs state (codegen/spec.py FAULT_CONTRACT, rendered into every header):
a faulted step leaves every state field as it was except consecutive_faults (+1 in _step and
_step_reference); a reading that can never be valid never becomes the estimator's reference; the
step commits only once it succeeded; the parameters a step uses are the ones _init validated.
Includes the reproducers of issue 12 (C1, C4)."""
import ctypes
import math

import numpy as np
import pytest

from simulation import binding

PRECISIONS = ("f32", "f64")
FLT_MAX = float(np.finfo(np.float32).max)
HUGE = {"f32": FLT_MAX, "f64": 1e308}  # finite, and the law overflows on it in that precision


@pytest.fixture(scope="module")
def libs(c_build):
    return {p: binding.load(p) for p in PRECISIONS}


def _bytes(struct):
    return ctypes.string_at(ctypes.addressof(struct), ctypes.sizeof(struct))


def _without_counter(ctl):
    """The state's bytes with consecutive_faults blanked, and the counter."""
    raw = bytearray(_bytes(ctl.state))
    field = type(ctl.state).consecutive_faults
    raw[field.offset:field.offset + field.size] = bytes(field.size)
    return bytes(raw), ctl.state.consecutive_faults


def _warmed(lib, name, steps=300):
    ctl = lib.controller(name)
    for k in range(steps):
        t = k * 1e-3
        ctl.step(math.pi + 0.2 * math.sin(7 * t), 0.05 * k * 1e-3, t)
    return ctl


def test_the_contract_is_in_every_spec_and_header(libs, repo):
    for name in libs["f64"].controllers:
        for precision in PRECISIONS:
            spec = libs[precision].spec(name)
            contract = spec["fault_contract"]
            assert [m["field"] for m in contract["moves"]] == ["consecutive_faults"]
            header = " ".join((repo / "generated" / name / f"{spec['prefix']}.h").read_text().split())
            texts = [contract[k] for k in ("on_fault", "commit", "reference", "reprime", "params", "contexts")]
            texts += [f"{r['bit']}: {r['next']}." for r in contract["recovery"]]
            assert {r["bit"] for r in contract["recovery"]} == {
                b["name"] for b in spec["status_bits"] if b["name"].startswith("FAULT_")}
            for text in texts:
                assert " ".join(text.split()) in header.replace(" * ", " "), (name, text[:40])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_issue_12_c1_flt_max_first_reading_is_never_the_reference(libs, precision):
    for name in libs[precision].controllers:
        ctl = libs[precision].controller(name)
        before, faults = _without_counter(ctl)
        tau, status, _ = ctl.step(FLT_MAX, 0.0, 0.001)
        assert status & binding.FAULT_ANGLE_RANGE and tau == 0.0, name
        assert _without_counter(ctl) == (before, faults + 1), name
        for k in range(1, 50):  # the following good readings are no encoder jumps
            tau, status, _ = ctl.step(math.pi, 0.0, 0.001 * (k + 1))
            assert status & binding.FAULT_MASK == 0, (name, k, status)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_issue_12_c1_a_faulted_reference_leaves_the_estimator(libs, precision):
    for name in libs[precision].controllers:
        ctl = libs[precision].controller(name)
        ctl.step(math.pi, 0.0, 0.001)
        q_prev, dq_est = ctl.estimator()
        before, faults = _without_counter(ctl)
        tau, status, _ = ctl.step_reference(3.1417, 0.0, [HUGE[precision], 0.0, 0.0])
        assert status & binding.FAULT_NONFINITE_OUTPUT and tau == 0.0, name
        assert _without_counter(ctl) == (before, faults + 1), name
        assert np.array_equal(ctl.estimator()[1], dq_est) and np.array_equal(ctl.estimator()[0], q_prev)
        tau, status, _ = ctl.step_reference(3.1417, 0.0, [math.pi, 0.0, 0.0])
        assert status & binding.FAULT_MASK == 0 and ctl.state.consecutive_faults == 0, name


BAD_READINGS = [(float("nan"), 0.0), (0.0, float("inf")), (FLT_MAX, 0.0), (-2e6, 0.0), (0.0, 2e6),
                (math.pi + 1.0, 0.0), (math.pi, 50.0)]  # the last two: encoder jumps


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", binding.CONTROLLERS)
def test_every_fault_leaves_the_state_but_the_counter(libs, precision, name):
    """Faults of every kind in a running loop: the state's bytes equal those before the step,
    consecutive_faults + 1 for a measured step and unchanged for _step_full."""
    ctl = _warmed(libs[precision], name)
    rng = np.random.default_rng(5)
    t = 0.3
    for k in range(300):
        t += 1e-3
        before, faults = _without_counter(ctl)
        kind = rng.integers(4)
        if kind == 0:
            q1, q2 = BAD_READINGS[rng.integers(len(BAD_READINGS))]
            tau, status, _ = ctl.step(q1, q2, t)
            moved = 1
        elif kind == 1:
            ref = [math.pi, 0.0, 0.0]
            ref[rng.integers(3)] = rng.choice([float("nan"), HUGE[precision], -HUGE[precision]])
            tau, status, _ = ctl.step_reference(math.pi, 0.0, ref)
            moved = 1
        elif kind == 2:
            x = [math.pi, 0.0, 0.0, math.pi, 2.5, 0.0]
            x[rng.integers(6)] = rng.choice([float("nan"), float("inf"), HUGE[precision]])
            tau, status, _ = ctl.step_full(x)
            moved = 0
        else:
            q_prev = ctl.estimator()[0]
            ctl.step(float(q_prev[0]) + 1e-4, float(q_prev[1]), t)  # a good reading
            continue
        if status & binding.FAULT_MASK:
            assert tau == 0.0, (k, status)
            assert _without_counter(ctl) == (before, faults + moved), (k, kind, status)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("saturation", [float("nan"), -1.0])  # the issue's two: tau -41.6 V / SATURATED at +1
def test_issue_12_c4_params_edited_after_init_are_not_used(libs, precision, saturation):
    lib = libs[precision]
    for name in lib.controllers:
        ctl, reference = lib.controller(name), lib.controller(name)
        ctl.params.saturation = saturation
        ctl.params.kp = -1.0
        x = [math.pi + 2.0, 0.0, 0.0, math.pi, 0.0, 0.0]  # y = -2: tau = +kp 2 + ... saturates at +10
        assert ctl.step_full(x)[:2] == reference.step_full(x)[:2], name
        assert abs(ctl.step_full(x)[0]) <= 10.0
        before = _bytes(ctl.state)
        assert ctl._kind.fn["set_params"](ctypes.byref(ctl.state), ctypes.byref(ctl.params)) \
            == binding.FAULT_BAD_PARAMS
        assert _bytes(ctl.state) == before, name  # a refused set_params changes nothing


def test_reset_restarts_but_keeps_the_validated_params(libs):
    lib = libs["f64"]
    ctl = lib.controller("rac", lib.params("rac", theta_hat0=[0.3, 0.0, 0.0, 2.0]))
    for k in range(100):
        ctl.step_full([math.pi + 0.1, 0.0, 0.0, math.pi, 2.5, -10.0])
    assert not np.array_equal(ctl.adaptive(), [0.3, 0.0, 0.0, 2.0])
    ctl.set_params(lib.params("rac", theta_hat0=[0.3, 0.0, 0.0, 2.0], kp=20.0))
    assert ctl.reset() == binding.STATUS_OK
    assert np.array_equal(ctl.adaptive(), [0.3, 0.0, 0.0, 2.0]) and ctl.state.primed == 0
    fresh = lib.controller("rac", lib.params("rac", theta_hat0=[0.3, 0.0, 0.0, 2.0], kp=20.0))
    assert ctl.step(3.0, 0.0, 0.0)[:2] == fresh.step(3.0, 0.0, 0.0)[:2]
    assert lib.kind("rac").fn["reset"](ctypes.byref(lib.kind("rac").State())) == binding.FAULT_NOT_INITIALISED
