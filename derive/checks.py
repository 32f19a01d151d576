"""Each equation of the paper that derive/ checks: the derived form against the printed one.

`equation_checks()` is the table of the derivation report and of tests/test_equations.py:
for every equation number, what derive/ computes, what the paper prints, whether they agree,
and, where they do not, the erratum of NOTES.md that explains it and the corrected form that
does agree. `proofs()` lists the statements that are not a single printed equation.
"""
from dataclasses import dataclass
from functools import lru_cache
import random

import sympy as sp

from . import closed_loop, control_laws as laws, internal_dynamics as internal, lyapunov
from . import model, output_dynamics, paper_forms as paper, parameters, reference
from .cache import cached
from .symbols import (PHYSICAL, alpha, dy, eps_bar, eta2, kappa, kd, kp, mu, t, theta, theta_tilde, y)

PROOF_NEURONS = 10  # the paper's L; the NNC identities are checked at this size
SHOWN_NEURONS = 2   # NNC expressions are shown in the report at this size to stay readable
NNC_NUMBERS = ("(39)", "(40)", "(42)", "(43)", "(44)", "(47)", "(47)b")  # the entries that depend on L


@dataclass(frozen=True)
class EquationCheck:
    number: str
    name: str            # the derive/ function that computes it
    title: str
    derived: object
    printed: object
    agrees: bool
    erratum: int | None = None
    corrected: object = None
    corrected_agrees: bool | None = None
    note: str = ""


@dataclass(frozen=True)
class Proof:
    name: str
    statement: str
    holds: bool
    detail: str = ""


def is_zero(expr):
    """Exact symbolic zero test for expressions, matrices and tuples of them."""
    if isinstance(expr, (tuple, list)):
        return all(is_zero(e) for e in expr)
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(e) for e in expr)
    expanded = sp.expand(expr)
    if expanded == 0:  # most identities vanish on expansion
        return True
    if _nonzero_at_a_point(expanded):  # a disagreement: no need for the slow simplify
        return False
    return sp.simplify(expanded) == 0


def _nonzero_at_a_point(expr):
    """True if expr is clearly nonzero at one positive rational point (40 digits); False when
    it is ~0 there or cannot be evaluated (then only simplify can tell)."""
    symbols = sorted(expr.free_symbols, key=str)
    rng = random.Random(len(symbols))
    point = {s: sp.Rational(rng.randint(50, 200), 97) for s in symbols}
    try:
        value = sp.N(expr.xreplace(point), 40)
    except (TypeError, ValueError, ZeroDivisionError):
        return False
    return bool(value.is_number and value.is_finite and abs(value) > 1e-20)


def same(a, b):
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y_) for x, y_ in zip(a, b))
    return is_zero(a - b)


def same_minimum(bounds_a, bounds_b, samples=400, seed=2016):
    """min(bounds_a) == min(bounds_b) on random positive (kp, kd, theta1): the alpha intervals
    of two gain conditions coincide. Min of symbolic bounds does not simplify, hence sampling."""
    rng = random.Random(seed)
    symbols = (kp, kd, theta[0])
    fa = sp.lambdify(symbols, sp.Min(*bounds_a), "math")
    fb = sp.lambdify(symbols, sp.Min(*bounds_b), "math")
    for _ in range(samples):
        point = [10 ** rng.uniform(-3, 3) for _ in symbols]
        a, b = fa(*point), fb(*point)
        if abs(a - b) > 1e-12 * max(abs(a), abs(b)):
            return False
    return True


def _check(number, name, title, derived, printed, erratum=None, corrected=None, note="", compare=same):
    agrees = compare(derived, printed)
    corrected_agrees = None if corrected is None else compare(derived, corrected)
    return EquationCheck(number, name, title, derived, printed, agrees, erratum, corrected,
                         corrected_agrees, note)


def _eq35_check():
    """(35) is a function of time: compare rates and initial values with (34) instead."""
    qd_t = sp.Function("q_d")(t)
    derived, _ = internal.eq35_eta2_solution(qd_t)
    rate, start = internal.eq35_residual(qd_t)
    printed = paper.eq35_printed(qd_t)
    from .symbols import ddqd, dqd, qd
    along = {qd: qd_t, dqd: qd_t.diff(t), ddqd: qd_t.diff(t, 2)}
    eta2_0 = sp.Symbol("eta2_0", real=True)
    printed_rate_ok = is_zero(printed.diff(t).doit() - internal.eq34_zero_dynamics().subs(along))
    printed_start_ok = is_zero(printed.subs(t, 0).doit() - eta2_0)
    derived_ok = is_zero(rate) and is_zero(start)
    return EquationCheck(
        "(35)", "eq35_eta2_solution", "wheel state on the zero dynamics, integrated",
        derived, printed, agrees=printed_rate_ok and printed_start_ok, erratum=1,
        corrected=derived, corrected_agrees=derived_ok,
        note=("derived form: d/dt equals (34) and the value at t = 0 is eta2(0); the printed form "
              f"matches (34)'s rate: {printed_rate_ok}, matches eta2(0): {printed_start_ok}"))


