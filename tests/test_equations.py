"""The equation registry of derive/checks.py, and direct checks that do not trust it.

The registry (checks.equation_checks(), checks.proofs()) is computed once per process through
derive.cache (a disk cache in the user's cache directory), so parametrising over it costs nothing per test.
The direct tests below recompute the key facts from derive/ and from NOTES.md's formulas.
"""
import math

import numpy as np
import pytest
import sympy as sp

from derive import checks, control_laws as laws, internal_dynamics as internal, lyapunov, model
from derive import output_dynamics, paper_forms as paper, parameters
from derive.symbols import (alpha, ddqd, delta, dq1, dq2, dy, g, kd, kp, phi, q1, q2, tau, theta,
                            theta_tilde, y)

phi1, phi2, phi3, phi4, phi5 = phi
theta1 = theta[0]

CHECKS = checks.equation_checks()
PROOFS = checks.proofs()

EXPECTED_ERRATA = {"(32)": 1, "(34)": 1, "(35)": 1, "(46)": 4, "(48)": 4, "(63)": 5}
EXPECTED_PROOFS = {"grouping", "lagranges_method", "f_is_linear", "normal_form", "eta2_no_tau",
                   "eta2_solution", "wheel_undamped", "nnc_lyapunov", "completing_square",
                   "rac_lyapunov", "rac_printed_sign", "kd_bound_implied"}

PAPER_FIT = (0.377, 0.005, 0.0119, 2.356, 0.00754)
SPONG_2001 = (2.008, 0.0, 0.0274, 15.97, 0.01096)
KP, KD = 10.0, 3.0


# --- the registry --------------------------------------------------------------------------

def _ids(items, attr):
    return [getattr(i, attr) for i in items]


@pytest.mark.parametrize("check", [c for c in CHECKS if c.erratum is None], ids=lambda c: c.number)
def test_check_without_erratum_agrees(check):
    assert check.agrees, f"{check.number} {check.name}: derived {check.derived} != printed {check.printed}"
    assert check.corrected is None and check.corrected_agrees is None


@pytest.mark.parametrize("check", [c for c in CHECKS if c.erratum is not None], ids=lambda c: c.number)
def test_check_with_erratum_fails_as_printed_and_agrees_corrected(check):
    assert not check.agrees, f"{check.number}: printed form agrees, so erratum {check.erratum} is void"
    assert check.corrected is not None
    assert check.corrected_agrees is True, f"{check.number}: corrected form {check.corrected} disagrees"


def test_exact_set_of_equations_with_errata():
    assert {c.number: c.erratum for c in CHECKS if c.erratum is not None} == EXPECTED_ERRATA


def test_equation_numbers_are_unique():
    numbers = _ids(CHECKS, "number")
    assert len(numbers) == len(set(numbers))


@pytest.mark.parametrize("proof", PROOFS, ids=lambda p: p.name)
def test_proof_holds(proof):
    assert proof.holds, f"{proof.name}: {proof.statement} ({proof.detail})"


def test_expected_proofs_present():
    names = _ids(PROOFS, "name")
    assert len(names) == len(set(names))
    assert EXPECTED_PROOFS <= set(names), f"missing: {EXPECTED_PROOFS - set(names)}"


# --- direct symbolic checks (not through the registry) -------------------------------------

def _zero(expr):
    if isinstance(expr, sp.MatrixBase):
        return all(_zero(e) for e in expr)
    return sp.simplify(sp.expand(expr)) == 0


def test_inertia_matrix():
    M = model.eq1_inertia_matrix()
    assert M.shape == (2, 2)
    assert _zero(M - sp.Matrix([[phi1, phi2], [phi2, phi2]]))


def test_gravity_and_friction_vectors():
    assert _zero(model.eq1_gravity_vector() - sp.Matrix([-phi3 * g * sp.sin(q1), 0]))
    assert _zero(model.eq1_friction_vector() - sp.Matrix([phi4 * dq1, phi5 * dq2]))


def test_beta():
    assert _zero(model.beta() - phi2 * (phi1 - phi2))
    assert _zero(parameters.beta_of_phi() - phi2 * (phi1 - phi2))


def test_regressor():
    regressor = output_dynamics.eq59_regressor()
    assert regressor.shape == (1, 4)
    assert _zero(regressor - sp.Matrix([[ddqd, dq1, -dq2, -g * sp.sin(q1)]]))
    # f = Phi theta with the regressor typed here
    typed = ddqd * theta[0] + dq1 * theta[1] - dq2 * theta[2] - g * sp.sin(q1) * theta[3]
    assert _zero(output_dynamics.eq38_f() - typed)


