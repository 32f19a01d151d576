"""The desired trajectory (69) and its derivatives, which the controllers need as qd, qd', qd''."""
from functools import lru_cache

import sympy as sp

from .symbols import t

amplitude, frequency, offset = sp.symbols("a omega b", real=True)


def eq69_reference():
    """(69): qd = a sin(omega t) + b, with qd' and qd'' by differentiation."""
    qd = amplitude * sp.sin(frequency * t) + offset
    return sp.Matrix([qd, qd.diff(t), qd.diff(t, 2)])


@lru_cache(maxsize=None)
def _qd_numeric():
    return sp.lambdify((t, amplitude, frequency, offset), eq69_reference()[0], "numpy")


def eq9_mean_of_sin_reference(a, omega, b, samples=4096):
    """The average of sin(qd) over one period of (69), numerically (the trapezoidal rule is
    exact to rounding for a smooth periodic integrand at this many samples).

    Assumption (9) asks for int_0^t sin(qd) to stay bounded, which (35) needs for the wheel
    state eta2 to stay bounded: with qd periodic it holds exactly when this average is zero
    (b a multiple of pi, or a a zero of the Bessel function J0).
    """
    import numpy as np
    qd_of_t = _qd_numeric()
    period = 2 * np.pi / abs(omega) if omega else 1.0
    times = np.arange(samples) * (period / samples)
    return float(np.mean(np.sin(qd_of_t(times, a, omega, b))))
