"""The output dynamics (19)-(21), f(x) of (38) and the regressor Phi of (59).

Everything here follows from the model: y = e1 = qd - q1, so theta1 y'' = theta1 (qd'' - q1'')
with q1'' from the Euler-Lagrange equations. f(x) is the tau-free part, and Phi is its
Jacobian in (theta1..theta4); f = Phi theta holds because f is linear in theta.
"""
from functools import lru_cache

import sympy as sp

from . import model
from .cache import cached
from .symbols import ddqd, q1, qd, tau, theta


def eq19_output():
    """(19) with (10): y = e1 = qd - q1."""
    return qd - q1


@cached
def eq21_output_dynamics():
    """(21): theta1 y'' as derived from the model, in theta1..theta5 (theta5 drops out)."""
    ddq1 = model.accelerations_theta()[0]
    return sp.expand(sp.simplify(theta[0] * (ddqd - ddq1)))


def eq38_f():
    """(38): f(x) = theta1 y'' - tau, the part of (21) the controllers must cancel or learn."""
    rhs = eq21_output_dynamics()
    if sp.simplify(rhs.diff(tau) - 1) != 0:
        raise AssertionError("(21) should be affine in tau with unit gain")
    return sp.expand(rhs - tau)


@lru_cache(maxsize=None)
def eq59_regressor():
    """(59): Phi = d f / d(theta1..theta4), a 1x4 row, extracted rather than typed."""
    return sp.Matrix([eq38_f()]).jacobian(sp.Matrix(theta[:4]))


def theta_vector():
    """(60) without hats: the four parameters the regressor multiplies."""
    return sp.Matrix(theta[:4])


def f_minus_regressor_times_theta():
    """f(x) - Phi theta; zero is the proof that (38) is linear in theta and (59) is complete."""
    return sp.simplify(eq38_f() - (eq59_regressor() * theta_vector())[0])
