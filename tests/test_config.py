"""Loading and validation of the experiment configs (codegen/config.py)."""
import copy
import dataclasses
import hashlib
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from codegen.config import ConfigError, load_config, load_config_text

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
SRC = "cfg.toml"


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)  # nan, inf, -inf are valid TOML floats
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(v)


def dumps(data):
    """Minimal TOML writer for the config shape (top-level tables, one level of sub-tables)."""
    lines = []
    for section, table in data.items():
        if not isinstance(table, dict):
            lines.append(f"{section} = {_toml_value(table)}")
    for section, table in data.items():
        if not isinstance(table, dict):
            continue
        lines.append(f"[{section}]")
        subtables = {}
        for k, v in table.items():
            if isinstance(v, dict):
                subtables[k] = v
            else:
                lines.append(f"{k} = {_toml_value(v)}")
        for k, sub in subtables.items():
            lines.append(f"[{section}.{k}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in sub.items())
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def paper_data():
    return tomllib.loads((CONFIGS / "paper.toml").read_text())


@pytest.fixture
def base(paper_data):
    return copy.deepcopy(paper_data)


def load(data):
    return load_config_text(dumps(data), source=SRC)


def raises(data, key, expected):
    """Loading data fails with a line naming SRC, the dotted key and the expectation."""
    pattern = rf"{re.escape(SRC)}: {re.escape(key)}: expected [^\n]*{expected}"
    with pytest.raises(ConfigError, match=pattern) as info:
        load(data)
    return info.value


# ---------------------------------------------------------------------------------------------
# The shipped configs
# ---------------------------------------------------------------------------------------------

def test_paper_config_has_the_experiment_of_section_6():
    c = load_config(CONFIGS / "paper.toml")
    assert c.meta.name == "paper"
    assert c.plant.name == "paper-fit"
    assert c.plant.gravity == 9.81
    assert (c.trajectory.amplitude, c.trajectory.frequency, c.trajectory.offset) == (0.25, 10.0, math.pi)
    assert (c.initial.q1, c.initial.q2, c.initial.dq1, c.initial.dq2) == (math.pi, 0.0, 0.0, 0.0)
    assert (c.timing.period, c.timing.duration, c.timing.steps) == (0.001, 10.0, 10000)
    assert dataclasses.astuple(c.gains) == (10.0, 3.0, 10.0, 2.0, 0.1)
    assert c.model_based.sign_argument == "s"
    assert c.rac.gamma == (0.01, 1e-5, 1e-5, 1.0)
    assert c.rac.theta_hat0 == (0.0, 0.0, 0.0, 0.0)
    assert c.nnc.neurons == 10 and c.nnc.v_bound == 1.0 and c.nnc.kappa == 0.1
    assert c.nnc.n_diag == (1.0,) * 10
    # (48): delta > eps_bar + kappa mu^2 / 4 holds for the assumed bounds
    assert c.gains.delta > c.nnc.eps_bar + c.nnc.kappa * c.nnc.mu**2 / 4
    assert c.actuator.saturation == 10.0
    assert c.measurement == type(c.measurement)(False, 4000, 2000, 50.0, 100.0, 2000.0)


def test_heavy_wheel_config():
    c = load_config(CONFIGS / "heavy-wheel.toml")
    p = load_config(CONFIGS / "paper.toml")
    assert c.plant.name == "heavy-wheel"
    assert (c.trajectory.amplitude, c.trajectory.frequency) == (0.15, 8.0)
    assert c.trajectory.offset == math.pi
    assert dataclasses.astuple(c.gains) == (12.0, 3.5, 8.0, 1.5, 0.1)
    for section in ("initial", "timing", "model_based", "rac", "nnc", "actuator", "measurement"):
        assert getattr(c, section) == getattr(p, section), section


def test_spong_config_loads_with_the_papers_gains():
    c = load_config(CONFIGS / "spong-2001.toml")
    p = load_config(CONFIGS / "paper.toml")
    assert c.plant.name == "spong-2001"
    assert c.plant.theta[1] == 0.0
    for section in ("trajectory", "initial", "timing", "gains", "model_based", "rac", "nnc",
                    "actuator", "measurement"):
        assert getattr(c, section) == getattr(p, section), section


def test_source_and_content_hash():
    path = CONFIGS / "paper.toml"
    c = load_config(path)
    assert c.source == path
    assert c.content_hash == hashlib.sha256(path.read_bytes()).hexdigest()
    t = load_config_text(path.read_text())
    assert t.source == Path("<string>")
    assert t.content_hash == c.content_hash  # the file is UTF-8 text
    assert t == c  # source and hash are not part of equality


def test_config_is_frozen():
    c = load_config(CONFIGS / "paper.toml")
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.gains.kp = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.plant = None
    hash(c)  # a frozen tree of tuples is hashable


def test_to_dict_is_plain_and_complete():
    c = load_config(CONFIGS / "paper.toml")
    d = c.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert d["gains"] == {"kp": 10.0, "kd": 3.0, "ki": 10.0, "alpha": 2.0, "delta": 0.1}
    assert d["plant"]["theta"] == list(c.plant.theta) and d["plant"]["phi"] == list(c.plant.phi)
    assert d["timing"]["steps"] == 10000
    assert d["content_hash"] == c.content_hash and d["source"] == str(c.source)
    assert "source" not in c.to_dict(include_source=False)


def test_int_is_accepted_for_float(base):
    base["gains"]["kp"] = 10
    base["timing"]["duration"] = 10
    c = load(base)
    assert c.gains.kp == 10.0 and isinstance(c.gains.kp, float)
    assert c.timing.duration == 10.0


# ---------------------------------------------------------------------------------------------
# NNC helpers
# ---------------------------------------------------------------------------------------------

def test_input_weights_are_the_seeded_uniform_draw(base):
    base["nnc"].update(neurons=7, seed=123, v_bound=0.5)
    nnc = load(base).nnc
    V = nnc.input_weights()
    assert V.shape == (5, 7)
    np.testing.assert_array_equal(V, np.random.default_rng(123).uniform(-0.5, 0.5, size=(5, 7)))
    np.testing.assert_array_equal(V, nnc.input_weights())  # reproducible
    assert np.all(np.abs(V) <= 0.5)


def test_n_gain_scalar_and_list(base):
    base["nnc"].update(neurons=3, n_gain=2)
    assert load(base).nnc.n_diag == (2.0, 2.0, 2.0)
    base["nnc"]["n_gain"] = [1.0, 2.0, 3]
    assert load(base).nnc.n_diag == (1.0, 2.0, 3.0)


# ---------------------------------------------------------------------------------------------
# File-level errors
# ---------------------------------------------------------------------------------------------

def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=rf"{re.escape(str(path))}: expected an existing config file"):
        load_config(path)


