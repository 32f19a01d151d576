"""Normal form (27)-(29), internal dynamics (31)-(32), zero dynamics (33)-(34) and (35).

The state is x = [e1, e1', q2, q2'] (after (30)); the input vector field g(x) = d x'/d tau is
read off the model, and eta2 = q2'/g2 - e1'/g1 (28) is checked to satisfy (d eta/dx) g = 0, so
eta2' cannot contain tau whatever the control law is.
"""
from functools import lru_cache

import sympy as sp

from . import model, parameters
from .cache import cached
from . import reference
from .control_laws import wheel_regulation_gain
from .symbols import (ddqd, dq1, dq2, dqd, dy, eta2, g, q1, q2, qd, t, tau, theta, y)

e1, de1 = sp.symbols("e1 de1", real=True)


def error_state():
    """x = [e1, e1', q2, q2']."""
    return sp.Matrix([e1, de1, q2, dq2])


def _to_error_coordinates():
    """q1 = qd - e1, q1' = qd' - e1' (10), (12)."""
    return {q1: qd - e1, dq1: dqd - de1}


@lru_cache(maxsize=None)
def error_state_dynamics():
    """x' = f(x) + g(x) tau in the error coordinates, with qd, qd', qd'' as exogenous signals."""
    ddq1, ddq2 = model.accelerations_theta()
    xdot = sp.Matrix([de1, ddqd - ddq1, dq2, ddq2])
    return xdot.subs(_to_error_coordinates()).applyfunc(sp.expand)


def input_vector_field():
    """g(x) = d x'/d tau = [0, g1, 0, g2]^T."""
    return error_state_dynamics().diff(tau).applyfunc(sp.simplify)


def eq27_eta1():
    """(27): eta1 = q2."""
    return q2


def eq28_eta2():
    """(28): eta2 = q2'/g2 - e1'/g1, which is theta5 q2' - theta1 e1'."""
    _, g1, _, g2 = input_vector_field()
    return sp.simplify(dq2 / g2 - de1 / g1)


def normal_form_condition():
    """(d eta / dx) g(x): must be [0, 0] for (27)-(28) to be valid normal-form coordinates."""
    eta = sp.Matrix([eq27_eta1(), eq28_eta2()])
    return (eta.jacobian(error_state()) * input_vector_field()).applyfunc(sp.simplify)


def eq31_eta1_dot():
    """(31): eta1' = q2' expressed in eta2 and y' = e1'."""
    (solution,) = sp.solve(sp.Eq(eta2, eq28_eta2().subs(de1, dy)), dq2)
    return sp.simplify(solution)


@lru_cache(maxsize=None)
def eta2_dot_any_input():
    """eta2' along the model with tau left free: the derivative of (28) before any control law."""
    eta = sp.Matrix([eq28_eta2()])
    return sp.expand((eta.jacobian(error_state()) * error_state_dynamics())[0])


def eta2_dot_tau_coefficient():
    """d eta2' / d tau: zero, so no control law can act on eta2 directly."""
    return sp.simplify(eta2_dot_any_input().diff(tau))


def wheel_coupling():
    """c = (theta1 - theta5)/theta1 = theta1 theta5/beta = 1 - phi2/phi1 (26), (32)."""
    return sp.factor(theta[0] * theta[4] / parameters.theta_beta())


def eq32_eta2_dot():
    """(32): eta2' in the output y and the reference (q1 = qd - y), corrected (erratum 1)."""
    return sp.expand(eta2_dot_any_input().subs({e1: y, de1: dy}))


def eq34_zero_dynamics():
    """(33)-(34): the internal dynamics on y = y' = 0, i.e. q1 = qd."""
    return sp.expand(eq32_eta2_dot().subs({y: 0, dy: 0}))


def eq33_eta1_dot_zero_dynamics():
    """(33): eta1' = eta2/theta5 on y' = 0."""
    return eq31_eta1_dot().subs(dy, 0)


@cached
def zero_dynamics_coefficients():
    """c2 = theta2 theta5/beta and c4 = g theta4 theta5/beta of (35) (the paper's /alpha is /beta)."""
    beta = parameters.theta_beta()
    return sp.simplify(theta[1] * theta[4] / beta), sp.simplify(g * theta[3] * theta[4] / beta)


