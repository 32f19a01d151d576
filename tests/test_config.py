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
    assert dataclasses.astuple(c.gains) == (10.0, 3.0, 10.0, 2.0, 0.1, False)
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
    assert dataclasses.astuple(c.gains) == (12.0, 3.5, 8.0, 1.5, 0.1, False)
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
    assert d["gains"] == {"kp": 10.0, "kd": 3.0, "ki": 10.0, "alpha": 2.0, "delta": 0.1,
                          "conditional_integration": False}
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
    raises(base, "rac", r"the section \[rac\][^\n]*, got nothing")


def test_section_that_is_not_a_table(base):
    base["actuator"] = 10.0
    raises(base, "actuator", r"the section \[actuator\] \(a table\)[^\n]*, got 10.0")


def test_missing_key(base):
    del base["timing"]["period"]
    err = raises(base, "timing.period", r"a sampling period in \[1e-05, 1\] s, got nothing")
    assert "missing" in str(err)


@pytest.mark.parametrize("value, found", [
    (True, "the boolean true"),
    ("10", "the string '10'"),
    ([10.0], "a list of 1 item"),
])
def test_wrong_type_for_a_number(base, value, found):
    base["gains"]["kp"] = value
    raises(base, "gains.kp", rf"a positive gain in \(0, 100000\] V/rad, got {re.escape(found)}")


def test_wrong_list_length(base):
    base["rac"]["gamma"] = [0.01, 1e-5, 1.0]
    raises(base, "rac.gamma", "a list of 4 numbers[^\\n]*, got a list of 3 items")


def test_wrong_type_in_list(base):
    base["rac"]["theta_hat0"] = [0.0, "x", 0.0, 0.0]
    raises(base, "rac.theta_hat0", r"entry 2 to be a number in \[-1000, 1000\][^\n]*, got entry 2 = the string 'x'")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_rejected(base, value):
    base["initial"]["dq1"] = value
    raises(base, "initial.dq1", f"a finite number[^\\n]*, got {re.escape(repr(value))}")


def test_non_finite_in_a_positive_key(base):
    base["gains"]["kd"] = math.inf
    raises(base, "gains.kd", r"a positive gain in \(0, 10000\] V s/rad \(a finite number\), got inf")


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
    assert f"{SRC}: gains.kp: expected a positive gain in (0, 100000] V/rad, got -1.0" in err.problems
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
    raises(base, "meta.name", "a non-empty string[^\\n]*, got 3")


def test_unknown_plant_set_lists_the_known_ones(base):
    base["plant"]["set"] = "nope"
    raises(base, "plant.set", r"one of the plant sets in plants.toml \(paper-fit, heavy-wheel, spong-2001\)[^\n]*, got the string 'nope'")


def test_plant_set_must_be_a_string(base):
    base["plant"]["set"] = 1
    raises(base, "plant.set", "the name of a plant set")


def test_more_than_one_plant_description(base):
    base["plant"]["theta"] = [0.377, 0.005, 0.0119, 2.356, 0.00754]
    raises(base, "plant", r"exactly one of plant.set, plant.theta, plant.phi, \[plant.physical\][^\n]*, got plant.set, plant.theta")


def test_no_plant_description(base):
    base["plant"] = {"gravity": 9.81}
    raises(base, "plant", "exactly one of plant.set.*[^\\n]*, got none of them")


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
    raises(base, "plant.theta", expected + f"[^\\n]*, got theta{i + 1} = {re.escape(repr(value))}")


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
    raises(base, "plant.theta", "a list of 5 numbers[^\\n]*, got a list of 4 items")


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
    raises(base, f"plant.physical.{key}", f"{expected}[^\\n]*, got {re.escape(repr(value))}")


def test_physical_missing_and_unknown_keys(base):
    physical = dict(PHYSICAL, mass=1.0)
    del physical["I2"]
    base["plant"] = {"physical": physical}
    raises(base, "plant.physical.I2", "a positive inertia[^\\n]*, got nothing")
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
    raises(base, "timing.period", r"a sampling period in \[1e-05, 1\] s")


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_duration_must_be_positive(base, value):
    base["timing"]["duration"] = value
    raises(base, "timing.duration", "a positive number of seconds")