def test_toml_syntax_error_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[gains]\nkp = = 1\n")
    with pytest.raises(ConfigError, match=rf"{re.escape(str(path))}: expected valid TOML, got a syntax error"):
        load_config(path)


def test_unknown_section(base):
    base["extra"] = {"x": 1}
    raises(base, "extra", "one of the sections meta, plant, trajectory")


def test_unknown_key_lists_the_allowed_ones(base):
    base["gains"]["kq"] = 1.0
    err = raises(base, "gains.kq", "one of the keys kp, kd, ki, alpha, delta")
    assert "unknown key" in str(err)


def test_missing_section(base):
    del base["rac"]
    raises(base, "rac", r"the section \[rac\], got nothing")


def test_section_that_is_not_a_table(base):
    base["actuator"] = 10.0
    raises(base, "actuator", r"the section \[actuator\] \(a table\), got 10.0")


def test_missing_key(base):
    del base["timing"]["period"]
    err = raises(base, "timing.period", "a positive number of seconds, got nothing")
    assert "missing" in str(err)


@pytest.mark.parametrize("value, found", [
    (True, "the boolean true"),
    ("10", "the string '10'"),
    ([10.0], "a list of 1 item"),
])
def test_wrong_type_for_a_number(base, value, found):
    base["gains"]["kp"] = value
    raises(base, "gains.kp", f"a positive number, got {re.escape(found)}")


def test_wrong_list_length(base):
    base["rac"]["gamma"] = [0.01, 1e-5, 1.0]
    raises(base, "rac.gamma", "a list of 4 numbers, got a list of 3 items")


