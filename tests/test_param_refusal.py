"""Issue 12, C2 and C3: every absurd finite parameter the fuzzing found accepted is refused by the
generated _init (check_params, rendered from codegen/param_ranges.py), through the binding, in
both precisions and for every controller that has the field."""
import pytest

from simulation import binding

PRECISIONS = ("f32", "f64")

# (field, value): the reproducers of issue 12; the refusal names the field, the value as the
# struct holds it (an f32 rounding of it) and the interval
C2_CASES = [("gravity", 1e30), ("ref_amplitude", 1e30), ("ref_frequency", 1e30), ("period", 1e-9),
            ("max_pendulum_speed", 1e-9), ("max_wheel_speed", 1e-9), ("velocity_cutoff_hz", 1e-30),
            ("saturation", 1.4e-45)]
C3_CASES = [("kappa", 1e5), ("n_gain", 1e6)]


@pytest.fixture(scope="module")
def libs(c_build):
    return {p: binding.load(p) for p in PRECISIONS}


def refused(lib, controller, field, value, problem=None):
    problem = problem or rf"{field}(\[0\])? = \S+ must be (>|>=) \S+ and (<|<=) \S+"
    params = lib.params(controller, **{field: value})
    assert lib.check_params(controller, params) == binding.FAULT_BAD_PARAMS
    with pytest.raises(ValueError, match=problem):
        lib.controller(controller, params)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("field, value", C2_CASES, ids=[c[0] for c in C2_CASES])
def test_issue_12_c2_absurd_finite_parameters_are_refused_by_init(libs, precision, field, value):
    for controller in binding.CONTROLLERS:
        refused(libs[precision], controller, field, value)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("field, value", C3_CASES, ids=[c[0] for c in C3_CASES])
def test_issue_12_c3_a_divergent_nnc_adaptation_is_refused_by_init(libs, precision, field, value):
    refused(libs[precision], "nnc", field, value)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("field, value", [("kappa", 30.0), ("n_gain", 300.0)])
def test_issue_12_c3_within_the_intervals_the_euler_bound_refuses(libs, precision, field, value):
    """Inside kappa's and n_gain's intervals, the forward-Euler constraint of (43) still refuses a
    gain whose update factor 1 - T kappa n |s| can turn negative (T kappa n S_MAX >= 1)."""
    refused(libs[precision], "nnc", field, value, r"period \* kappa \* n_gain\[i\] .* < 1 does not hold")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_defaults_are_accepted(libs, precision):
    for controller in binding.CONTROLLERS:
        lib = libs[precision]
        assert lib.check_params(controller, lib.default_params(controller)) == binding.STATUS_OK


@pytest.mark.parametrize("precision", PRECISIONS)
def test_a_max_angle_below_the_angles_step_counts_commits_is_refused(libs, precision):
    """Found by fuzzing _step_counts: max_angle = 4 rad was accepted, and a wheel count of 1900 of
    2000 (q2 = 5.97 rad; _step_counts keeps q2 in [0, 2 pi) and q1 within pi of b, |b| <= 2 pi)
    became the estimator's reference, a reading _step refuses. The interval starts at 10 rad."""
    for controller in binding.CONTROLLERS:
        refused(libs[precision], controller, "max_angle", 4.0, r"max_angle = 4 must be >= 10 and <= 1e\+07")
        lib = libs[precision]
        assert lib.check_params(controller, lib.params(controller, max_angle=10.0)) == 0