def test_eta2_dot_has_no_tau():
    eta2_dot = internal.eta2_dot_any_input()
    assert not eta2_dot.has(tau)
    assert not internal.eq32_eta2_dot().has(tau)


def test_eta2_dot_matches_notes():
    """NOTES: eta2' = -theta1 qd'' - c theta2 q1' + c g theta4 sin q1, c = (theta1 - theta5)/theta1."""
    from derive.symbols import qd, dqd
    c = (theta[0] - theta[4]) / theta[0]
    q1_of_y, dq1_of_y = qd - y, dqd - dy
    notes = -theta[0] * ddqd - c * theta[1] * dq1_of_y + c * g * theta[3] * sp.sin(q1_of_y)
    assert _zero(internal.eq32_eta2_dot() - notes)


def test_alpha_bounds_symbolic():
    assert _zero(lyapunov.eq46_alpha_bound() - sp.sqrt(kp / theta1))
    assert _zero(lyapunov.q_alpha_bound() - kp * kd / (kp * theta1 + kd**2 / 4))


def _q_bound(theta1_value, kp_value=KP, kd_value=KD):
    f = sp.lambdify((kp, kd, theta1), lyapunov.q_alpha_bound(), "math")
    return f(kp_value, kd_value, theta1_value)


def _p_bound(theta1_value, kp_value=KP):
    f = sp.lambdify((kp, theta1), lyapunov.eq46_alpha_bound(), "math")
    return f(kp_value, theta1_value)


def test_q_bound_paper_fit():
    assert _q_bound(PAPER_FIT[0]) == pytest.approx(30 / (3.77 + 2.25), rel=1e-12)
    assert _q_bound(PAPER_FIT[0]) > 2  # the paper's alpha = 2 is admissible
    assert _p_bound(PAPER_FIT[0]) == pytest.approx(math.sqrt(10 / 0.377), rel=1e-12)


def test_q_bound_spong_2001_is_below_the_papers_alpha():
    bound = _q_bound(SPONG_2001[0])
    assert bound == pytest.approx(30 / (20.08 + 2.25), rel=1e-12)
    assert bound == pytest.approx(1.3435, abs=1e-4)
    assert bound < 2


def test_sylvester_bounds_are_exact_at_random_points():
    rng = np.random.default_rng(20160101)
    p_bound = sp.lambdify((kp, theta1), lyapunov.eq46_alpha_bound(), "numpy")
    q_bound = sp.lambdify((kp, kd, theta1), lyapunov.q_alpha_bound(), "numpy")
    P = sp.lambdify((alpha, kp, theta1), lyapunov.eq45_weight_matrix(), "numpy")
    Q = sp.lambdify((alpha, kp, kd, theta1), lyapunov.eq47_dissipation_matrix(), "numpy")
    rel = 1e-3
    for _ in range(200):
        kp_v, kd_v, th_v = 10 ** rng.uniform(-2, 2, size=3)
        pb, qb = p_bound(kp_v, th_v), q_bound(kp_v, kd_v, th_v)
        assert np.linalg.eigvalsh(P(pb * (1 - rel), kp_v, th_v)).min() > 0
        assert np.linalg.eigvalsh(P(pb * (1 + rel), kp_v, th_v)).min() < 0
        assert np.linalg.eigvalsh(Q(qb * (1 - rel), kp_v, kd_v, th_v)).min() > 0
        assert np.linalg.eigvalsh(Q(qb * (1 + rel), kp_v, kd_v, th_v)).min() < 0


# --- model accelerations against NOTES.md, numerically ------------------------------------

def _notes_accelerations(th, q1_v, dq1_v, dq2_v, tau_v, g_v=9.81):
    """NOTES.md: q1'' = phi2 (r1 - r2)/beta, q2'' = (-phi2 r1 + phi1 r2)/beta."""
    t1, t2, t3, t4, t5 = th
    p1 = t1**2 / (t1 - t5)
    p2 = t1 * t5 / (t1 - t5)
    p3, p4, p5 = t4, t2, t3
    beta = p1 * p2 - p2**2
    r1 = p3 * g_v * np.sin(q1_v) - p4 * dq1_v
    r2 = tau_v - p5 * dq2_v
    return p2 * (r1 - r2) / beta, (-p2 * r1 + p1 * r2) / beta