def test_wrong_type_in_list(base):
    base["rac"]["theta_hat0"] = [0.0, "x", 0.0, 0.0]
    raises(base, "rac.theta_hat0", "entry 2 to be a finite number, got entry 2 = the string 'x'")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_rejected(base, value):
    base["initial"]["dq1"] = value
    raises(base, "initial.dq1", f"a finite number, got {re.escape(repr(value))}")


def test_non_finite_in_a_positive_key(base):
    base["gains"]["kd"] = math.inf
    raises(base, "gains.kd", r"a positive number \(finite\), got inf")


def test_non_finite_in_a_list(base):
    base["rac"]["gamma"] = [0.01, math.nan, 1e-5, 1.0]
    raises(base, "rac.gamma", "entry 2 to be a positive number.*got entry 2 = nan")


def test_all_problems_are_reported_together(base):
    base["gains"]["kp"] = -1.0
    base["gains"]["bogus"] = 1
    del base["nnc"]["mu"]
    base["actuator"]["saturation"] = 0
    with pytest.raises(ConfigError) as info:
        load(base)
    err = info.value
    assert len(err.problems) == 4
    assert str(err).count("\n") == 3
    assert f"{SRC}: gains.kp: expected a positive number, got -1.0" in err.problems
    assert any(p.startswith(f"{SRC}: gains.bogus: ") for p in err.problems)
    assert any(p.startswith(f"{SRC}: nnc.mu: ") for p in err.problems)
    assert any(p.startswith(f"{SRC}: actuator.saturation: ") for p in err.problems)


# ---------------------------------------------------------------------------------------------
# [meta], [plant]
# ---------------------------------------------------------------------------------------------

def test_meta_name_must_be_a_non_empty_string(base):
    base["meta"]["name"] = ""
    raises(base, "meta.name", "a non-empty string")
    base["meta"]["name"] = 3
    raises(base, "meta.name", "a non-empty string, got 3")


def test_unknown_plant_set_lists_the_known_ones(base):
    base["plant"]["set"] = "nope"
    raises(base, "plant.set", r"one of the plant sets in plants.toml \(paper-fit, heavy-wheel, spong-2001\), got the string 'nope'")


def test_plant_set_must_be_a_string(base):
    base["plant"]["set"] = 1
    raises(base, "plant.set", "the name of a plant set")


def test_more_than_one_plant_description(base):
    base["plant"]["theta"] = [0.377, 0.005, 0.0119, 2.356, 0.00754]
    raises(base, "plant", r"exactly one of plant.set, plant.theta, plant.phi, \[plant.physical\], got plant.set, plant.theta")


def test_no_plant_description(base):
    base["plant"] = {"gravity": 9.81}
    raises(base, "plant", "exactly one of plant.set.*, got none of them")


def test_unknown_plant_key(base):
    base["plant"]["mass"] = 1.0
    raises(base, "plant.mass", "one of the keys set, theta, phi, physical, gravity")


@pytest.mark.parametrize("g", [0.0, -9.81])
def test_gravity_must_be_positive(base, g):
    base["plant"]["gravity"] = g
    raises(base, "plant.gravity", "a positive number")


def test_gravity_is_optional(base):
    del base["plant"]["gravity"]
    assert load(base).plant.gravity == 9.81
    base["plant"]["gravity"] = 9.8
    assert load(base).plant.gravity == 9.8


def test_plant_given_as_theta(base):
    theta = [0.377, 0.005, 0.0119, 2.356, 0.00754]
    base["plant"] = {"theta": theta}
    p = load(base).plant
    assert p.theta == tuple(theta)
    assert p.name == "paper"  # the config's name
    assert p.phi == pytest.approx((0.3847, 0.007694, 2.356, 0.005, 0.0119), rel=1e-3)


def test_plant_given_as_phi(base):
    base["plant"] = {"phi": [0.3847, 0.007694, 2.356, 0.005, 0.0119]}
    p = load(base).plant
    assert p.theta == pytest.approx((0.377, 0.005, 0.0119, 2.356, 0.00754), rel=1e-3)


