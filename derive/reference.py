"""The desired trajectory (69) and its derivatives, which the controllers need as qd, qd', qd''."""
from functools import lru_cache

import sympy as sp

from .measurement import period
from .symbols import t

amplitude, frequency, offset = sp.symbols("a omega b", real=True)
phase = sp.Symbol("phi", real=True)  # phi = omega t, the NCO's angle
PHASE_BITS = 32  # the tick NCO's phase is a uint32_t: 2^32 is one cycle of (69)
phase_step = sp.Symbol("n", integer=True)  # the NCO's phase step per period T, in 2^-32 cycles
# sin(phi) and cos(phi), which the step computes from the integer phase (no float angle to reduce)
phase_sin, phase_cos = sp.symbols("sin_phi cos_phi", real=True)


def eq69_reference_of_phase():
    """(69) with omega t = phi: qd = a sin(phi) + b, qd' = a omega cos(phi), qd'' = -a omega^2
    sin(phi). The same expressions as eq69_reference, so a phase kept exactly (an integer phase
    accumulator) gives the reference at any time without forming omega t. With the NCO's phase,
    omega is the NCO's realised frequency (nco_realised_frequency), so qd' and qd'' are the
    derivatives of qd along the phase it actually advances."""
    return eq69_reference().subs(t, phase / frequency)


def eq69_reference_of_phase_sincos():
    """eq69_reference_of_phase with sin(phi) and cos(phi) given (phase_sin, phase_cos): the tick
    NCO's phase is an integer, reduced to a quadrant and an exact remainder in integers, so the
    step evaluates the two from it directly instead of reducing a float angle."""
    return eq69_reference_of_phase().subs({sp.sin(phase): phase_sin, sp.cos(phase): phase_cos})


def nco_phase_step_factors():
    """n before its rounding (half away from zero), omega T 2^32 / (2 pi), as the factors the C
    multiplies left to right: in float the order fixes the rounding, so codegen's mirror of the
    NCO (codegen/spec.py nco) folds this same list."""
    return (frequency, period, 1 / (2 * sp.pi), sp.Integer(2) ** PHASE_BITS)


def nco_realised_frequency():
    """The omega of (69) the tick NCO realises: its phase advances by exactly 2 pi n / 2^32 per
    period T (n = round(omega T 2^32 / (2 pi)), so within pi / (2^32 T) of the configured omega)."""
    return 2 * sp.pi * phase_step / (2 ** PHASE_BITS * period)


def eq69_reference():
    """(69): qd = a sin(omega t) + b, with qd' and qd'' by differentiation."""
    qd = amplitude * sp.sin(frequency * t) + offset
    return sp.Matrix([qd, qd.diff(t), qd.diff(t, 2)])


@lru_cache(maxsize=None)
def _qd_numeric():
    import numpy as np  # the module, not "numpy", whose "from numpy import *" loads every subpackage
    return sp.lambdify((t, amplitude, frequency, offset), eq69_reference()[0], np)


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