def eq35_eta2_solution(reference=None):
    """(35): eta2(t) by integrating (34) from 0 to t, with the initial-value terms.

    `reference` is qd as a function of t; by default an arbitrary twice-differentiable qd(t).
    Returns (eta2(t), qd(t)); the integral of sin(qd) stays unevaluated.
    """
    qd_t = reference if reference is not None else sp.Function("q_d")(t)
    s = sp.Symbol("s", real=True)
    eta2_0 = sp.Symbol("eta2_0", real=True)
    c2, c4 = zero_dynamics_coefficients()
    d_qd = qd_t.diff(t)
    integral = sp.Integral(sp.sin(qd_t.subs(t, s)), (s, 0, t))
    value = eta2_0 + theta[0] * (-(d_qd - d_qd.subs(t, 0)) - c2 * (qd_t - qd_t.subs(t, 0)) + c4 * integral)
    return value, qd_t


def eq35_residual(reference=None):
    """d/dt (35) minus (34) along qd(t), and (35) at t = 0 minus eta2(0): both must vanish."""
    value, qd_t = eq35_eta2_solution(reference)
    along = {qd: qd_t, dqd: qd_t.diff(t), ddqd: qd_t.diff(t, 2)}
    rate = sp.simplify(value.diff(t).doit() - eq34_zero_dynamics().subs(along))
    start = sp.simplify(value.subs(t, 0).doit() - sp.Symbol("eta2_0", real=True))
    return rate, start


# --- The wheel-speed regulation (beyond the paper): its effect on the zero dynamics ----------

def period_average_over_reference(expr):
    """The mean of expr over one period of (69), qd = a sin(u) + b, u = omega t, for an expr
    linear in cos(qd) and sin(qd) (the coefficients free of qd): by Bessel's integral
    (1/2 pi) int cos(a sin u) du = J0(a), and sin(a sin u) is odd in u, so <cos qd> = J0(a) cos b,
    <sin qd> = J0(a) sin b."""
    a, b = reference.amplitude, reference.offset
    expr = sp.expand(sp.expand_trig(expr))
    cos_part, sin_part = expr.coeff(sp.cos(qd)), expr.coeff(sp.sin(qd))
    rest = sp.expand(expr - cos_part * sp.cos(qd) - sin_part * sp.sin(qd))
    if qd in (cos_part.free_symbols | sin_part.free_symbols | rest.free_symbols):
        raise ValueError(f"period_average_over_reference: not linear in cos(qd), sin(qd): {expr}")
    return sp.simplify(rest + sp.besselj(0, a) * (cos_part * sp.cos(b) + sin_part * sp.sin(b)))


def eta2_rate_per_output_offset():
    """G = d<eta2'>/d<y>: how a constant offset y of the output (q1 = qd - y) moves the period mean
    of (32) (y' = 0; the terms in qd', qd'' average to zero). g theta4 (1 - theta5/theta1) J0(a)
    (-cos b): positive about the hanging position (b = pi), negative upright."""
    slope = sp.diff(eq32_eta2_dot().subs(dy, 0), y).subs(y, 0)
    return period_average_over_reference(slope)


def wheel_regulation_rate():
    """lambda of <q2'>' = -lambda <q2'> + d/theta5 under the PID's regulated integral
    z' = y + k_w q2' (derive.control_laws.pid_integrator_wheel_regulated). In the period mean
    <e1'> = 0, so <eta2> = theta5 <q2'> (28); the integral holds <y> = -k_w <q2'>; hence
    theta5 <q2'>' = G <y> + d = -G k_w <q2'> + d, with G of eta2_rate_per_output_offset and d any
    bias of (32) (an encoder's half count, the velocity filter's lag, Coulomb friction). The paper's
    zero dynamics are lambda = 0: d integrates, the wheel drifts. With k_w G > 0 the mean wheel
    speed settles at d/(G k_w) while the pendulum holds <y> = -d/G, the offset whose gravity
    torque balances d (the same for any k_w): the internal dynamics become exponentially stable
    in the mean, the output's tracking unchanged but for that offset and the ripple k_w q2'
    puts through the integral (ki k_w |q2'~|/omega volts at the reference's frequency)."""
    return sp.simplify(eta2_rate_per_output_offset() * wheel_regulation_gain / theta[4])
