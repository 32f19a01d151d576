"""The errata of NOTES.md, each tested on its substance (derive/errata.py names these tests).

The registry's verdicts (errata.errata()[i].holds) are checked only in the last test; every
erratum test recomputes its evidence from derive/ and paper_forms.py directly.
"""
import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from sympy.physics import units

from derive import closed_loop, control_laws as laws, errata, internal_dynamics as internal
from derive import lyapunov, model, output_dynamics, paper_forms as paper, parameters
from derive.symbols import (alpha, ddqd, delta, dq1, dq2, dqd, dy, eps, eps_bar, g, kappa, kd, kp,
                            mu, phi, q1, qd, t, theta, theta_tilde, y)

phi1, phi2, phi3, phi4, phi5 = phi
theta1, theta2, theta3, theta4, theta5 = theta
REPO = Path(__file__).resolve().parents[1]


def _zero(expr):
    if isinstance(expr, sp.MatrixBase):
        return all(_zero(e) for e in expr)
    return sp.simplify(sp.expand(expr)) == 0


def _beta_theta():
    return theta1**2 * theta5 / (theta1 - theta5)


def test_erratum_1_internal_dynamics_coefficients():
    derived = internal.eq32_eta2_dot()
    # printed (32): /alpha and g theta1 -- differs from the derivation
    assert not _zero(paper.eq32_printed() - derived)
    # also numerically, at a point (so the difference is not a simplification artefact)
    point = {theta1: 0.377, theta2: 0.005, theta3: 0.0119, theta4: 2.356, theta5: 0.00754, alpha: 2,
             g: 9.81, qd: 3.0, dqd: 1.0, ddqd: -2.0, y: 0.1, dy: 0.2}
    assert abs(float((paper.eq32_printed() - derived).subs(point))) > 1e-6
    # NOTES form agrees
    assert _zero(paper.eq32_notes() - derived)
    # the corrected coefficients of erratum 1, written here: theta2 theta5/beta and g theta4 theta5/beta
    beta = _beta_theta()
    corrected = theta1 * (-ddqd - theta2 * theta5 / beta * (dqd - dy) + g * theta4 * theta5 / beta * sp.sin(qd - y))
    assert _zero(corrected - derived)
    # only replacing alpha by beta is not enough: the g term needs theta4, not theta1
    assert not _zero(paper.eq32_printed().subs(alpha, beta) - derived)
    assert internal.zero_dynamics_coefficients() == tuple(
        sp.simplify(c) for c in (theta2 * theta5 / beta, g * theta4 * theta5 / beta))
    # (34) likewise
    assert not _zero(paper.eq34_printed() - internal.eq34_zero_dynamics())
    assert _zero(paper.eq34_notes() - internal.eq34_zero_dynamics())
    # (35) on the paper's reference qd = a sin(w t) + b: printed at t = 0 is not eta2(0) when qd'(0) != 0
    a, w, b = sp.symbols("a omega b", positive=True)
    reference = a * sp.sin(w * t) + b
    eta2_0 = sp.Symbol("eta2_0", real=True)
    printed = paper.eq35_printed(reference)
    start = sp.simplify(printed.subs(t, 0).doit() - eta2_0)
    assert reference.diff(t).subs(t, 0) != 0
    assert start != 0
    assert start.subs({a: 0.25, w: 10, b: sp.pi, alpha: 2, theta1: 0.377, theta2: 0.005, theta5: 0.00754}) != 0
    # the derived (35) starts at eta2(0) and its rate is (34)
    derived35, _ = internal.eq35_eta2_solution(reference)
    assert _zero(derived35.subs(t, 0).doit() - eta2_0)
    along = {qd: reference, dqd: reference.diff(t), ddqd: reference.diff(t, 2)}
    assert _zero(derived35.diff(t).doit() - internal.eq34_zero_dynamics().subs(along))


def test_erratum_2_wheel_coupling():
    printed_c, notes_c = paper.eq26_coupling_identity()
    theta_of_phi = dict(zip(theta, parameters.eq14_18_theta_of_phi()))
    assert _zero(printed_c.subs(theta_of_phi) - notes_c)
    assert _zero(printed_c.subs(theta_of_phi) - (1 - phi2 / phi1))
    # derive's c equals the printed coefficient, also as theta1 theta5/beta
    assert _zero(internal.wheel_coupling() - printed_c)
    assert _zero(internal.wheel_coupling() - theta1 * theta5 / parameters.theta_beta())
    # and the printed (26) is the derived closed-loop wheel equation (with the printed sign(y))
    assert _zero(closed_loop.eq26_wheel_closed_loop_model_based("y") - paper.eq26("y"))
    # the coefficient of q1' in theta5 q2'' under (22) is -c theta2
    wheel = closed_loop.eq26_wheel_closed_loop_model_based("s")
    assert _zero(wheel.diff(dq1) + printed_c * theta2)