def test_duration_shorter_than_one_period(base):
    base["timing"]["duration"] = 0.0005
    raises(base, "timing.duration", r"at least one period \(timing.period = 0.001 s\)[^\n]*, got 0.0005")


def test_duration_not_an_integer_number_of_periods(base):
    base["timing"]["duration"] = 10.0005
    raises(base, "timing.duration", r"an integer number of periods \(timing.period = 0.001 s\)[^\n]*, got 10.0005 \(10000.5 periods\)")


@pytest.mark.parametrize("period, duration, steps", [(0.01, 0.29, 29), (0.001, 10.0, 10000), (0.001, 0.001, 1),
                                                     (0.003, 0.999, 333)])
def test_duration_integer_periods_despite_rounding(base, period, duration, steps):
    # 0.29 / 0.01 = 28.999999999999996 in floating point: still 29 periods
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
    raises(base, f"gains.{key}", rf"a positive (gain|number) in \(0, [0-9]+\][^\n]*, got {re.escape(repr(value))}")


def test_ki_may_be_zero_but_not_negative(base):
    base["gains"]["ki"] = 0.0
    assert load(base).gains.ki == 0.0
    base["gains"]["ki"] = -1.0
    raises(base, "gains.ki", r"a non-negative gain in \[0, 100000\] V/\(rad s\), got -1.0")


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
    raises(base, "rac.gamma", rf"entry 3 to be a positive number \(Gamma must be positive definite\)[^\n]*, got entry 3 = {re.escape(repr(value))}")


def test_theta_hat0_any_sign(base):
    base["rac"]["theta_hat0"] = [-1.0, 0, 2.0, -3]
    assert load(base).rac.theta_hat0 == (-1.0, 0.0, 2.0, -3.0)


# ---------------------------------------------------------------------------------------------
# [nnc]
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("value, found", [(0, "0"), (-3, "-3"), (10.0, "10.0"), (True, "the boolean true")])
def test_neurons_positive_int(base, value, found):
    base["nnc"]["neurons"] = value
    raises(base, "nnc.neurons", f"a positive integer number of neurons L[^\\n]*, got {re.escape(found)}")


@pytest.mark.parametrize("value, found", [(-1, "-1"), (1.5, "1.5"), ("7", "the string '7'")])
def test_seed_non_negative_int(base, value, found):
    base["nnc"]["seed"] = value
    raises(base, "nnc.seed", f"a non-negative integer seed[^\\n]*, got {re.escape(found)}")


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
    raises(base, "nnc.n_gain", "entry 2 to be a positive number[^\\n]*, got entry 2 = 0.0")


def test_n_gain_list_length_must_be_L(base):
    base["nnc"].update(neurons=3, n_gain=[1.0, 1.0])
    raises(base, "nnc.n_gain", "a list of L = nnc.neurons = 3 positive numbers[^\\n]*, got a list of 2 items")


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
    raises(base, "nnc.eps_bar", "a non-negative number[^\\n]*, got -0.01")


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
    raises(base, f"measurement.{key}", rf"an integer number of counts per revolution in \[1, 16777216\], got {re.escape(found)}")


def test_one_count_per_period_must_be_a_valid_encoder_step(base):
    # 2000 rad/s x 1 ms = 2 rad per period < one count (2 pi rad): every wheel movement would fault
    base["measurement"]["wheel_counts_per_rev"] = 1
    raises(base, "measurement.max_wheel_speed",
           r"max_wheel_speed \* period > 6.28\S* / wheel_counts_per_rev.*one wheel encoder count per "
           r"period must be a valid step.*got measurement.max_wheel_speed = 2000, timing.period = 0.001, "
           r"measurement.wheel_counts_per_rev = 1")
    base["measurement"]["wheel_counts_per_rev"] = 4  # 8 rad per period > 2 pi / 4
    assert load(base).measurement.wheel_counts_per_rev == 4


