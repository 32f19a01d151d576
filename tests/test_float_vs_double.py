"""The float build against the double build over 10 s closed-loop runs (issue: adaptive states
must not stall in float). Tolerances are measured on paper.toml and stated here:

- ideal measurements: the float run's change of theta_hat over 10 s is within 1e-3 (relative,
  per component) of the double run's (measured: <= 3.4e-4); y within 1e-4 rad (measured 2.8e-5).
- encoder measurements: theta_hat within 1e-3 relative (measured 5e-5): a count that flips at a
  slightly different time moves the velocity estimate by a count per period, so tau may differ by
  up to ~1.5 V for single periods (measured), while the trajectories stay together.
"""
import numpy as np
import pytest

from simulation import binding


@pytest.fixture(scope="module")
def libs(c_build):
    return {p: binding.load(p) for p in ("f32", "f64")}


def _runs(libs, repo, name, ideal, **overrides):
    options = binding.sim_options_from_config(repo / "configs/paper.toml", ideal=ideal)
    n = binding.steps_from_config(repo / "configs/paper.toml")
    return {p: libs[p].run(name, options, n, params=libs[p].params(name, **overrides)) for p in libs}


def _kahan(start, increments):
    total, comp = start.astype(np.float32), np.zeros_like(start, dtype=np.float32)
    for d in increments:
        y = d - comp
        t = total + y
        comp = (t - total) - y
        total = t
    return total.astype(np.float64)


def _naive(start, increments):
    total = start.astype(np.float32)
    for d in increments:
        total = total + d
    return total.astype(np.float64)


@pytest.mark.parametrize("theta_hat0", [(0.0, 0.0, 0.0, 0.0), (0.2, 0.2, 0.2, 0.2),
                                        (0.377, 0.005, 0.0119, 2.356)],
                         ids=["paper-start", "0.2", "true-theta"])
def test_rac_float_tracks_double_over_10_s(libs, repo, theta_hat0):
    runs = _runs(libs, repo, "rac", True, theta_hat0=list(theta_hat0))
    a32, a64 = runs["f32"]["adaptive"], runs["f64"]["adaptive"]
    change64 = a64[-1] - a64[0]
    change32 = a32[-1] - a32[0]
    assert np.all(np.abs(change32 - change64) <= 1e-3 * np.abs(change64))
    assert np.max(np.abs(runs["f32"]["y"] - runs["f64"]["y"])) < 1e-4


def test_naive_float_summation_would_lose_the_small_steps(libs, repo):
    """Replaying the double run's increments in float32: a plain sum loses far more of theta_hat2's
    change than the compensated sum the float build uses, and the C float build does as well as
    the compensated replay. So the compensation is needed and is what the C does."""
    runs = _runs(libs, repo, "rac", True, theta_hat0=[0.2, 0.2, 0.2, 0.2])
    a64, a32 = runs["f64"]["adaptive"], runs["f32"]["adaptive"]
    increments = np.diff(a64, axis=0).astype(np.float32)
    change = a64[-1, 1] - a64[0, 1]
    start = a64[0].astype(np.float32).astype(np.float64)
    naive_error = abs(_naive(a64[0], increments)[1] - start[1] - change) / abs(change)
    compensated_error = abs(_kahan(a64[0], increments)[1] - start[1] - change) / abs(change)
    c_float_error = abs((a32[-1, 1] - a32[0, 1]) - change) / abs(change)
    assert naive_error > 10 * compensated_error
    assert c_float_error < naive_error / 10


def test_rac_float_and_double_agree_with_encoders(libs, repo):
    runs = _runs(libs, repo, "rac", False)
    a32, a64 = runs["f32"]["adaptive"], runs["f64"]["adaptive"]
    assert np.all(np.abs((a32[-1] - a32[0]) - (a64[-1] - a64[0])) <= 1e-3 * np.abs(a64[-1] - a64[0]))
    assert np.max(np.abs(runs["f32"]["y"] - runs["f64"]["y"])) < 1e-3
    assert np.max(np.abs(runs["f32"]["tau"] - runs["f64"]["tau"])) < 3.0


@pytest.mark.parametrize("name", ["pid", "nnc", "model_based"])
def test_other_controllers_float_tracks_double(libs, repo, name):
    runs = _runs(libs, repo, name, True)
    assert np.max(np.abs(runs["f32"]["y"] - runs["f64"]["y"])) < 1e-4
    if name != "model_based":
        a32, a64 = runs["f32"]["adaptive"], runs["f64"]["adaptive"]
        assert np.max(np.abs(a32 - a64)) < 1e-4 * max(1.0, np.max(np.abs(a64)))