def test_erratum_3_input_weight_shape():
    L = 10
    xb = laws.nn_augmented_input()
    assert xb.shape == (5, 1)
    v4 = sp.Matrix(4, L, lambda j, i: sp.Symbol(f"u_{j}_{i}", real=True))
    with pytest.raises(sp.ShapeError):
        v4.T * xb
    V = laws.nn_input_weights(L)
    assert V.shape == (5, L)
    x = laws.nn_input()
    w = laws.nn_output_weights(L)
    # (40) as a sum over v_ij with v_ij = V[j, i], written here
    total = sum(w[i] * sp.tanh(sum(V[j, i] * x[j - 1] for j in range(1, 5)) + V[0, i]) for i in range(L))
    assert _zero(laws.eq40_nn_estimate(L) - total)
    assert _zero(laws.eq40_nn_estimate(L) - paper.eq40_sum(L))
    # the indexing is transposed: reading v_ij as V[i, j] does not even fit the matrix
    with pytest.raises(IndexError):
        [V[i, j] for i in range(L) for j in range(5)]


def test_erratum_4_gain_conditions():
    P = sp.lambdify((alpha, kp, theta1), lyapunov.eq45_weight_matrix(), "numpy")
    kp_v, th_v = 10.0, 0.377
    printed = float(paper.eq46_printed_bound().subs({kp: kp_v, theta1: th_v}))
    correct = float(lyapunov.eq46_alpha_bound().subs({kp: kp_v, theta1: th_v}))
    assert correct == pytest.approx(np.sqrt(kp_v / th_v))
    a_v = 1.5 * correct
    assert a_v < printed  # satisfies the printed (46)
    eigs = np.linalg.eigvalsh(P(a_v, kp_v, th_v))
    assert eigs.min() < 0 < eigs.max()  # P indefinite: U is not a Lyapunov function
    assert not _zero(lyapunov.eq46_alpha_bound() - paper.eq46_printed_bound())

    # (48): with eps itself (which may be negative) the |s| terms of U' can be positive
    s, n = sp.symbols("s n", real=True)
    terms = s * eps - delta * sp.Abs(s) + kappa * sp.Abs(s) * (mu * n - n**2)
    f = sp.lambdify((s, n, eps, delta, kappa, mu), terms, "numpy")
    eps_v, delta_v, kappa_v, mu_v = -1.0, 0.1, 0.1, 1.0
    assert delta_v > float(paper.eq48_printed_bound().subs({eps: eps_v, kappa: kappa_v, mu: mu_v}))
    assert f(-1.0, mu_v / 2, eps_v, delta_v, kappa_v, mu_v) > 0
    # with delta above the derived bound (eps_bar >= |eps|) they are never positive
    bound = sp.lambdify((eps_bar, kappa, mu), lyapunov.eq48_delta_bound(), "numpy")
    rng = np.random.default_rng(48)
    for _ in range(200):
        eps_bar_v, kappa_v, mu_v = rng.uniform(0, 2, 3)
        delta_v = bound(eps_bar_v, kappa_v, mu_v) * (1 + 1e-9) + 1e-12
        s_v, n_v = rng.normal(size=50) * 10, np.abs(rng.normal(size=50)) * 3
        eps_v = rng.uniform(-eps_bar_v, eps_bar_v, size=50)
        assert np.all(f(s_v, n_v, eps_v, delta_v, kappa_v, mu_v) <= 1e-12)

    # (49)/(65) are the Q condition: at the printed alpha bound of (65) Q is singular
    Q = sp.lambdify((alpha, kp, kd, theta1), lyapunov.eq47_dissipation_matrix(), "numpy")
    q65 = float(paper.eq65_printed_bound().subs({kp: 10, kd: 3, theta1: th_v}))
    assert abs(np.linalg.det(Q(q65, 10, 3, th_v))) < 1e-9
    assert np.linalg.eigvalsh(Q(q65 * 0.999, 10, 3, th_v)).min() > 0
    assert np.linalg.eigvalsh(Q(q65 * 1.001, 10, 3, th_v)).min() < 0


def test_erratum_5_adaptation_sign():
    gamma = laws.rac_adaptation_gains()
    printed = paper.eq63_printed(gamma)
    regressor = output_dynamics.eq59_regressor()
    s = alpha * y + dy
    cross = 2 * s * (regressor * sp.Matrix(theta_tilde))[0]
    assert _zero(lyapunov.udot_rac(printed) - paper.eq64() - cross)
    # the corrected sign is exactly the negative of the printed law, and it gives (64)
    corrected = laws.eq63_rac_adaptation(regressor)
    assert _zero(corrected + printed)
    assert _zero(lyapunov.udot_rac(corrected) - paper.eq64())
    # the cross term is not sign-definite: it changes sign with theta_tilde
    point = {y: 0.1, dy: 0.2, alpha: 2, ddqd: -25, dq1: 1, dq2: 10, q1: 3, g: 9.81,
             theta_tilde[0]: 0.1, theta_tilde[1]: 0, theta_tilde[2]: 0, theta_tilde[3]: 0}
    flipped = {**point, theta_tilde[0]: -0.1}
    assert float(cross.subs(point)) * float(cross.subs(flipped)) < 0