@pytest.mark.parametrize("bits", [8, 9, 10])
def test_a_counter_too_narrow_for_one_valid_step_is_refused(base, bits):
    """Issue 19: with the paper's wheel (2000 counts, 2000 rad/s at 1 ms: 637 counts per period) an
    8- to 10-bit counter cannot tell a valid step from a wrap (tick_span 0: every step faulted)."""
    base["measurement"]["counter_bits"] = bits
    raises(base, "measurement.max_wheel_speed",
           r"max_wheel_speed \* period < \(half_counter\(counter_bits\) - 1\) .*a valid wheel step of one period must "
           rf"stay below half the counter.*measurement.counter_bits = {bits}")
    base["measurement"]["counter_bits"] = 11
    assert load(base).measurement.counter_bits == 11


@pytest.mark.parametrize("value", [0.0, -50.0])
def test_velocity_cutoff_positive(base, value):
    base["measurement"]["velocity_cutoff_hz"] = value
    raises(base, "measurement.velocity_cutoff_hz", r"a frequency in \[0.1, 50000\] Hz")


@pytest.mark.parametrize("value", [500.0, 600.0])
def test_velocity_cutoff_below_nyquist(base, value):
    base["measurement"]["velocity_cutoff_hz"] = value
    raises(base, "measurement.velocity_cutoff_hz",
           rf"velocity_cutoff_hz \* period < 0.5 \(Nyquist: the velocity low-pass cutoff must be below 1/\(2 T\)\), got measurement.velocity_cutoff_hz = {value:g}, timing.period = 0.001")


def test_velocity_cutoff_nyquist_follows_the_period(base):
    base["timing"]["period"] = 0.01
    base["measurement"]["velocity_cutoff_hz"] = 60.0
    raises(base, "measurement.velocity_cutoff_hz", r"Nyquist.*, got measurement.velocity_cutoff_hz = 60, timing.period = 0.01")
    base["measurement"]["velocity_cutoff_hz"] = 49.0
    assert load(base).measurement.velocity_cutoff_hz == 49.0


@pytest.mark.parametrize("value, found", [(1, "1"), ("false", "the string 'false'")])
def test_ideal_must_be_a_boolean(base, value, found):
    base["measurement"]["ideal"] = value
    raises(base, "measurement.ideal", rf"a boolean \(true or false\)[^\n]*, got {re.escape(found)}")


@pytest.mark.parametrize("key", ["max_pendulum_speed", "max_wheel_speed"])
@pytest.mark.parametrize("value", [0.0, -5.0])
def test_encoder_speed_limits_must_be_positive(base, key, value):
    base["measurement"][key] = value
    raises(base, f"measurement.{key}", r"a speed \(encoder steps above speed x period are faults\) in \[1, 10000\] rad/s")


# ---------------------------------------------------------------------------------------------
# Issue 12 P1-P3: values that used to give a traceback or a broken build
# ---------------------------------------------------------------------------------------------

def _in_text(data_text_replacements):
    text = (CONFIGS / "paper.toml").read_text()
    for old, new in data_text_replacements:
        assert old in text, old
        text = text.replace(old, new)
    return text


def load_text(*replacements):
    return load_config_text(_in_text(replacements), source=SRC)


def refused(replacements, key, expected):
    """The edited paper.toml is refused with one line naming SRC, key and the expectation."""
    with pytest.raises(ConfigError) as info:
        load_text(*replacements)
    pattern = rf"^{re.escape(SRC)}: {re.escape(key)}: expected [^\n]*{expected}"
    assert any(re.search(pattern, line) for line in info.value.problems), str(info.value)
    return info.value


HUGE = "1" + "0" * 400  # 10**400: tomllib gives an int no double can hold


