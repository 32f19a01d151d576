"""Closed-loop output and wheel dynamics: each control law substituted into the model.

(24), (26): model-based control (22); (42), (44): NNC (39)/(43) under the approximation
hypothesis f = W^T sigma + eps; (58): RAC (51) with theta_hat = theta - theta_tilde.
"""
from functools import lru_cache

import sympy as sp

from . import control_laws as laws
from . import model, output_dynamics
from .symbols import eps, tau, theta, theta_hat, theta_tilde


def output_closed_loop(control):
    """theta1 y'' = f(x) + tau (21) with tau given by a control law."""
    return sp.expand(output_dynamics.eq21_output_dynamics().subs(tau, control))


def eq24_closed_loop_model_based(sign_argument="s"):
    """(24): theta1 y'' = -kp y - kd y' - delta sgn(.) under (22)."""
    return output_closed_loop(laws.eq22_model_based_control(sign_argument))


def eq26_wheel_closed_loop_model_based(sign_argument="s"):
    """(26): theta5 q2'' under (22), in theta."""
    ddq2 = model.accelerations_theta()[1]
    return sp.expand(theta[4] * ddq2.subs(tau, laws.eq22_model_based_control(sign_argument)))


def wheel_damping_under_model_based():
    """d(theta5 q2'')/d q2' under (22): zero, since (22) cancels theta3 q2' exactly (erratum 7)."""
    from .symbols import dq2
    return sp.simplify(eq26_wheel_closed_loop_model_based().diff(dq2))


@lru_cache(maxsize=None)
def eq42_closed_loop_nnc(neurons):
    """(42): theta1 y'' = W_tilde^T sigma - kp y - kd y' - delta sgn(s) + eps.

    f(x) is replaced by its ideal approximation W^T sigma + eps and W by W_hat + W_tilde.
    """
    w_hat = laws.nn_output_weights(neurons)
    w_tilde = weight_error(neurons)
    sigma = laws.nn_activation(neurons)
    f_ideal = ((w_hat + w_tilde).T * sigma)[0] + eps
    return sp.expand(f_ideal + laws.eq39_nnc_control(neurons))


@lru_cache(maxsize=None)
def weight_error(neurons):
    """W_tilde = W - W_hat."""
    return sp.Matrix(sp.symbols(f"w_tilde1:{neurons + 1}", real=True))


def eq44_weight_error_dynamics(neurons):
    """(44): W_tilde' = -W_hat' (W is constant), with W_hat' from (43)."""
    return -laws.eq43_nnc_adaptation(neurons)


def eq58_closed_loop_rac():
    """(58): theta1 y'' = -kp y - kd y' - delta sgn(s) + Phi theta_tilde."""
    to_errors = {h: th - e for h, th, e in zip(theta_hat, theta[:4], theta_tilde)}
    return sp.expand(output_closed_loop(laws.eq51_rac_control()).subs(to_errors))


def eq56_rac_control_rewritten():
    """(56): (51) with theta_hat = theta - theta_tilde, i.e. (22) plus Phi theta_tilde."""
    to_errors = {h: th - e for h, th, e in zip(theta_hat, theta[:4], theta_tilde)}
    return sp.expand(laws.eq51_rac_control().subs(to_errors))
