"""The inertia wheel pendulum (NOTES.md "Model (1)-(8)") and classic RK4 under a zero-order hold.

State x = (q1, q2, dq1, dq2): q1 the pendulum angle from the UPWARD vertical (hanging = pi),
q2 the wheel angle relative to the pendulum. With phi = (phi1..phi5) of Table 1,

    M = [[phi1, phi2], [phi2, phi2]],  M q'' + [-phi3 g sin q1, 0] + [phi4 q1', phi5 q2'] = [0, tau],
    beta = phi1 phi2 - phi2^2,  r1 = phi3 g sin q1 - phi4 q1',  r2 = tau - phi5 q2',
    q1'' = phi2 (r1 - r2) / beta,   q2'' = (-phi2 r1 + phi1 r2) / beta.

Everything here works on plain Python floats (fast in a loop); ``deriv`` also takes numpy
columns when given ``sin=numpy.sin``.
"""
from __future__ import annotations

import math


def phi_from_theta(theta):
    """theta = (theta1..theta5) of (14)-(18) -> phi = (phi1..phi5) by NOTES' inverse map.

    theta1 = phi1 - phi2, theta2 = phi4, theta3 = phi5, theta4 = phi3, theta5 = beta/phi1, so
    phi1 = theta1^2 / (theta1 - theta5), phi2 = theta1 theta5 / (theta1 - theta5).
    """
    t1, t2, t3, t4, t5 = (float(v) for v in theta)
    d = t1 - t5
    return (t1 * t1 / d, t1 * t5 / d, t4, t2, t3)


def theta_from_phi(phi):
    """The forward map (14)-(18), for tests of the inverse."""
    p1, p2, p3, p4, p5 = (float(v) for v in phi)
    beta = p1 * p2 - p2 * p2
    return (beta / p2, p4, p5, p3, beta / p1)


def deriv(x, tau, phi, g, sin=math.sin):
    """dx/dt for x = (q1, q2, dq1, dq2) and the input tau (volts)."""
    q1, q2, dq1, dq2 = x
    phi1, phi2, phi3, phi4, phi5 = phi
    beta = phi1 * phi2 - phi2 * phi2
    r1 = phi3 * g * sin(q1) - phi4 * dq1
    r2 = tau - phi5 * dq2
    ddq1 = phi2 * (r1 - r2) / beta
    ddq2 = (-phi2 * r1 + phi1 * r2) / beta
    return (dq1, dq2, ddq1, ddq2)


def rk4_step(x, tau, phi, g, h):
    """One classic RK4 step of length h with tau held constant."""
    k1 = deriv(x, tau, phi, g)
    x2 = tuple(xi + 0.5 * h * ki for xi, ki in zip(x, k1))
    k2 = deriv(x2, tau, phi, g)
    x3 = tuple(xi + 0.5 * h * ki for xi, ki in zip(x, k2))
    k3 = deriv(x3, tau, phi, g)
    x4 = tuple(xi + h * ki for xi, ki in zip(x, k3))
    k4 = deriv(x4, tau, phi, g)
    return tuple(xi + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d)
                 for xi, a, b, c, d in zip(x, k1, k2, k3, k4))


def integrate_zoh(x, tau, phi, g, T, substeps):
    """Advance x over one sampling period T with tau held (ZOH): `substeps` RK4 steps of T/substeps.

    The same arithmetic as ``rk4_step`` (same operation order, hence bit-identical), inlined
    with local floats because it is the inner loop of the simulator.
    """
    phi1, phi2, phi3, phi4, phi5 = phi
    beta = phi1 * phi2 - phi2 * phi2
    p3g = phi3 * g
    sin = math.sin
    h = T / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    q1, q2, w1, w2 = x
    for _ in range(substeps):
        # k1
        r1 = p3g * sin(q1) - phi4 * w1
        r2 = tau - phi5 * w2
        a1 = phi2 * (r1 - r2) / beta
        b1 = (-phi2 * r1 + phi1 * r2) / beta
        # k2 at x + h/2 k1  (k1 = (w1, w2, a1, b1))
        q1b = q1 + hh * w1
        q2b = q2 + hh * w2
        w1b = w1 + hh * a1
        w2b = w2 + hh * b1
        r1 = p3g * sin(q1b) - phi4 * w1b
        r2 = tau - phi5 * w2b
        a2 = phi2 * (r1 - r2) / beta
        b2 = (-phi2 * r1 + phi1 * r2) / beta
        # k3 at x + h/2 k2  (k2 = (w1b, w2b, a2, b2))
        q1c = q1 + hh * w1b
        q2c = q2 + hh * w2b
        w1c = w1 + hh * a2
        w2c = w2 + hh * b2
        r1 = p3g * sin(q1c) - phi4 * w1c
        r2 = tau - phi5 * w2c
        a3 = phi2 * (r1 - r2) / beta
        b3 = (-phi2 * r1 + phi1 * r2) / beta
        # k4 at x + h k3  (k3 = (w1c, w2c, a3, b3))
        q1d = q1 + h * w1c
        q2d = q2 + h * w2c
        w1d = w1 + h * a3
        w2d = w2 + h * b3
        r1 = p3g * sin(q1d) - phi4 * w1d
        r2 = tau - phi5 * w2d
        a4 = phi2 * (r1 - r2) / beta
        b4 = (-phi2 * r1 + phi1 * r2) / beta
        q1 = q1 + h6 * (w1 + 2.0 * w1b + 2.0 * w1c + w1d)
        q2 = q2 + h6 * (w2 + 2.0 * w2b + 2.0 * w2c + w2d)
        w1 = w1 + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        w2 = w2 + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return (q1, q2, w1, w2)


def energy(x, phi, g, cos=math.cos):
    """Mechanical energy from the Lagrangian: K = 1/2 (phi1 q1'^2 + 2 phi2 q1' q2' + phi2 q2'^2),
    P = phi3 g cos q1 (q1 from the upward vertical: upright is the top of the potential)."""
    q1, _q2, dq1, dq2 = x
    phi1, phi2, phi3 = phi[0], phi[1], phi[2]
    return 0.5 * (phi1 * dq1 * dq1 + 2.0 * phi2 * dq1 * dq2 + phi2 * dq2 * dq2) + phi3 * g * cos(q1)