@pytest.mark.parametrize("old, new, key, expected", [
    ("kp = 10.0", f"kp = {HUGE}", "gains.kp", r"\(a finite number\), got an integer of 401 digits"),
    ("period = 0.001", f"period = {HUGE}", "timing.period", r"in \[1e-05, 1\] s \(a finite number\)"),
    ("q1 = 3.141592653589793", f"q1 = {HUGE}", "initial.q1", "a finite number"),
    ("neurons = 10", f"neurons = {HUGE}", "nnc.neurons", r"in \[1, 100\], got an integer of 401 digits"),
    ("seed = 2016", f"seed = {HUGE}", "nnc.seed", "a non-negative integer seed in"),
    ("gamma = [0.01,", f"gamma = [{HUGE},", "rac.gamma", "entry 1 to be a positive number"),
    ('set = "paper-fit"', f"theta = [{HUGE}, 0.0, 0.0, 1.0, 0.1]", "plant.theta", "theta1 to be"),
])
def test_p1_integers_beyond_any_double(old, new, key, expected):
    refused([(old, new)], key, expected)


def test_p1_tiny_period_and_huge_duration_do_not_round_infinity():
    refused([("period = 0.001", "period = 5e-324")], "timing.period", r"a sampling period in \[1e-05, 1\] s, got 5e-324")
    refused([("duration = 10.0", "duration = 1e308")], "timing.duration", r"in \(0, 3600\] s, got 1e\+308")


def test_a_duration_with_too_many_steps():
    refused([("period = 0.001", "period = 1e-5"), ("velocity_cutoff_hz = 50.0", "velocity_cutoff_hz = 50.0"),
             ("duration = 10.0", "duration = 3000.0")],
            "timing.duration", r"at most 10000000 periods of timing.period = 1e-05 s")


@pytest.mark.parametrize("old, new, key", [
    ("gravity = 9.81", "gravity = 1e39", "plant.gravity"),
    ("kp = 10.0", "kp = 1e39", "gains.kp"),
    ("gamma = [0.01,", "gamma = [1e39,", "rac.gamma"),
    ("saturation = 10.0", "saturation = 1e39", "actuator.saturation"),
    ("v_bound = 1.0", "v_bound = 1e308", "nnc.v_bound"),
    ("kd = 3.0", "kd = 1e308", "gains.kd"),
    ("mu = 1.0", "mu = 1e308", "nnc.mu"),
])
def test_p1_finite_values_beyond_any_physical_range(old, new, key):
    value = new.split("= ")[1].strip("[,")
    refused([(old, new)], key, rf"in [\[(][^\n]*, got [^\n]*{re.escape(value.replace('e', 'e+'))}")


def test_p1_theta1_1e300_in_a_plant_set_file(tmp_path):
    plants = tmp_path / "my_plants.toml"
    plants.write_text('[huge]\ntheta = [1e300, 0.0, 0.0, 1.0, 0.1]\ndescription = "x"\nprovenance = "y"\n')
    config = tmp_path / "c.toml"
    config.write_text(_in_text([('set = "paper-fit"', 'set = "huge"\nplants_file = "my_plants.toml"')]))
    with pytest.raises(ConfigError) as info:
        load_config(config)
    assert re.search(rf"^{re.escape(str(plants))}: huge.theta: expected theta1 to be a positive number in "
                     r"\(0, 1000\] [^\n]*, got theta1 = 1e\+300$", str(info.value), re.M), str(info.value)


@pytest.mark.parametrize("old, new, key", [
    ("gravity = 9.81", "gravity = 1e-50", "plant.gravity"),
    ("period = 0.001", "period = 1e-50", "timing.period"),
    ("saturation = 10.0", "saturation = 1e-50", "actuator.saturation"),
    ("velocity_cutoff_hz = 50.0", "velocity_cutoff_hz = 1e-50", "measurement.velocity_cutoff_hz"),
    ("max_pendulum_speed = 100.0", "max_pendulum_speed = 1e-50", "measurement.max_pendulum_speed"),
    ("max_wheel_speed = 2000.0", "max_wheel_speed = 1e-50", "measurement.max_wheel_speed"),
    ("v_bound = 1.0", "v_bound = 1e-50", "nnc.v_bound"),
    ("kappa = 0.1", "kappa = 0.1\nprojection = true\nw_hat_bound = 1e-50", "nnc.w_hat_bound"),
])
def test_p2_tiny_values_outside_the_physical_range(old, new, key):
    refused([(old, new)], key, r"in [\[(][^\n]*, got 1e-50")


