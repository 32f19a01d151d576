"""Parameter maps: Table 1 (physical -> phi) and (14)-(18) (phi -> theta), with the inverses.

The numeric converters are lambdified from these expressions, so the numbers used by the
configuration and the stability check come from the same equations the report shows.
"""
from functools import lru_cache

import sympy as sp

from . import symbols
from .symbols import I1, I2, fv1, fv2, l1, lc1, m1, m2, phi, theta

phi1, phi2, phi3, phi4, phi5 = phi
theta1, theta2, theta3, theta4, theta5 = theta


def table1_phi_of_physical():
    """Table 1: phi1..phi5 in terms of the pendulum and wheel parameters."""
    return sp.Matrix([
        I1 + I2 + m1 * lc1**2 + m2 * l1**2,
        I2,
        m1 * lc1 + m2 * l1,
        fv1,
        fv2,
    ])


def beta_of_phi():
    """beta = det M = phi1 phi2 - phi2^2, the determinant after (4)."""
    return phi1 * phi2 - phi2**2


def eq14_18_theta_of_phi():
    """(14)-(18): theta1 = beta/phi2, theta2 = phi4, theta3 = phi5, theta4 = phi3, theta5 = beta/phi1."""
    beta = beta_of_phi()
    return sp.Matrix([beta / phi2, phi4, phi5, phi3, beta / phi1]).applyfunc(sp.simplify)


@lru_cache(maxsize=None)
def phi_of_theta():
    """The inverse of (14)-(18), solved, not typed: phi as functions of theta."""
    eqs = [sp.Eq(th, ex) for th, ex in zip(theta, eq14_18_theta_of_phi())]
    solutions = sp.solve(eqs, phi, dict=True)
    positive = [s for s in solutions if all(s[p].subs(_POSITIVE_THETA_SAMPLE) > 0 for p in phi)]
    if len(positive) != 1:
        raise RuntimeError(f"(14)-(18) should have one positive inverse, found {solutions}")
    return sp.Matrix([sp.factor(positive[0][p]) for p in phi])


# A point with theta1 > theta5 > 0, used only to pick the physical branch of the inverse.
_POSITIVE_THETA_SAMPLE = {theta1: 3, theta2: 1, theta3: 1, theta4: 1, theta5: 1}


def theta_beta():
    """beta in terms of theta (needed by the internal dynamics (32)-(35))."""
    return sp.factor(beta_of_phi().subs(dict(zip(phi, phi_of_theta()))))


@lru_cache(maxsize=None)
def _numeric(name):
    if name == "theta_of_phi":
        return sp.lambdify([phi], list(eq14_18_theta_of_phi()), "math")
    if name == "phi_of_theta":
        return sp.lambdify([theta], list(phi_of_theta()), "math")
    if name == "phi_of_physical":
        return sp.lambdify([(m1, I1, lc1, l1, m2, I2, fv1, fv2)], list(table1_phi_of_physical()), "math")
    raise KeyError(name)


def theta_from_phi(values):
    """Numeric (14)-(18)."""
    return tuple(float(v) for v in _numeric("theta_of_phi")(tuple(values)))


def phi_from_theta(values):
    """Numeric inverse of (14)-(18)."""
    return tuple(float(v) for v in _numeric("phi_of_theta")(tuple(values)))


def phi_from_physical(m1, I1, lc1, l1, m2, I2, fv1, fv2):
    """Numeric Table 1."""
    return tuple(float(v) for v in _numeric("phi_of_physical")((m1, I1, lc1, l1, m2, I2, fv1, fv2)))


@lru_cache(maxsize=None)
def physical_of_phi():
    """Table 1 solved for the pendulum mass and inertia, the wheel inertia and the frictions,
    with the wheel mass and the two lengths left free (Table 1 maps eight onto five)."""
    unknowns = (m1, I1, I2, fv1, fv2)
    (solution,) = sp.solve(list(table1_phi_of_physical() - sp.Matrix(phi)), unknowns, dict=True)
    return {str(k): sp.simplify(solution[k]) for k in unknowns}


def physical_from_phi(values, *, m2, l1, lc1):
    """Numeric inverse of Table 1 for a chosen wheel mass and lengths."""
    subs = dict(zip(phi, (float(v) for v in values)))
    subs.update({symbols.m2: m2, symbols.l1: l1, symbols.lc1: lc1})
    out = {name: float(expr.subs(subs)) for name, expr in physical_of_phi().items()}
    out.update({"m2": float(m2), "l1": float(l1), "lc1": float(lc1)})
    return out