PHYSICAL = {"m1": 0.2, "I1": 0.003, "lc1": 0.1, "l1": 0.15, "m2": 0.3, "I2": 0.001, "fv1": 0.001, "fv2": 0.0}


def test_plant_given_as_physical(base):
    base["plant"] = {"physical": dict(PHYSICAL), "gravity": 9.8}
    p = load(base).plant
    assert p.phi[1] == PHYSICAL["I2"] and p.phi[2] == pytest.approx(0.2 * 0.1 + 0.3 * 0.15)
    assert p.gravity == 9.8


@pytest.mark.parametrize("i, value, expected", [
    (0, 0.0, "theta1 to be a positive number"),
    (1, -0.1, r"theta2 to be a non-negative number \(pendulum friction\)"),
    (2, -0.1, r"theta3 to be a non-negative number \(wheel friction\)"),
    (3, 0.0, "theta4 to be a positive number"),
    (4, -1.0, "theta5 to be a positive number"),
])
def test_theta_entries(base, i, value, expected):
    theta = [0.377, 0.005, 0.0119, 2.356, 0.00754]
    theta[i] = value
    base["plant"] = {"theta": theta}
    raises(base, "plant.theta", expected + f", got theta{i + 1} = {re.escape(repr(value))}")


def test_theta_frictions_may_be_zero(base):
    base["plant"] = {"theta": [0.377, 0.0, 0.0, 2.356, 0.00754]}
    assert load(base).plant.phi[3:] == (0.0, 0.0)


def test_theta1_not_above_theta5_is_impossible(base):
    base["plant"] = {"theta": [0.01, 0.005, 0.0119, 2.356, 0.02]}
    err = raises(base, "plant.theta", "theta1 > theta5")
    assert "impossible" in str(err) and "phi2/phi1 = theta5/theta1 must be < 1" in str(err)
    base["plant"] = {"theta": [0.02, 0.005, 0.0119, 2.356, 0.02]}
    raises(base, "plant.theta", "theta1 > theta5")


def test_theta_wrong_length(base):
    base["plant"] = {"theta": [0.377, 0.005, 0.0119, 2.356]}
    raises(base, "plant.theta", "a list of 5 numbers, got a list of 4 items")


@pytest.mark.parametrize("i, value, expected", [
    (0, -1.0, "phi1 to be a positive number"),
    (1, 0.0, "phi2 to be a positive number"),
    (2, 0.0, "phi3 to be a positive number"),
    (3, -0.1, "phi4 to be a non-negative number"),
    (4, -0.1, "phi5 to be a non-negative number"),
])
def test_phi_entries(base, i, value, expected):
    phi = [0.3847, 0.007694, 2.356, 0.005, 0.0119]
    phi[i] = value
    base["plant"] = {"phi": phi}
    raises(base, "plant.phi", expected)


def test_phi2_not_below_phi1_is_impossible(base):
    base["plant"] = {"phi": [0.3, 0.3, 2.356, 0.005, 0.0119]}
    raises(base, "plant.phi", "phi1 > phi2.*phi2/phi1 must be < 1")


@pytest.mark.parametrize("key, value, expected", [
    ("m1", 0.0, "a positive mass"),
    ("m2", -0.3, "a positive mass"),
    ("I1", 0.0, "a positive inertia"),
    ("I2", -1e-3, "a positive inertia"),
    ("lc1", 0.0, "a positive length"),
    ("l1", -0.1, "a positive length"),
    ("fv1", -0.1, "a non-negative friction"),
    ("fv2", -0.1, "a non-negative friction"),
])
def test_physical_values(base, key, value, expected):
    base["plant"] = {"physical": dict(PHYSICAL, **{key: value})}
    raises(base, f"plant.physical.{key}", f"{expected}, got {re.escape(repr(value))}")


def test_physical_missing_and_unknown_keys(base):
    physical = dict(PHYSICAL, mass=1.0)
    del physical["I2"]
    base["plant"] = {"physical": physical}
    raises(base, "plant.physical.I2", "a positive inertia, got nothing")
    raises(base, "plant.physical.mass", "one of the keys m1, I1, lc1, l1, m2, I2, fv1, fv2")


