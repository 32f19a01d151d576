"""The rig's measurement chain (NOTES.md, section 6): quantised encoders, backward-difference
velocities and a first-order low-pass filter.

Not equations of the paper, but of the experiment it reports; they live here so that the
generated runtime, the simulator and the report take them from one place.
"""
import sympy as sp

angle, counts, phase = sp.symbols("angle counts phase", real=True)
position, previous_position, previous_velocity, period, cutoff_hz = sp.symbols(
    "position previous_position previous_velocity period cutoff_hz", real=True)


def encoder_resolution():
    """One count of an encoder with `counts` counts per revolution, in rad."""
    return 2 * sp.pi / counts


def encoder_quantisation():
    """The angle an incremental encoder reports: a whole number of counts, floor-truncated,
    with `phase` in [0, 1) the position of the count edges relative to the true zero."""
    resolution = encoder_resolution()
    return resolution * sp.floor(angle / resolution + phase)


def backward_difference():
    """Raw velocity over one period: (q[k] - q[k-1]) / T."""
    return (position - previous_position) / period


def low_pass_gain():
    """a = 1 - exp(-2 pi fc T): the first-order low-pass 1/(1 + s/(2 pi fc)) discretised with a
    zero-order hold on its input, exact for inputs constant over a period."""
    return 1 - sp.exp(-2 * sp.pi * cutoff_hz * period)


def filtered_velocity(gain=None):
    """v[k] = v[k-1] + a (raw[k] - v[k-1])."""
    a = low_pass_gain() if gain is None else gain
    return previous_velocity + a * (backward_difference() - previous_velocity)