def _check_makers(L):
    """(number, thunk) for every checked equation, in the report's order; the NNC ones at L
    neurons. Thunks, so the entries that do not depend on L are computed once (_fixed_checks)."""
    w_tilde = closed_loop.weight_error(L)
    gamma = laws.rac_adaptation_gains()
    regressor = output_dynamics.eq59_regressor()
    return [
        ('(1)', lambda: _check("(1)", "eq1_model", "M, g(q), fv(q') from the Lagrangian, grouped into phi (Table 1)",
                   model.eq1_model(), paper.eq1())),
        ('(3)', lambda: _check("(3)", "eq3_fz", "drift fz = M^-1 [-g - fv]", model.eq3_fz(), paper.eq3_fz())),
        ('(4)', lambda: _check("(4)", "eq4_gz", "input field gz = M^-1 [0, 1]^T", model.eq4_gz(), paper.eq4_gz())),
        ('(13)', lambda: _check("(13)", "eq13_error_dynamics", "(beta/phi2) e1''", model.eq13_error_dynamics(), paper.eq13())),
        ('(14)-(18)', lambda: _check("(14)-(18)", "eq14_18_theta_of_phi", "theta of phi", parameters.eq14_18_theta_of_phi(),
                   paper.eq14_18())),
        ('(14)-(18)^-1', lambda: _check("(14)-(18)^-1", "phi_of_theta", "phi of theta (solved)", parameters.phi_of_theta(),
                   paper.notes_inverse_map(), note="compared with the inverse map of NOTES.md")),
        ('(21)', lambda: _check("(21)", "eq21_output_dynamics", "theta1 y''", output_dynamics.eq21_output_dynamics(), paper.eq21())),
        ('(22)', lambda: _check("(22)", "eq22_model_based_control", "model-based control = PD + robust term - f(x)",
                   laws.eq22_model_based_control("s"), laws.pd_robust_part("s") - output_dynamics.eq38_f(),
                   note="sgn argument s (NOTES.md); the printed argument is unreadable")),
        ('(24)', lambda: _check("(24)", "eq24_closed_loop_model_based", "closed-loop output dynamics under (22)",
                   closed_loop.eq24_closed_loop_model_based("y"), paper.eq24("y"),
                   note="compared with the printed sign(y); with sgn(s) the same holds")),
        ('(26)', lambda: _check("(26)", "eq26_wheel_closed_loop_model_based", "theta5 q2'' under (22)",
                   closed_loop.eq26_wheel_closed_loop_model_based("y"), paper.eq26("y"))),
        ('(26)c', lambda: _check("(26)c", "wheel_coupling", "(theta1 - theta5)/theta1 = 1 - phi2/phi1",
                   internal.wheel_coupling().subs(dict(zip(theta, parameters.eq14_18_theta_of_phi()))),
                   paper.eq26_coupling_identity()[1], note="erratum 2: the printed coefficient is correct")),
        ('(28)', lambda: _check("(28)", "eq28_eta2", "eta2 = q2'/g2 - e1'/g1", internal.eq28_eta2().subs(internal.de1, dy), paper.eq28())),
        ('(31)', lambda: _check("(31)", "eq31_eta1_dot", "eta1'", internal.eq31_eta1_dot(), paper.eq31())),
        ('(32)', lambda: _check("(32)", "eq32_eta2_dot", "internal dynamics eta2'", internal.eq32_eta2_dot(),
                   paper.eq32_printed(), erratum=1, corrected=paper.eq32_notes())),
        ('(33)', lambda: _check("(33)", "eq33_eta1_dot_zero_dynamics", "zero dynamics eta1'",
                   internal.eq33_eta1_dot_zero_dynamics(), eta2 / theta[4])),
        ('(34)', lambda: _check("(34)", "eq34_zero_dynamics", "zero dynamics eta2'", internal.eq34_zero_dynamics(),
                   paper.eq34_printed(), erratum=1, corrected=paper.eq34_notes())),
        ('(35)', lambda: _eq35_check()),
        ('(38)', lambda: _check("(38)", "eq38_f", "f(x)", output_dynamics.eq38_f(), paper.eq38())),
        ('(39)', lambda: _check("(39)", "eq39_nnc_control", "NNC control law (typed in derive/: a design input)",
                   laws.eq39_nnc_control(L), paper.eq39_printed(L))),
        ('(40)', lambda: _check("(40)", "eq40_nn_estimate", "NN estimate W_hat^T tanh(V^T x_bar), V in R^{5 x L}",
                   laws.eq40_nn_estimate(L), paper.eq40_sum(L), note="with v_ij read as V[j, i] (erratum 3)")),
        ('(42)', lambda: _check("(42)", "eq42_closed_loop_nnc", "closed-loop output dynamics under (39)",
                   closed_loop.eq42_closed_loop_nnc(L), paper.eq42(L, w_tilde))),
        ('(43)', lambda: _check("(43)", "eq43_nnc_adaptation", "NNC adaptation law, sigma-modification (typed: a design input)",
                   laws.eq43_nnc_adaptation(L), paper.eq43_printed(L))),
        ('(44)', lambda: _check("(44)", "eq44_weight_error_dynamics", "W_tilde' = -W_hat'",
                   closed_loop.eq44_weight_error_dynamics(L), paper.eq44(L))),
        ('(46)', lambda: _check("(46)", "eq46_alpha_bound", "P > 0 (Sylvester on (45))", lyapunov.eq46_alpha_bound(),
                   paper.eq46_printed_bound(), erratum=4, corrected=sp.sqrt(kp / theta[0]))),
        ('(47)', lambda: _check("(47)", "eq47_udot_nnc_before_adaptation", "U' along (41)-(42)",
                   lyapunov.eq47_udot_nnc_before_adaptation(L),
                   paper.eq47(L, w_tilde, lyapunov.weight_error_rates(L)))),
        ('(47)b', lambda: _check("(47)b", "udot_nnc", "U' along (41)-(44)", lyapunov.udot_nnc(L),
                   paper.eq47_after_adaptation(laws.nn_ideal_weights(L), w_tilde))),
        ('(48)', lambda: _check("(48)", "eq48_delta_bound", "robust gain needed by the NNC", lyapunov.eq48_delta_bound(),
                   paper.eq48_printed_bound(), erratum=4, corrected=eps_bar + kappa * mu**2 / 4)),
        ('(49)', lambda: _check("(49)", "q_alpha_bound", "Q > 0 (Sylvester on (47))", (lyapunov.q_alpha_bound(),),
                   paper.eq49_printed_bounds(), compare=same_minimum,
                   note="(49) is exactly Q > 0, and Q > 0 implies P > 0 (proof p_bound_implied)")),
        ('(50)', lambda: _check("(50)", "eq50_alpha_bounds", "U > 0 and U' <= 0 (NNC)",
                   (lyapunov.eq46_alpha_bound(), lyapunov.q_alpha_bound()), paper.eq50_printed_bounds(),
                   compare=same_minimum, note="kd/theta1 never binds (proof below)")),
        ('(51)', lambda: _check("(51)", "eq51_rac_control", "RAC control law (typed in derive/: a design input)",
                   laws.eq51_rac_control(), paper.eq51_printed())),
        ('(56)', lambda: _check("(56)", "eq56_rac_control_rewritten", "(51) in theta_tilde", closed_loop.eq56_rac_control_rewritten(),
                   paper.eq56())),
        ('(58)', lambda: _check("(58)", "eq58_closed_loop_rac", "closed-loop output dynamics under (51)",
                   closed_loop.eq58_closed_loop_rac(), paper.eq58())),
        ('(59)', lambda: _check("(59)", "eq59_regressor", "regressor Phi = df/dtheta", regressor, paper.eq59())),
        ('(62)', lambda: _check("(62)", "eq62_udot_rac_before_adaptation", "U' along (57)-(58)",
                   lyapunov.eq62_udot_rac_before_adaptation(), paper.eq62(lyapunov.parameter_error_rates(), gamma))),
        ('(63)', lambda: _check("(63)", "eq63_rac_adaptation", "adaptation law for theta_hat",
                   laws.eq63_rac_adaptation(regressor), paper.eq63_printed(gamma), erratum=5,
                   corrected=-paper.eq63_printed(gamma),
                   note="printed as theta' = -Gamma Phi^T s: the law of theta_tilde; theta_hat' has the other sign")),
        ('(64)', lambda: _check("(64)", "eq64_udot_rac", "U' under (63)", lyapunov.eq64_udot_rac(), paper.eq64())),
        ('(65)', lambda: _check("(65)", "q_alpha_bound", "Q > 0 for the RAC", (lyapunov.q_alpha_bound(),),
                   (paper.eq65_printed_bound(),), compare=same_minimum,
                   note="(65) is Q > 0; P > 0 follows from it (proof p_bound_implied), so (65) equals (66)")),
        ('(66)', lambda: _check("(66)", "eq50_alpha_bounds", "U > 0 and U' <= 0 (RAC)",
                   (lyapunov.eq46_alpha_bound(), lyapunov.q_alpha_bound()), paper.eq50_printed_bounds(),
                   compare=same_minimum)),
        ('(67)', lambda: _check("(67)", "eq67_pid_control", "PID baseline, z = int_0^t y (typed: a design input)",
                   laws.eq67_pid_control(), paper.eq67_printed())),
        ('(69)', lambda: _check("(69)", "eq69_reference", "desired trajectory (typed: a design input)",
                   reference.eq69_reference()[0], paper.eq69_printed())),
    ]