def test_physical_must_be_a_table(base):
    base["plant"] = {"physical": [1.0, 2.0]}
    raises(base, "plant.physical", r"a table \[plant.physical\]")


# ---------------------------------------------------------------------------------------------
# [timing]
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("value", [0.0, -0.001])
def test_period_must_be_positive(base, value):
    base["timing"]["period"] = value
    raises(base, "timing.period", "a positive number of seconds")


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_duration_must_be_positive(base, value):
    base["timing"]["duration"] = value
    raises(base, "timing.duration", "a positive number of seconds")


def test_duration_shorter_than_one_period(base):
    base["timing"]["duration"] = 0.0005
    raises(base, "timing.duration", r"at least one period \(timing.period = 0.001 s\), got 0.0005")


def test_duration_not_an_integer_number_of_periods(base):
    base["timing"]["duration"] = 10.0005
    raises(base, "timing.duration", r"an integer number of periods \(timing.period = 0.001 s\), got 10.0005 \(10000.5 periods\)")


@pytest.mark.parametrize("period, duration, steps", [(0.1, 0.3, 3), (0.001, 10.0, 10000), (0.001, 0.001, 1),
                                                     (0.003, 0.999, 333)])
def test_duration_integer_periods_despite_rounding(base, period, duration, steps):
    # 0.3 / 0.1 = 2.9999999999999996 in floating point: still three periods
    base["timing"].update(period=period, duration=duration)
    base["measurement"]["velocity_cutoff_hz"] = 1.0
    assert load(base).timing.steps == steps


def test_duration_within_relative_tolerance(base):
    base["timing"].update(period=0.001, duration=10.0 * (1 + 1e-12))
    assert load(base).timing.steps == 10000
    base["timing"].update(duration=10.0 * (1 + 1e-7))
    raises(base, "timing.duration", "an integer number of periods")


