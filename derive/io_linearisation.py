"""Input-output linearisation of any PlantModel with one passive and one actuated coordinate.

The paper's steps (19)-(35), written once for M(q) q'' = rhs(q, q', u):
- output dynamics y'' = a(x) + b(q) u for y affine in q and qd (19)-(21); b is the decoupling
  term, the relative degree is 2 wherever b != 0, and `singular_angles` solves b = 0;
- the model-based law (22): u = (v / theta1 - a) / b with v = -kp y - kd y' - delta sgn(.),
  giving theta1 y'' = v exactly (24) for any constant theta1 > 0 (for the IWP b = 1/theta1 is
  constant and this is the printed (22));
- the normal form (27)-(28) with eta = (q_actuated, p_passive), p = dL/dq'_passive, for which
  (d eta/dx) g = 0 holds for every plant whose input acts on the actuated coordinate only;
- the zero dynamics (33)-(34): the actuated coordinate's motion when y = 0, i.e. q_passive = qd.
"""
from functools import lru_cache

import sympy as sp

from . import control_laws
from .lagrangian import momentum
from .symbols import dy, y


def _split(plant):
    roles = [c.role for c in plant.coordinates]
    if roles != ["passive", "actuated"]:
        raise ValueError(f"{plant.name}: expected one passive and one actuated coordinate, got {roles}")
    return plant.coordinates[0], plant.coordinates[1]


@lru_cache(maxsize=None)
def accelerations(plant):
    """q'' = M^-1 rhs, with M^-1 as adj(M)/det(M) so that det M stays one visible factor."""
    mass = sp.Matrix(plant.mass_matrix)
    det = sp.factor(sp.trigsimp(mass.det()))
    return ((mass.adjugate() * plant.rhs()) / det).applyfunc(sp.expand), det


@lru_cache(maxsize=None)
def output_dynamics(plant):
    """(a, b) with y'' = a + b u: y'' differentiated from y (affine in q and qd) along the model."""
    qd, _dqd, ddqd = plant.output.reference_symbols
    out = plant.output.expression
    q = plant.q
    if sp.Matrix([out]).jacobian(q).has(*q) or out.diff(qd).has(qd, *q):
        raise ValueError(f"{plant.name}: output {out} is not affine in q and qd")
    ddq, det = accelerations(plant)
    second = sum(out.diff(qi) * ddqi for qi, ddqi in zip(q, ddq)) + out.diff(qd) * ddqd
    u = plant.input.symbol
    second = sp.expand(second)
    if sp.simplify(second.diff(u, 2)) != 0:
        raise ValueError(f"{plant.name}: y'' is not affine in the input")
    b = sp.factor(sp.simplify(second.diff(u)))
    a = sp.expand(second.subs(u, 0))
    return a, b


def decoupling_term(plant):
    """b(q) = d y'' / d u: the relative degree is 2 wherever it is nonzero."""
    return output_dynamics(plant)[1]


def relative_degree(plant):
    """(r, where it fails): r = 2 if b is not identically zero (y and y' never contain u, they are
    kinematics), with the passive angles where b = 0; None if the input never reaches y''."""
    b = decoupling_term(plant)
    return (2 if b != 0 else None), singular_angles(plant)


def singular_angles(plant):
    """The passive angles in [-pi, pi) where b = 0 (there (22) divides by zero)."""
    passive, _ = _split(plant)
    numerator, _ = sp.fraction(sp.together(decoupling_term(plant)))
    if numerator.free_symbols - {passive.q} - {p.symbol for p in plant.theta}:
        raise ValueError(f"{plant.name}: b depends on more than the passive angle: {numerator}")
    zeros = sp.solveset(numerator, passive.q, sp.Interval.Ropen(-sp.pi, sp.pi))
    return zeros


def model_based_law(plant, output_inertia, sign_argument="s", expand=True):
    """(22) for this plant: u = (v/theta1 - a)/b with v = -kp y - kd y' - delta sgn(.); expand=False
    keeps it in that factored form (codegen's: one division by b, a's terms shared by the cse)."""
    a, b = output_dynamics(plant)
    v = control_laws.pd_robust_part(sign_argument)
    law = (v / output_inertia - a) / b
    return sp.expand(law) if expand else law


def closed_loop_output(plant, law):
    """y'' under u = law (with y, y' the output's symbols); sgn(.) kept as an atom while cancelling."""
    a, b = output_dynamics(plant)
    signs = {s: sp.Dummy("sgn") for s in (a + b * law).atoms(sp.sign)}
    closed = sp.cancel(sp.expand((a + b * law).xreplace(signs)))
    return sp.expand(closed.xreplace({d: s for s, d in signs.items()}))


def normal_form(plant):
    """(eta1, eta2) = (q_actuated, p_passive) and (d eta/dx) g(x), which must vanish."""
    passive, actuated = _split(plant)
    index = plant.coordinates.index(passive)
    p = momentum(sp.Matrix(plant.mass_matrix), plant.dq, index)
    ddq, _ = accelerations(plant)
    g_field = sp.Matrix([0] * len(plant.coordinates) + list(ddq.diff(plant.input.symbol)))
    state = sp.Matrix(list(plant.q) + list(plant.dq))
    eta = sp.Matrix([actuated.q, p])
    condition = (eta.jacobian(state) * g_field).applyfunc(sp.simplify)
    return eta, condition


def eta2_rate(plant):
    """p_passive' along the model, for any input: dL/dq_passive - friction (no u)."""
    passive, _ = _split(plant)
    eta, _ = normal_form(plant)
    ddq, _ = accelerations(plant)
    state = list(plant.q) + list(plant.dq)
    rates = list(plant.dq) + list(ddq)
    return sp.simplify(sum(eta[1].diff(s) * r for s, r in zip(state, rates)))


@lru_cache(maxsize=None)
def zero_dynamics(plant):
    """The actuated acceleration on y = 0 (q_passive = qd, q_passive' = qd', q_passive'' = qd''),
    from the passive row of M q'' = rhs, which u does not enter: a 1st-order ODE in w = q_actuated'."""
    passive, actuated = _split(plant)
    qd, dqd, ddqd = plant.output.reference_symbols
    if sp.simplify(plant.output.expression.subs(passive.q, qd)) != 0:
        raise ValueError(f"{plant.name}: y = 0 is not q_passive = qd")
    row = plant.coordinates.index(passive)
    mass = sp.Matrix(plant.mass_matrix)
    rhs = plant.rhs()
    on = {passive.q: qd, passive.dq: dqd}
    equation = (mass[row, row] * ddqd + mass[row, 1 - row] * actuated.ddq - rhs[row]).subs(on)
    (solution,) = sp.solve(equation, actuated.ddq)
    return sp.factor(sp.cancel(solution))


def zero_dynamics_is_linear_forcing(plant):
    """True when the zero dynamics do not depend on the actuated state: w' = F(t) (the IWP's (34),
    whose integral (35) is bounded under (9)); False when w' depends on w (the Furuta's Riccati)."""
    _, actuated = _split(plant)
    return not zero_dynamics(plant).has(actuated.q, actuated.dq)


def output_gain_symbol():
    """The constant theta1 of (24) for plants where b is not constant: a design choice."""
    return sp.Symbol("theta_y", positive=True)


__all__ = ["accelerations", "output_dynamics", "decoupling_term", "relative_degree", "singular_angles",
           "model_based_law", "closed_loop_output", "normal_form", "eta2_rate", "zero_dynamics",
           "zero_dynamics_is_linear_forcing", "output_gain_symbol", "y", "dy"]