@lru_cache(maxsize=None)
def _fixed_checks():
    return {number: make() for number, make in _check_makers(PROOF_NEURONS) if number not in NNC_NUMBERS}


@cached
def equation_checks(neurons=PROOF_NEURONS):
    """Every checked equation; the NNC ones at L = neurons."""
    fixed = _fixed_checks()
    return [fixed[number] if number in fixed else make() for number, make in _check_makers(neurons)]


@cached
def proofs():
    L = PROOF_NEURONS
    from . import mechanics  # sympy.physics.mechanics takes 0.3 s to import: only when proving
    lagrange = mechanics.lagranges_method_model()
    physical = model.euler_lagrange_physical()
    printed_sign = paper.eq63_printed(laws.rac_adaptation_gains())
    items = [
        Proof("grouping", "M, g, fv of the Lagrangian depend on the physical parameters only through phi1..phi5 (Table 1)",
              not any(m.free_symbols & set(PHYSICAL) for m in model.eq1_model())),
        Proof("lagranges_method", "sympy.physics.mechanics (LagrangesMethod, rigid bodies) gives the same M, g, fv and u = [0, tau]",
              same(tuple(lagrange[:3]), tuple(physical)) and same(lagrange[3], model.input_vector())),
        Proof("f_is_linear", "f(x) = Phi theta with Phi = df/dtheta (59), and f does not depend on theta5",
              is_zero(output_dynamics.f_minus_regressor_times_theta()) and not output_dynamics.eq38_f().has(theta[4])),
        Proof("normal_form", "(d eta/dx) g(x) = 0 for eta = (q2, q2'/g2 - e1'/g1): valid normal-form coordinates",
              is_zero(internal.normal_form_condition())),
        Proof("eta2_no_tau", "eta2' has no tau term, so it is the same for every control law",
              is_zero(internal.eta2_dot_tau_coefficient())),
        Proof("eta2_solution", "(35) with initial values satisfies (34) and starts at eta2(0)",
              all(is_zero(r) for r in internal.eq35_residual())),
        Proof("wheel_undamped", "under (22) theta5 q2'' has no q2' term: the wheel has no net damping",
              is_zero(closed_loop.wheel_damping_under_model_based())),
        Proof("nnc_lyapunov", f"U' of (45) along (41)-(44) equals the form after (47) (L = {L})",
              same(lyapunov.udot_nnc(L), paper.eq47_after_adaptation(laws.nn_ideal_weights(L), closed_loop.weight_error(L)))),
        Proof("completing_square", "kappa|s|(mu n - n^2) = -kappa|s|(n - mu/2)^2 + kappa|s| mu^2/4 (before (48))",
              is_zero(lyapunov.completing_the_square_residual())),
        Proof("rac_lyapunov", "with theta_hat' = +Gamma Phi^T s, U' of (61) is -x^T Q x - delta|s| (64)",
              same(lyapunov.eq64_udot_rac(), paper.eq64())),
        Proof("rac_printed_sign", "with the printed sign applied to theta_hat, U' keeps 2 s Phi theta_tilde: not sign-definite",
              same(lyapunov.udot_rac(printed_sign) - paper.eq64(),
                   2 * (output_dynamics.eq59_regressor() * sp.Matrix(theta_tilde))[0] * (alpha * y + dy))),
        Proof("p_bound_implied", "sqrt(kp/theta1) >= kp kd/(kp theta1 + kd^2/4): the gap times "
              "(kp theta1 + kd^2/4)/sqrt(kp/theta1) is (sqrt(kp theta1) - kd/2)^2, so (46) never binds once Q > 0",
              is_zero(lyapunov.p_bound_never_binds_residual())),
        Proof("kd_bound_implied", "kd/theta1 > kp kd/(kp theta1 + kd^2/4) for all positive gains: kd/theta1 never binds",
              bool(lyapunov.q22_bound_is_implied().is_positive), str(lyapunov.q22_bound_is_implied())),
    ]
    return items