# ---------------------------------------------------------------------------------------------
# [gains], [model_based], [rac]
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("key", ["kp", "kd", "alpha", "delta"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_positive_gains(base, key, value):
    base["gains"][key] = value
    raises(base, f"gains.{key}", f"a positive number, got {re.escape(repr(value))}")


def test_ki_may_be_zero_but_not_negative(base):
    base["gains"]["ki"] = 0.0
    assert load(base).gains.ki == 0.0
    base["gains"]["ki"] = -1.0
    raises(base, "gains.ki", "a non-negative number, got -1.0")


@pytest.mark.parametrize("value", ["z", "S", 1])
def test_sign_argument(base, value):
    base["model_based"]["sign_argument"] = value
    raises(base, "model_based.sign_argument", '"s" or "y"')


def test_sign_argument_y(base):
    base["model_based"]["sign_argument"] = "y"
    assert load(base).model_based.sign_argument == "y"


@pytest.mark.parametrize("value", [0.0, -0.01])
def test_gamma_entries_positive(base, value):
    base["rac"]["gamma"] = [0.01, 1e-5, value, 1.0]
    raises(base, "rac.gamma", rf"entry 3 to be a positive number \(Gamma must be positive definite\), got entry 3 = {re.escape(repr(value))}")


def test_theta_hat0_any_sign(base):
    base["rac"]["theta_hat0"] = [-1.0, 0, 2.0, -3]
    assert load(base).rac.theta_hat0 == (-1.0, 0.0, 2.0, -3.0)


# ---------------------------------------------------------------------------------------------
# [nnc]
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("value, found", [(0, "0"), (-3, "-3"), (10.0, "10.0"), (True, "the boolean true")])
def test_neurons_positive_int(base, value, found):
    base["nnc"]["neurons"] = value
    raises(base, "nnc.neurons", f"a positive integer number of neurons L, got {re.escape(found)}")


@pytest.mark.parametrize("value, found", [(-1, "-1"), (1.5, "1.5"), ("7", "the string '7'")])
def test_seed_non_negative_int(base, value, found):
    base["nnc"]["seed"] = value
    raises(base, "nnc.seed", f"a non-negative integer seed, got {re.escape(found)}")


def test_seed_zero_is_fine(base):
    base["nnc"]["seed"] = 0
    assert load(base).nnc.seed == 0


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_v_bound_positive(base, value):
    base["nnc"]["v_bound"] = value
    raises(base, "nnc.v_bound", "a positive number")


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_scalar_n_gain_positive(base, value):
    base["nnc"]["n_gain"] = value
    raises(base, "nnc.n_gain", "a positive number")


def test_n_gain_list_entries_positive(base):
    base["nnc"].update(neurons=3, n_gain=[1.0, 0.0, 1.0])
    raises(base, "nnc.n_gain", "entry 2 to be a positive number, got entry 2 = 0.0")


def test_n_gain_list_length_must_be_L(base):
    base["nnc"].update(neurons=3, n_gain=[1.0, 1.0])
    raises(base, "nnc.n_gain", "a list of L = nnc.neurons = 3 positive numbers, got a list of 2 items")


def test_n_gain_wrong_type(base):
    base["nnc"]["n_gain"] = "I"
    raises(base, "nnc.n_gain", "a positive number or a list of L")


@pytest.mark.parametrize("value", [0.0, -0.1])
def test_kappa_positive(base, value):
    base["nnc"]["kappa"] = value
    raises(base, "nnc.kappa", "a positive number")


def test_eps_bar_non_negative(base):
    base["nnc"]["eps_bar"] = 0.0
    assert load(base).nnc.eps_bar == 0.0
    base["nnc"]["eps_bar"] = -0.01
    raises(base, "nnc.eps_bar", "a non-negative number, got -0.01")


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_mu_positive(base, value):
    base["nnc"]["mu"] = value
    raises(base, "nnc.mu", "a positive number")


# ---------------------------------------------------------------------------------------------
# [actuator], [measurement]
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("value", [0.0, -10.0])
def test_saturation_positive(base, value):
    base["actuator"]["saturation"] = value
    raises(base, "actuator.saturation", "a positive voltage")


@pytest.mark.parametrize("key", ["pendulum_counts_per_rev", "wheel_counts_per_rev"])
@pytest.mark.parametrize("value, found", [(0, "0"), (-4000, "-4000"), (4000.0, "4000.0")])
def test_counts_per_rev(base, key, value, found):
    base["measurement"][key] = value
    raises(base, f"measurement.{key}", f"an integer number of counts per revolution >= 1, got {re.escape(found)}")


def test_counts_per_rev_one_is_fine(base):
    base["measurement"]["wheel_counts_per_rev"] = 1
    assert load(base).measurement.wheel_counts_per_rev == 1


@pytest.mark.parametrize("value", [0.0, -50.0])
def test_velocity_cutoff_positive(base, value):
    base["measurement"]["velocity_cutoff_hz"] = value
    raises(base, "measurement.velocity_cutoff_hz", "a positive frequency in Hz")


@pytest.mark.parametrize("value", [500.0, 600.0])
def test_velocity_cutoff_below_nyquist(base, value):
    base["measurement"]["velocity_cutoff_hz"] = value
    raises(base, "measurement.velocity_cutoff_hz",
           rf"below the Nyquist frequency 1/\(2 timing.period\) = 500 Hz, got {re.escape(repr(value))}")


def test_velocity_cutoff_nyquist_follows_the_period(base):
    base["timing"]["period"] = 0.01
    base["measurement"]["velocity_cutoff_hz"] = 60.0
    raises(base, "measurement.velocity_cutoff_hz", "Nyquist frequency .* = 50 Hz")
    base["measurement"]["velocity_cutoff_hz"] = 49.0
    assert load(base).measurement.velocity_cutoff_hz == 49.0


@pytest.mark.parametrize("value, found", [(1, "1"), ("false", "the string 'false'")])
def test_ideal_must_be_a_boolean(base, value, found):
    base["measurement"]["ideal"] = value
    raises(base, "measurement.ideal", rf"a boolean \(true or false\), got {re.escape(found)}")


@pytest.mark.parametrize("key", ["max_pendulum_speed", "max_wheel_speed"])
@pytest.mark.parametrize("value", [0.0, -5.0])
def test_encoder_speed_limits_must_be_positive(base, key, value):
    base["measurement"][key] = value
    raises(base, f"measurement.{key}", "a positive speed in rad/s")