@pytest.mark.parametrize("old, new, key", [
    ("alpha = 2.0", "alpha = 1e-50", "gains.alpha"),   # in (0, 1e4] but prints as 0.0f
    ("ki = 10.0", "ki = 1e-40", "gains.ki"),           # an f32 subnormal
    ("theta_hat0 = [0.0,", "theta_hat0 = [-1e-45,", "rac.theta_hat0"),
    ("amplitude = 0.25", "amplitude = 1e-39", "trajectory.amplitude"),
])
def test_p2_values_an_f32_build_cannot_hold(old, new, key):
    err = refused([(old, new)], key, r"representable in f32 \(0 or a magnitude within \[1.17549e-38, 3.40282e\+38\]; "
                                     r"the f32 build would print 0.0f\)")
    assert len(err.problems) == 1


def test_f32_representability_allows_zero_and_normal_values():
    c = load_text(("ki = 10.0", "ki = 0.0"), ("theta_hat0 = [0.0,", "theta_hat0 = [1.2e-38,"))
    assert c.gains.ki == 0.0 and c.rac.theta_hat0[0] == 1.2e-38


def test_p3_neurons_have_an_upper_bound():
    err = refused([("neurons = 10", "neurons = 1000000000000")], "nnc.neurons",
                  r"a positive integer number of neurons L in \[1, 100\], got 1000000000000")
    assert len(err.problems) == 1  # n_gain's length is not checked against an absurd L
    assert load_text(("neurons = 10", "neurons = 100")).nnc.neurons == 100


# ---------------------------------------------------------------------------------------------
# Constraints between fields (codegen/param_ranges.py)
# ---------------------------------------------------------------------------------------------

def test_issue_12_c3_kappa_that_makes_43_diverge_is_refused():
    err = refused([("kappa = 0.1", "kappa = 500.0")], "timing.period",
                  r"period \* kappa \* n_gain\[i\] \* .* < 1 \(\(43\) in forward Euler.*got timing.period = 0.001, "
                  r"nnc.kappa = 500, nnc.n_gain = \[1, 1, 1, 1, 1, 1, ...\]")
    assert "W_hat flips sign" in str(err)


def test_constraint_on_the_plant_kp_t2():
    refused([("kp = 10.0", "kp = 99000.0"), ("period = 0.001", "period = 0.01"), ("duration = 10.0", "duration = 1.0"),
             ("max_wheel_speed = 2000.0", "max_wheel_speed = 2000.0")],
            "gains.kp", r"kp \* period \* period < 4 \* theta\[0\] .*got gains.kp = 99000, timing.period = 0.01, "
                        r"plant theta = \[0.377, 0.005, 0.0119, 2.356\]")


def test_every_shipped_config_meets_every_constraint():
    from codegen import param_ranges
    for path in sorted(CONFIGS.glob("*.toml")):
        if path.name == "plants.toml":
            continue
        values = load_config(path).parameter_values()
        for c in (*param_ranges.CONSTRAINTS, *param_ranges.CONFIG_CONSTRAINTS):
            if set(c.names) <= set(values):  # the projection boxes' only where the projection is on
                assert param_ranges.evaluate(c.expr, values), (path.name, c.expr)


# ---------------------------------------------------------------------------------------------
# Did you mean, plants_file, projection
# ---------------------------------------------------------------------------------------------

def test_unknown_key_suggests_the_closest(base):
    base["gains"]["kq"] = 1.0
    err = raises(base, "gains.kq", r"one of the keys kp, kd, ki, alpha, delta, conditional_integration of \[gains\], got an unknown key "
                                   r"\(did you mean kp\?\)")
    assert len(err.problems) == 1
    base["gains"].pop("kq")
    base["measurement"]["velocity_cutof_hz"] = base["measurement"].pop("velocity_cutoff_hz")
    err = raises(base, "measurement.velocity_cutof_hz", r"\(did you mean velocity_cutoff_hz\?\)")
    assert f"{SRC}: measurement.velocity_cutoff_hz: expected a frequency in [0.1, 50000] Hz, got nothing (missing key)" \
        in err.problems


