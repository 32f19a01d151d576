"""A second, independent derivation of the IWP model (1) with sympy.physics.mechanics.

model.py writes the energies by hand and differentiates them; here the same plant is described
as two rigid bodies, frames and applied torques, and LagrangesMethod does the rest. Nothing is
taken from model.py, so agreement (tests/test_mechanics.py) checks the hand-written energies,
the sign of gravity, where friction acts and that the motor drives q2 only.
"""
from functools import lru_cache

import sympy as sp
import sympy.physics.mechanics as me

from .symbols import I1, I2, dq1, dq2, fv1, fv2, g, l1, lc1, m1, m2, q1, q2, tau


@lru_cache(maxsize=None)
def lagranges_method_model():
    """Return (M, g(q), fv, u) with M q'' + g(q) + fv(q') = u, in the plain symbols of symbols.py.

    q1 is the pendulum angle from the upward vertical, q2 the wheel angle relative to the
    pendulum. fv collects every velocity-dependent term (there is no Coriolis term here).
    """
    a1, a2 = me.dynamicsymbols("q1 q2")
    w1, w2 = me.dynamicsymbols("q1 q2", 1)
    N = me.ReferenceFrame("N")                # inertial, N.y pointing up
    P = N.orientnew("P", "Axis", (a1, N.z))   # pendulum; P.y from pivot towards its end
    W = P.orientnew("W", "Axis", (a2, P.z))   # wheel, rotated by q2 relative to the pendulum
    pivot = me.Point("O")
    pivot.set_vel(N, 0)
    centre = pivot.locatenew("C1", lc1 * P.y)
    axle = pivot.locatenew("C2", l1 * P.y)
    centre.v2pt_theory(pivot, N, P)
    axle.v2pt_theory(pivot, N, P)

    pendulum = me.RigidBody("pendulum", centre, P, m1, (me.inertia(P, 0, 0, I1), centre))
    wheel = me.RigidBody("wheel", axle, W, m2, (me.inertia(W, 0, 0, I2), axle))
    pendulum.potential_energy = m1 * g * centre.pos_from(pivot).dot(N.y)
    wheel.potential_energy = m2 * g * axle.pos_from(pivot).dot(N.y)

    u = me.dynamicsymbols("tau")  # motor torque, applied between pendulum and wheel
    loads = [
        (P, (-fv1 * w1 + fv2 * w2 - u) * N.z),  # ground friction, reaction of wheel friction and motor
        (W, (-fv2 * w2 + u) * N.z),             # wheel-axle friction and motor
    ]
    lm = me.LagrangesMethod(me.Lagrangian(N, pendulum, wheel), [a1, a2], forcelist=loads, frame=N)
    lm.form_lagranges_equations()

    plain = {w1: dq1, w2: dq2, a1: q1, a2: q2, u: tau}
    inertia = me.msubs(lm.mass_matrix, plain).applyfunc(sp.simplify)
    forcing = me.msubs(lm.forcing, plain).applyfunc(sp.expand)   # M q'' = forcing
    generalized_input = forcing.jacobian([tau]) * tau
    rest = (generalized_input - forcing).applyfunc(sp.expand)   # g(q) + fv(q')
    gravity = rest.subs({dq1: 0, dq2: 0}).applyfunc(sp.simplify)
    friction = (rest - gravity).applyfunc(sp.simplify)
    return inertia, gravity, friction, generalized_input.applyfunc(sp.simplify)