def test_erratum_6_friction_units():
    torque = units.newton * units.meter
    angular_velocity = units.radian / units.second
    derived = errata.friction_units()
    assert sp.simplify(derived - units.newton * units.meter * units.second / units.radian) == 0
    # fv q' must be a torque
    assert sp.simplify(derived * angular_velocity / torque) == 1
    printed = units.newton * units.meter * units.radian / units.second
    ratio = sp.simplify(printed * angular_velocity / torque)
    assert ratio != 1
    assert ratio.has(units.second)  # off by 1/s^2 even if radians are treated as dimensionless
    assert paper.table1_units_of_friction() == "N*m*rad/s"


def test_erratum_7_wheel_boundedness():
    wheel = closed_loop.eq26_wheel_closed_loop_model_based("s")
    assert _zero(wheel.diff(dq2))  # no q2' term under (22): theta3 is cancelled exactly
    # while the open-loop wheel is damped by theta3
    open_loop = sp.expand(theta5 * model.accelerations_theta()[1])
    assert _zero(open_loop.diff(dq2) + theta3)
    # eta2' is driven by sin(qd - y): y -> 0 alone does not bound its integral
    eta2_dot = internal.eq32_eta2_dot()
    assert eta2_dot.has(sp.sin(qd - y))
    c4 = internal.zero_dynamics_coefficients()[1]
    S = sp.Symbol("S")
    assert _zero(eta2_dot.subs(sp.sin(qd - y), S).diff(S) - theta1 * c4)
    # e.g. qd = pi and y = 1/(1 + t) -> 0: int_0^T sin(qd - y) grows like log T
    t_grid = np.concatenate([[0.0], np.logspace(-3, 8, 200001)])
    integrand = np.sin(np.pi - 1 / (1 + t_grid))
    integral = np.concatenate([[0.0], np.cumsum(np.diff(t_grid) * (integrand[1:] + integrand[:-1]) / 2)])
    at = lambda T: integral[np.searchsorted(t_grid, T)]
    assert at(1e8) > 15
    assert at(1e8) - at(1e4) == pytest.approx(np.log(1e4), rel=1e-2)


def test_erratum_8_excitation():
    a, w = sp.Symbol("a", positive=True), sp.Symbol("omega", positive=True)
    reference = a * sp.sin(w * t) + sp.pi
    # theta1 and theta4 columns of Phi theta along qd on y = 0 (q1 = qd)
    combined = theta1 * reference.diff(t, 2) - theta4 * g * sp.sin(reference)
    first_order = sp.series(combined, a, 0, 2).removeO()
    expected = a * sp.sin(w * t) * (g * theta4 - w**2 * theta1)
    assert _zero(first_order - expected)
    assert _zero(errata.regressor_excitation() - expected)
    # with w = 10 only 100 theta1 - g theta4 is excited: shifting theta along (g, 100) is invisible
    # to first order; numerically the residual is O(a^3)
    ts = np.linspace(0, 2 * np.pi / 10, 2001)
    a_v, g_v = 0.25, 9.81
    qd_v = a_v * np.sin(10 * ts) + np.pi
    col1, col4 = -a_v * 100 * np.sin(10 * ts), -g_v * np.sin(qd_v)
    shift = col1 * g_v + col4 * 100
    assert np.max(np.abs(shift)) < 0.02 * np.max(np.abs(col1 * g_v))
    gram = np.array([[col1 @ col1, col1 @ col4], [col1 @ col4, col4 @ col4]])
    assert np.linalg.cond(gram) > 1e4


NOTES = REPO / "docs" / "paper_notes.md"  # the team's NOTES.md, kept in the repository


def test_every_notes_erratum_is_registered():
    notes = NOTES
    text = notes.read_text(encoding="utf-8")
    match = re.search(r"^## Errata.*?$(.*?)(?=^## |\Z)", text, re.M | re.S)
    assert match, "NOTES.md has no '## Errata' section"
    numbers = {int(m) for m in re.findall(r"^(\d+)\.\s", match.group(1), re.M)}
    assert numbers, "no numbered errata found in NOTES.md"
    registered = {e.number: e for e in errata.errata()}
    assert numbers <= set(registered), f"NOTES errata missing from derive/errata.py: {numbers - set(registered)}"
    for number in sorted(numbers):
        entry = registered[number]
        assert entry.holds, f"erratum {number} does not hold: {entry.evidence}"
        path, _, name = entry.test.partition("::")
        assert Path(path).name == Path(__file__).name, entry.test
        assert callable(globals().get(name)) and name.startswith("test_"), f"{entry.test} is not a test here"