def test_unknown_key_far_from_any_gets_no_suggestion(base):
    base["gains"]["zzzzzz"] = 1.0
    err = raises(base, "gains.zzzzzz", "got an unknown key")
    assert "did you mean" not in str(err)


def test_unknown_section_and_subtable_key_suggest(base):
    base["gain"] = base.pop("gains")
    err = raises(base, "gain", r"one of the sections .*, got an unknown section \(did you mean gains\?\)")
    assert f"{SRC}: gains: expected the section [gains], got nothing (missing section)" in err.problems
    base["gains"] = base.pop("gain")
    base["plant"] = {"physical": {"m1": 0.2, "I1": 0.003, "lc1": 0.1, "l1": 0.15, "m2": 0.3, "I2": 0.001,
                                  "fv1": 0.001, "fv_2": 0.0}}
    raises(base, "plant.physical.fv_2", r"one of the keys m1, .* of \[plant.physical\], got an unknown key "
                                        r"\(did you mean fv2\?\)")


def test_unknown_plant_set_suggests(base):
    base["plant"]["set"] = "paper_fit"
    raises(base, "plant.set", r"one of the plant sets .*, got the string 'paper_fit' \(did you mean paper-fit\?\)")


def test_plants_file_relative_to_the_config(tmp_path):
    sub = tmp_path / "rig"
    sub.mkdir()
    (sub / "identified.toml").write_text(
        '[my-rig]\ntheta = [0.4, 0.004, 0.012, 2.4, 0.008]\ndescription = "identified"\n'
        'provenance = "written by the identification helper"\n')
    config = sub / "c.toml"
    config.write_text(_in_text([('set = "paper-fit"', 'set = "my-rig"\nplants_file = "identified.toml"')]))
    c = load_config(config)
    assert c.plant.name == "my-rig" and c.plant.theta == (0.4, 0.004, 0.012, 2.4, 0.008)
    assert c.plant.provenance == "written by the identification helper"
    config.write_text(_in_text([('set = "paper-fit"', 'set = "paper-fit"\nplants_file = "identified.toml"')]))
    with pytest.raises(ConfigError, match=r"plant.set: expected one of the plant sets in identified.toml \(my-rig\)"):
        load_config(config)
    config.write_text(_in_text([('set = "paper-fit"', 'set = "my-rig"\nplants_file = "nope.toml"')]))
    with pytest.raises(ConfigError, match=r"c.toml: plant.plants_file: expected an existing plant set file "
                                          r"\(relative to the config file\), got the string 'nope.toml', which "
                                          r"is not a file \(.*rig/nope.toml\)"):
        load_config(config)
    config.write_text(_in_text([('set = "paper-fit"', 'set = "my-rig"\nplants_file = "."')]))
    with pytest.raises(ConfigError, match=r"plant.plants_file: .*got the string '.', which is a directory"):
        load_config(config)


def test_plants_file_only_with_a_set(base):
    base["plant"] = {"theta": [0.377, 0.005, 0.0119, 2.356, 0.00754], "plants_file": "x.toml"}
    raises(base, "plant.plants_file", "plant.set naming a set of that file")


def test_projection_is_off_by_default_and_needs_its_bound(base):
    c = load(base)
    assert c.rac.projection is False and c.rac.theta_hat_box is None
    assert c.nnc.projection is False and c.nnc.w_hat_bound is None
    base["rac"]["projection"] = True
    raises(base, "rac.theta_hat_box", r"the projection's bound \(rac.projection = true\), got nothing")
    base["rac"]["theta_hat_box"] = [[0.0, 1.0], [0.0, 0.1], [0.0, 0.1], [0.0, 5.0]]
    assert load(base).rac.theta_hat_box == ((0.0, 1.0), (0.0, 0.1), (0.0, 0.1), (0.0, 5.0))
    base["nnc"]["w_hat_bound"] = 5.0
    raises(base, "nnc.w_hat_bound", r"nnc.projection = true .*, got nnc.projection = false")
    base["nnc"]["projection"] = True
    assert load(base).nnc.w_hat_bound == 5.0


