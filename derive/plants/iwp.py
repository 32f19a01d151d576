"""The paper's inertia wheel pendulum as a PlantModel, read from derive/model.py (nothing retyped).

M and the gravity and friction vectors of (1) come from model.eq1_model() in phi and are mapped
to theta by the inverse of (14)-(18) (parameters.phi_of_theta); the friction coefficients are
read off fv as d fv_i / d q'_i. theta's intervals, units, config keys and reasons are declared
here only: codegen's parameter table (codegen/param_table.py) reads them from this plant's
plant.spec.json (derive/plants/iwp.plant.spec.json, `python -m derive.plants iwp`; tests/
test_plant_model.py keeps the file equal to plant()). The encoder keys name codegen/config.py's
fields (the same test checks they exist, since derive/ may not import codegen/).
"""
from functools import lru_cache

import sympy as sp

from .. import lyapunov, model, parameters, reference
from ..plant_model import (Channel, Condition, Constant, Coordinate, Friction, Input, Output, Parameter,
                           PlantModel, Reference, Stability)
from ..symbols import (alpha, ddq1, ddq2, ddqd, delta, dq1, dq2, dqd, eps_bar, g, kappa, kd, ki, kp, mu, phi,
                       q1, q2, qd, t, tau, theta)

# 1e3 is thousands of times any lab inertia wheel pendulum's value (2600 times the paper-fit
# plant's theta1, 400 times its theta4); positivity of theta1, theta4, theta5 is the symbols' own
THETA_INTERVAL = (0.0, 1e3)
THETA_UNITS = ("V s^2/rad", "V s/rad", "V s/rad", "V s^2/m", "V s^2/rad")
THETA_WHY = (
    "theta1 = beta/phi2 (14): the output's inertia in (21), 1/b",
    "theta2 = phi4 (15): pendulum-axle viscous friction",
    "theta3 = phi5 (16): wheel-axle viscous friction",
    "theta4 = phi3 (17): gravity torque coefficient m1 lc1 + m2 l1",
    "theta5 = beta/phi1 (18): the wheel's inertia in the internal dynamics (28)",
)


def _in_theta(expr):
    return sp.sympify(expr).subs(dict(zip(phi, parameters.phi_of_theta())))


@lru_cache(maxsize=None)
def plant():
    inertia, gravity, friction = model.eq1_model()
    mass = sp.ImmutableMatrix(inertia.applyfunc(lambda e: sp.factor(_in_theta(e))))
    forces = sp.ImmutableMatrix((model.input_vector() - gravity).applyfunc(lambda e: sp.factor(_in_theta(e))))
    frictions = []
    for coordinate, velocity, fv in ((q1, dq1, friction[0]), (q2, dq2, friction[1])):
        coefficient = sp.factor(_in_theta(sp.diff(fv, velocity)))
        if sp.simplify(fv - sp.diff(fv, velocity) * velocity) != 0:
            raise AssertionError(f"fv of (1) on {coordinate} is not viscous: {fv}")
        frictions.append(Friction(str(coordinate), "viscous", coefficient))
    a, omega, b = reference.amplitude, reference.frequency, reference.offset
    th1 = theta[0]
    return PlantModel(
        name="inertia wheel pendulum", c_prefix="iwp_",
        coordinates=(Coordinate(q1, dq1, ddq1, "passive", "rad", "pendulum angle from the upward vertical"),
                     Coordinate(q2, dq2, ddq2, "actuated", "rad", "wheel angle relative to the pendulum")),
        input=Input(tau, "V", "servo-amplifier voltage on the wheel motor (tau = v)", "actuator.saturation"),
        theta=tuple(Parameter(s, unit, THETA_INTERVAL, f"plant.theta[{i}]", why)
                    for i, (s, unit, why) in enumerate(zip(theta, THETA_UNITS, THETA_WHY))),
        constants=(Constant(g, 9.81, "m/s^2", "plant.gravity"),),
        mass_matrix=mass, forces=forces, friction=tuple(frictions),
        output=Output(qd - q1, (qd, dqd, ddqd), "y = e1 = qd - q1 (10), (19)"),
        channels=(Channel("pendulum", str(q1), "rotary", 4000, "measurement.pendulum_counts_per_rev",
                          "measurement.max_pendulum_speed", (b - sp.pi, b + sp.pi)),
                  Channel("wheel", str(q2), "rotary", 2000, "measurement.wheel_counts_per_rev",
                          "measurement.max_wheel_speed", (sp.Integer(0), 2 * sp.pi))),
        reference=Reference("sinusoid", reference.eq69_reference()[0],
                            ((a, "trajectory.amplitude"), (omega, "trajectory.frequency"), (b, "trajectory.offset")),
                            "nco", reference.PHASE_BITS),
        stability=(
            Stability("pid", "none derived", (), "the paper gives no stability argument for (67)"),
            Stability("model_based", "derived", _alpha_conditions(th1),
                      "(24) with P, Q of (45), (47) by Sylvester; the wheel stays bounded by (35) under (9)"),
            Stability("rac", "derived", _alpha_conditions(th1), "(66): U of (61), U' of (64)"),
            Stability("nnc", "derived", _alpha_conditions(th1) + (
                Condition(delta > lyapunov.eq48_delta_bound(), "(48), corrected (erratum 4)"),),
                "(50) and (48)"),
        ),
        gains=(kp, kd, ki, alpha, delta, eps_bar, kappa, mu),
    )


def _alpha_conditions(output_inertia):
    """(46) and (50): alpha below both Sylvester bounds, in the plant's output inertia (alpha > 0 is
    its symbol's assumption)."""
    swap = {theta[0]: output_inertia}
    return (Condition(alpha < lyapunov.eq46_alpha_bound().subs(swap), "(46), corrected (erratum 4): P > 0"),
            Condition(alpha < lyapunov.q_alpha_bound().subs(swap), "(50): Q > 0"))


__all__ = ["plant", "t"]
