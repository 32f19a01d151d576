"""The sympy.physics.mechanics derivation (derive/mechanics.py) must agree with derive/model.py."""
import sympy as sp

from derive import mechanics, model, parameters
from derive.symbols import (I1, I2, dq1, dq2, fv1, fv2, g, l1, lc1, m1, m2, phi, q1, q2, tau)

phi1, phi2, phi3, phi4, phi5 = phi


def _is_zero(matrix):
    return all(sp.simplify(entry) == 0 for entry in matrix)


def test_same_model_in_physical_parameters():
    M, grav, fv, _ = mechanics.lagranges_method_model()
    M_ref, grav_ref, fv_ref = model.euler_lagrange_physical()
    assert M.shape == M_ref.shape == (2, 2)
    assert _is_zero(M - M_ref)
    assert _is_zero(grav - grav_ref)
    assert _is_zero(fv - fv_ref)


def test_input_acts_on_the_wheel_only():
    _, grav, fv, u = mechanics.lagranges_method_model()
    assert u == sp.Matrix([0, tau])
    assert tau not in (grav.free_symbols | fv.free_symbols)


def test_groups_into_table1_phi():
    M, grav, fv, _ = mechanics.lagranges_method_model()
    grouped = [m.applyfunc(model.group_into_phi) for m in (M, grav, fv)]
    expected = [
        sp.Matrix([[phi1, phi2], [phi2, phi2]]),
        sp.Matrix([-phi3 * g * sp.sin(q1), 0]),
        sp.Matrix([phi4 * dq1, phi5 * dq2]),
    ]
    for got, want in zip(grouped, expected):
        assert _is_zero(got - want)
    for got, want in zip(grouped, model.eq1_model()):
        assert _is_zero(got - want)


def test_same_accelerations_at_a_sample_point():
    point = {m1: 0.7, I1: 0.013, lc1: 0.11, l1: 0.19, m2: 0.35, I2: 0.0021, fv1: 0.004,
             fv2: 0.012, g: 9.81, q1: 2.3, q2: -0.4, dq1: 0.8, dq2: -5.1, tau: 1.7}

    def accelerations(M, grav, fv, u):
        M, rhs = M.subs(point), (u - grav - fv).subs(point)
        return [float(a) for a in M.LUsolve(rhs)]

    from_mechanics = accelerations(*mechanics.lagranges_method_model())
    from_model = accelerations(*model.euler_lagrange_physical(), model.input_vector())
    for a, b in zip(from_mechanics, from_model):
        assert abs(a - b) < 1e-12

    # (2) in phi, with phi from Table 1, gives the same numbers.
    phi_point = dict(zip(phi, (float(p) for p in
                               parameters.table1_phi_of_physical().subs(point))))
    eq2 = model.eq2_accelerations().subs(point).subs(phi_point)
    for a, b in zip(from_mechanics, eq2):
        assert abs(a - float(b)) < 1e-12
