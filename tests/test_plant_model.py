"""The plant seam's first part: PlantModel, its JSON form and the generic derivation, on the IWP.

The IWP's PlantModel (derive/plants/iwp.py) must reproduce derive/model.py's dynamics and, through
the generic input-output linearisation (derive/io_linearisation.py), the paper's (22) and (34);
plant.spec.json must round-trip and refuse bad input with a message naming it.
"""
import json

import pytest
import sympy as sp

from derive import control_laws, internal_dynamics, io_linearisation as io, model, parameters
from derive.lagrangian import euler_lagrange
from derive.plant_model import Friction, PlantSpecError, from_json, write
from derive.plants import iwp
from derive.symbols import dq1, dq2, phi, q1, q2, tau, theta


def _zero(matrix):
    return all(sp.simplify(e) == 0 for e in sp.Matrix(matrix))


@pytest.fixture(scope="module")
def plant():
    return iwp.plant()


def test_iwp_mass_matrix_and_rhs_are_the_models(plant):
    inertia, gravity, friction = model.eq1_model()
    to_theta = dict(zip(phi, parameters.phi_of_theta()))
    assert _zero(sp.Matrix(plant.mass_matrix) - inertia.subs(to_theta))
    assert _zero(plant.rhs() - (model.input_vector() - gravity - friction).subs(to_theta))
    assert plant.input_matrix() == sp.Matrix([0, 1])


def test_iwp_accelerations_are_the_models(plant):
    ddq, _ = io.accelerations(plant)
    assert _zero(ddq - model.accelerations_theta())


def test_generic_law_is_the_papers_22(plant):
    assert sp.simplify(io.decoupling_term(plant) - 1 / theta[0]) == 0
    assert io.singular_angles(plant) == sp.S.EmptySet
    for argument in ("s", "y"):
        law = io.model_based_law(plant, theta[0], argument)
        assert sp.simplify(law - control_laws.eq22_model_based_control(argument)) == 0


def test_generic_zero_dynamics_is_the_papers_34(plant):
    # on y = 0, eta2' = theta5 q2'' (28): the generic arm/wheel acceleration times theta5 is (34)
    assert sp.simplify(theta[4] * io.zero_dynamics(plant) - internal_dynamics.eq34_zero_dynamics()) == 0
    assert io.zero_dynamics_is_linear_forcing(plant)
    _, condition = io.normal_form(plant)
    assert condition == sp.zeros(2, 1)
    assert not io.eta2_rate(plant).has(tau)
    assert io.relative_degree(plant) == (2, sp.S.EmptySet)


def test_generic_euler_lagrange_on_the_iwp_energies():
    kinetic, potential, _ = model.energies()
    kinetic, potential = model._to_plain_symbols(kinetic), model._to_plain_symbols(potential)
    mass, rhs = euler_lagrange((q1, q2), (dq1, dq2), kinetic, potential, [0, tau])
    inertia, gravity, _ = model.euler_lagrange_physical()
    assert _zero(mass - inertia)
    assert _zero(rhs - (sp.Matrix([0, tau]) - gravity))


def test_euler_lagrange_refuses_a_non_quadratic_kinetic_energy():
    with pytest.raises(ValueError, match="quadratic"):
        euler_lagrange((q1,), (dq1,), dq1**4, 0, [0])


@pytest.mark.parametrize("name", ["iwp", "furuta"])
def test_plant_spec_json_round_trips(name, tmp_path):
    if name == "iwp":
        p = iwp.plant()
    else:
        from derive.plants.furuta import plant as furuta
        p = furuta.plant()
    path = tmp_path / "plant.spec.json"
    write(p, path)
    again = from_json(path.read_text())
    assert again == p
    assert again.to_json() == p.to_json()
    assert json.loads(p.to_json())["dims"] == {"NQ": 2, "NX": 4, "NTHETA": len(p.theta), "NENC": 2}


def test_coulomb_friction_round_trips(plant):
    from dataclasses import replace
    coulomb = replace(plant, friction=plant.friction + (Friction("q2", "coulomb", theta[2] / 7),))
    assert coulomb.rhs()[1] - plant.rhs()[1] == -theta[2] / 7 * sp.sign(dq2)
    assert from_json(coulomb.to_json()) == coulomb


def _edited(plant, edit):
    data = json.loads(plant.to_json())
    edit(data)
    return json.dumps(data)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(format="plant.spec/0"), "format"),
    (lambda d: d["dynamics"]["forces"].__setitem__(0, "tau + q1"), "passive"),
    (lambda d: d["dynamics"]["forces"].__setitem__(1, "tau + zeta"), "undeclared names \\['zeta'\\]"),
    (lambda d: d["dynamics"]["mass_matrix"][0].__setitem__(1, "theta1 +"), "cannot parse"),
    (lambda d: d["coordinates"].reverse(), "passive ones first"),
    (lambda d: d.update(c_prefix="IWP"), "c_prefix"),
    (lambda d: d["dynamics"]["friction"][0].update(kind="stribeck"), "friction"),
    (lambda d: d["channels"][0].update(counts=0), "channel 'pendulum'"),
    (lambda d: d["stability"][0].update(status="proven"), "stability of pid"),
    (lambda d: d["dims"].update(NTHETA=4), "dims"),
    (lambda d: d.pop("theta"), "missing 'theta'"),
    (lambda d: d["coordinates"][0].pop("role"), "missing key 'role'"),
    (lambda d: d["theta"][0].update(interval=3), "wrong type"),
    (lambda d: d["channels"][0].update(counts="many"), "wrong type"),
])
def test_bad_plant_spec_is_refused_with_its_name(plant, edit, message):
    with pytest.raises(PlantSpecError, match=message):
        from_json(_edited(plant, edit))


def test_not_json_is_refused():
    with pytest.raises(PlantSpecError, match="not JSON"):
        from_json("{")


def test_iwp_declarations_reach_codegen(plant):
    """codegen's parameter table reads theta from the committed plant.spec.json (no SymPy at a
    run): the file must be this derivation's, and the table's theta bounds the plant's."""
    from codegen import config, param_ranges, param_table
    path = param_table.plant_spec_path("iwp")
    assert path.read_text() == plant.to_json(), f"stale {path}: python -m derive.plants iwp > {path}"
    intervals = [param_ranges.PARAMETER_INTERVALS["theta"]] * 4 + [param_ranges.CONFIG_INTERVALS["theta5"]]
    assert [p.interval for p in plant.theta] == [(i.low, i.high) for i in intervals]
    assert [r["config_key"] for r in param_table.plant_theta("iwp")] == [p.config_key for p in plant.theta]
    fields = set(config.Measurement.__annotations__)
    for channel in plant.channels:
        for key in (channel.counts_key, channel.speed_limit_key):
            section, name = key.split(".")
            assert section == "measurement" and name in fields, key
    assert {s.controller for s in plant.stability} == {"pid", "model_based", "rac", "nnc"}