@pytest.mark.parametrize("box, expected", [
    ([[0.0, 1.0]] * 3, r"a list of 4 pairs \[low, high\]"),
    ([[0.0, 1.0]] * 3 + [[2.0, 1.0]], r"box 4 \(theta_hat4\) to have low < high, got box 4 \(theta_hat4\) = a list of 2"),
    ([[0.0, 1.0]] * 3 + [[0.0, 1e39]], r"box 4 \(theta_hat4\) to hold two of a number in \[-1000, 1000\]"),
    ([[0.0, 1.0]] * 3 + [5.0], r"box 4 \(theta_hat4\) to be a pair"),
])
def test_theta_hat_box_shape(base, box, expected):
    base["rac"].update(projection=True, theta_hat_box=box)
    raises(base, "rac.theta_hat_box", expected)


def test_theta_hat0_inside_the_box(base):
    base["rac"].update(projection=True, theta_hat_box=[[0.1, 1.0], [0.0, 0.1], [0.0, 0.1], [0.0, 5.0]])
    raises(base, "rac.theta_hat0", r"theta_hat1\(0\) inside its rac.theta_hat_box \[0.1, 1\], got theta_hat1\(0\) = 0")


# ---------------------------------------------------------------------------------------------
# Loading a config needs neither SymPy nor a solver
# ---------------------------------------------------------------------------------------------

def test_loading_a_config_imports_no_sympy_numpy_or_casadi():
    import subprocess
    import sys
    code = ("import sys\n"
            "from codegen import config\n"
            "c = config.load_config('configs/paper.toml')\n"
            "assert c.plant.phi[0] > 0\n"
            "config.load_config('configs/spong-2001.toml')\n"
            "config.Plant.from_phi(c.plant.phi).physical(m2=0.2, l1=0.2, lc1=0.1)\n"
            "bad = [m for m in ('sympy', 'numpy', 'casadi') if m in sys.modules]\n"
            "print(' '.join(bad)); sys.exit(1 if bad else 0)\n")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_cli_reports_huge_integers_without_a_traceback(tmp_path):
    import subprocess
    import sys
    bad = tmp_path / "huge.toml"
    bad.write_text(_in_text([("kp = 10.0", f"kp = {HUGE}")]))
    result = subprocess.run([sys.executable, "-m", "app.cli", "stability", "--config", str(bad)],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert f"{bad}: gains.kp: expected a positive gain" in result.stderr


@pytest.mark.parametrize("depth", [150, 1000])
@pytest.mark.parametrize("key", ["meta.extra", "rac.theta_hat0"])
def test_deeply_nested_arrays_are_a_config_error_not_a_recursion_error(key, depth):
    """Issue 22: 1000-deep nested arrays made tomllib raise RecursionError (a traceback); every
    depth gives a ConfigError naming the file."""
    text = (CONFIGS / "paper.toml").read_text()
    section, name = key.split(".")
    nested = "[" * depth + "0.0" + "]" * depth
    if name == "theta_hat0":
        text = re.sub(r"(?m)^theta_hat0 = .*$", f"theta_hat0 = {nested}", text)
    else:
        text = text.replace(f"[{section}]\n", f"[{section}]\n{name} = {nested}\n", 1)
    with pytest.raises(ConfigError) as info:
        load_config_text(text, source="deep.toml")
    assert str(info.value).startswith("deep.toml: ")


def test_configuration_md_documents_every_plant_key_with_units(repo):
    """Issue 22: plant.theta, plant.phi and [plant.physical] (each key and its unit) are in the doc."""
    from codegen import config_plant
    from codegen.param_ranges import CONFIG_INTERVALS
    doc = (repo / "docs" / "configuration.md").read_text()
    section = doc[doc.index("### The plant: `[plant]`"):doc.index("### Valid parameter ranges")]
    for key in ("plant.set", "plant.theta", "plant.phi", "[plant.physical]", "gravity", "plants_file"):
        assert f"`{key}`" in section, key
    for key, spec in config_plant._PHYSICAL_SPECS.items():
        assert f"`{key}`" in section, key
        assert CONFIG_INTERVALS[spec.key].unit in section, (key, spec.key)
