"""The paper's control and adaptation laws as SymPy expressions.

These are the design inputs of the paper, written once as printed (with the corrections of
NOTES.md: the sign argument of (22), the 5 x L shape of V, the sign of (63)). Their
consequences (closed loops, Lyapunov derivatives) are derived in closed_loop.py and
lyapunov.py; codegen/ turns them into C.
"""
from functools import lru_cache

import sympy as sp

from .symbols import (ddqd, delta, dq1, dq2, dy, g, kappa, kd, ki, kp, q1, sliding_variable,
                      theta, theta_hat, y, z)

SIGN_ARGUMENTS = ("s", "y")


def sign_term_argument(sign_argument="s"):
    """The argument of sgn() in (22). The text is unreadable there; (39) and (51) use s."""
    if sign_argument == "s":
        return sliding_variable()
    if sign_argument == "y":
        return y
    raise ValueError(f"sign_argument: expected one of {SIGN_ARGUMENTS}, got {sign_argument!r}")


def pd_robust_part(sign_argument="s"):
    """-kp y - kd y' - delta sgn(.): the feedback part shared by (22), (39) and (51)."""
    return -kp * y - kd * dy - delta * sp.sign(sign_term_argument(sign_argument))


def eq22_model_based_control(sign_argument="s"):
    """(22): input-output linearising control with the true theta."""
    th1, th2, th3, th4 = theta[:4]
    return (pd_robust_part(sign_argument) - th1 * ddqd - th2 * dq1 + th3 * dq2
            + th4 * g * sp.sin(q1))


def coulomb_compensation():
    """Beyond the paper: the feed-forward that removes the Coulomb friction of derive/friction.py
    from the output dynamics. Coulomb friction adds Delta to q1'' (derive.model); tau moves q1'' by
    d q1''/d tau per volt, so tau + delta with delta = -Delta / (d q1''/d tau) leaves q1'', hence
    e1'' and the closed loop of (22), as without it: delta = c2 sgn(q2') - c1 sgn(q1') with the
    plant's smooth sign, evaluated on the velocity estimates. On the internal dynamics: the wheel's
    momentum phi2 (q1' + q2') changes by tau - phi5 q2' - c2 sgn(q2'), so with the feed-forward it
    sees the law of (22), its viscous friction and -c1 sgn(q1') (the wheel's Coulomb torque is
    supplied by the motor); the zero dynamics (32)-(35) keep their form with that small torque."""
    from . import model
    from .symbols import tau
    gain = sp.diff(model.plant_accelerations_theta()[0], tau)
    return sp.simplify(-model.coulomb_accelerations_theta()[0] / gain)


def eq22_model_based_control_compensated(sign_argument="s"):
    """(22) with the Coulomb compensation (beyond the paper; configs: model_based.friction_compensation)."""
    return eq22_model_based_control(sign_argument) + coulomb_compensation()


def eq51_rac_control():
    """(51): (22) with theta1..theta4 replaced by their estimates."""
    h1, h2, h3, h4 = theta_hat
    return pd_robust_part("s") - h1 * ddqd - h2 * dq1 + h3 * dq2 + h4 * g * sp.sin(q1)


def eq51_rac_control_compensated():
    """(51) with the Coulomb compensation (beyond the paper; configs: rac.friction_compensation): the
    levels are fed forward as identified, not adapted, so (63) adapts theta_hat to the rest."""
    return eq51_rac_control() + coulomb_compensation()


def rac_adaptation_gains():
    """Gamma = diag(gamma1..gamma4), positive definite (section 6: diag(0.01, 1e-5, 1e-5, 1))."""
    return sp.diag(*sp.symbols("gamma1:5", positive=True))


def eq63_rac_adaptation(regressor):
    """(63) for the estimate: theta_hat' = + Gamma Phi^T s.

    The paper prints theta' = -Gamma Phi^T s for the error theta_tilde = theta - theta_hat
    (52)-(55); for theta_hat the sign flips (NOTES.md, erratum 5; proven in lyapunov.py).
    """
    return rac_adaptation_gains() * regressor.T * sliding_variable()


def eq67_pid_control():
    """(67): tau = -kp y - ki int(y) - kd y', with z = int_0^t y."""
    return -kp * y - ki * z - kd * dy


def pid_integrator():
    """z' = y: the state behind the integral of (67)."""
    return y


# Beyond the paper (configs: gains.wheel_regulation; 0, the paper's (67), by default): k_w in rad
# per rad/s of wheel speed.
wheel_regulation_gain = sp.Symbol("k_w", real=True)


def pid_integrator_wheel_regulated():
    """Wheel-speed regulation of the PID (beyond the paper): z' = y + k_w q2'. The integral of (67)
    then forces the period mean <y> = -k_w <q2'> instead of <y> = 0: a spinning wheel tilts the
    pendulum's mean angle, whose gravity torque the wheel must balance, and that decelerates it.
    Its effect on the zero dynamics (34), which alone only integrate (the wheel speed has no
    restoring term, so any bias of <y> drifts it to the back-EMF limit), is derived in
    derive.internal_dynamics.wheel_regulation_rate: the averaged wheel speed decays at that rate."""
    return y + wheel_regulation_gain * dq2


# --- Neural network controller (39), (40), (43) -------------------------------------------

def nn_input():
    """x = [q1, q1', q2', qd'']^T in R^4 (section 4)."""
    return sp.Matrix([q1, dq1, dq2, ddqd])


def nn_augmented_input():
    """x_bar = [1, x^T]^T in R^5: the leading 1 carries the thresholds v0i."""
    return sp.Matrix([1, *nn_input()])


@lru_cache(maxsize=None)
def nn_input_weights(neurons):
    """V in R^{5 x L} (erratum 3: the paper's 'R^{4 x L}' omits the threshold row)."""
    return sp.Matrix(5, neurons, lambda j, i: sp.Symbol(f"v_{j}_{i + 1}", real=True))


@lru_cache(maxsize=None)
def nn_output_weights(neurons):
    """W_hat in R^L."""
    return sp.Matrix(sp.symbols(f"w_hat1:{neurons + 1}", real=True))


def nn_ideal_weights(neurons):
    """W in R^L: the ideal weights of the approximation f(x) = W^T sigma + eps."""
    return sp.Matrix(sp.symbols(f"w1:{neurons + 1}", real=True))


def nn_adaptation_gains(neurons):
    """N = diag(n1..nL), positive definite (section 6: N = I_10)."""
    return sp.diag(*sp.symbols(f"n1:{neurons + 1}", positive=True))


def nn_activation(neurons):
    """sigma(V^T x_bar) = tanh, element-wise."""
    return (nn_input_weights(neurons).T * nn_augmented_input()).applyfunc(sp.tanh)


def eq40_nn_estimate(neurons):
    """(40): f_hat(x) = W_hat^T sigma(V^T x_bar)."""
    return (nn_output_weights(neurons).T * nn_activation(neurons))[0]


def eq39_nnc_control(neurons):
    """(39): tau = -f_hat - kp y - kd y' - delta sgn(alpha y + y')."""
    return -eq40_nn_estimate(neurons) + pd_robust_part("s")


def eq43_nnc_adaptation(neurons):
    """(43): W_hat' = s N sigma - kappa |s| N W_hat (sigma-modification keeps W_hat bounded)."""
    s = sliding_variable()
    n_gains = nn_adaptation_gains(neurons)
    return s * n_gains * nn_activation(neurons) - kappa * sp.Abs(s) * n_gains * nn_output_weights(neurons)
