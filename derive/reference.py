"""The desired trajectory (69) and its derivatives, which the controllers need as qd, qd', qd''."""
import sympy as sp

from .symbols import t

amplitude, frequency, offset = sp.symbols("a omega b", real=True)


def eq69_reference():
    """(69): qd = a sin(omega t) + b, with qd' and qd'' by differentiation."""
    qd = amplitude * sp.sin(frequency * t) + offset
    return sp.Matrix([qd, qd.diff(t), qd.diff(t, 2)])