def test_accelerations_match_notes():
    acc = model.accelerations_theta()
    assert not acc.has(q2)
    f = sp.lambdify((theta, q1, dq1, dq2, tau, g), list(acc), "numpy")
    rng = np.random.default_rng(7)
    for _ in range(100):
        t1 = rng.uniform(0.05, 3.0)
        t5 = t1 * rng.uniform(0.01, 0.9)
        th = (t1, rng.uniform(0, 0.1), rng.uniform(0, 0.1), rng.uniform(0.1, 20), t5)
        state = (rng.uniform(-np.pi, 2 * np.pi), rng.uniform(-20, 20), rng.uniform(-200, 200),
                 rng.uniform(-10, 10))
        got = np.array(f(th, *state, 9.81), dtype=float)
        want = np.array(_notes_accelerations(th, *state))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)


# --- RAC closed loop, numerically -----------------------------------------------------------

def test_rac_udot_is_nonpositive_when_gains_satisfy_the_bound():
    udot = lyapunov.eq64_udot_rac()
    symbols = (y, dy, alpha, kp, kd, theta1, delta)
    assert udot.free_symbols <= set(symbols), udot.free_symbols
    f = sp.lambdify(symbols, udot, "numpy")
    q_bound = sp.lambdify((kp, kd, theta1), lyapunov.q_alpha_bound(), "numpy")
    p_bound = sp.lambdify((kp, theta1), lyapunov.eq46_alpha_bound(), "numpy")
    rng = np.random.default_rng(64)
    n = 2000
    kp_v, kd_v, th_v = (10 ** rng.uniform(-2, 2, size=n) for _ in range(3))
    bound = np.minimum(q_bound(kp_v, kd_v, th_v), p_bound(kp_v, th_v))
    a_v = bound * rng.uniform(0.01, 0.999, size=n)
    y_v, dy_v = rng.normal(size=n) * 5, rng.normal(size=n) * 50
    d_v = rng.uniform(0, 1, size=n)
    values = f(y_v, dy_v, a_v, kp_v, kd_v, th_v, d_v)
    assert np.all(values <= 0)
    # and the paper's experiment on paper-fit
    assert np.all(f(y_v, dy_v, 2.0, KP, KD, PAPER_FIT[0], 0.1) <= 0)


def test_rac_udot_with_printed_sign_is_positive_somewhere():
    gamma = laws.rac_adaptation_gains()
    printed = paper.eq63_printed(gamma)
    udot = lyapunov.udot_rac(printed)
    from derive.symbols import ddqd as dd
    symbols = (y, dy, q1, dq1, dq2, dd, *theta_tilde, alpha, kp, kd, theta1, delta, g)
    assert udot.free_symbols <= set(symbols), udot.free_symbols
    f = sp.lambdify(symbols, udot, "numpy")
    rng = np.random.default_rng(63)
    n = 500
    values = f(rng.normal(size=n), rng.normal(size=n), rng.uniform(0, 2 * np.pi, n), rng.normal(size=n),
               rng.normal(size=n) * 10, rng.normal(size=n) * 25, *(rng.normal(size=(4, n))),
               2.0, KP, KD, PAPER_FIT[0], 0.1, 9.81)
    assert np.max(values) > 0
    # the corrected law at the same points stays non-positive
    corrected = sp.lambdify(symbols, lyapunov.udot_rac(-printed), "numpy")
    rng = np.random.default_rng(63)
    values = corrected(rng.normal(size=n), rng.normal(size=n), rng.uniform(0, 2 * np.pi, n), rng.normal(size=n),
                       rng.normal(size=n) * 10, rng.normal(size=n) * 25, *(rng.normal(size=(4, n))),
                       2.0, KP, KD, PAPER_FIT[0], 0.1, 9.81)
    assert np.all(np.asarray(values) <= 0)


def test_p_bound_never_binds_below_the_q_bound():
    """sqrt(kp/theta1) - kp kd/(kp theta1 + kd^2/4) = sqrt(kp/theta1) (kd/2 - sqrt(kp theta1))^2 / (kp theta1 + kd^2/4)
    >= 0 (AM-GM), with equality only at kd = 2 sqrt(kp theta1): Q > 0 already implies P > 0."""
    gap = lyapunov.eq46_alpha_bound() - lyapunov.q_alpha_bound()
    root = sp.sqrt(kp * theta1)
    form = sp.sqrt(kp / theta1) * (kd / 2 - root) ** 2 / (kp * theta1 + kd**2 / 4)
    assert _zero(gap - form)
    assert _zero(gap.subs(kd, 2 * root))
