"""The Frama-C Eva proofs of c_runtime/prove/ (issue 20): the f32 reachable mode of every
controller of generated/ (0 alarms, tau finite, |tau| <= saturation, tau = 0 on a fault), and the
driver generator on its own (what it asserts comes from the spec). `make prove` runs all 8 builds
in both modes and writes results/proof.md."""
import copy
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "c_runtime" / "prove"))

import driver  # noqa: E402
import prove  # noqa: E402

CONTROLLERS = prove.kit_controllers()
needs_frama_c = pytest.mark.skipif(shutil.which(prove.FRAMA_C) is None,
                                   reason="frama-c not installed (make setup installs frama-c-base)")


@needs_frama_c
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_f32_reachable_states_are_proven(controller, tmp_path):
    result = prove.analyse(controller, "f32", "reachable", build=tmp_path)
    assert result.alarms == []
    for name in ("tau_finite", "tau_bounded", "fault_tau_zero"):
        valid, total, unknown = result.properties[name]
        assert total > 0 and valid == total, (name, unknown)
    # the parameters and what _init derives from them are constants Eva holds exactly
    valid, total, unknown = result.properties["fault_unchanged"]
    assert not any(u.startswith("s.params.") for u in unknown), unknown
    assert result.proven


def _spec(controller="rac", precision="f32"):
    spec, _ = driver.load_spec(REPO / "generated", controller, precision)
    return spec


def test_driver_asserts_every_state_field_but_the_moving_ones():
    spec = _spec()
    names = {lvalue for _, lvalue in driver.unchanged_assertions(spec)}
    assert "consecutive_faults" not in names
    assert {"q_prev[0]", "q_prev[1]", "adaptive[3]", "tick_prev", "params.gamma[3]", "params.saturation"} <= names
    elements = sum(f["count"] for f in spec["state"] if f["ctype"] != "params" and f["name"] != "consecutive_faults")
    assert len(names) == elements + sum(f["count"] for f in spec["params"])


def test_driver_follows_the_spec_it_reads():
    spec = copy.deepcopy(_spec())
    spec["fault_contract"]["moves"].append({"field": "tick_prev"})
    names = {lvalue for _, lvalue in driver.unchanged_assertions(spec)}
    assert "tick_prev" not in names and "q_prev[0]" in names
    text = driver.render(spec, "arbitrary")
    assert "iwp_rac_f32_set_params(&s, &p)" in text and "Frama_C_make_unknown" in text
    assert "iwp_rac_f32_default_params" not in text
    assert f"(status & {spec['macro_prefix']}_FAULT_MASK)" in text


def test_driver_refuses_a_moving_field_that_is_no_state_field():
    spec = copy.deepcopy(_spec())
    spec["fault_contract"]["moves"].append({"field": "no_such_field"})
    with pytest.raises(driver.DriverError, match="no_such_field"):
        driver.unchanged_assertions(spec)
    with pytest.raises(driver.DriverError, match="mode 'fast'"):
        driver.render(_spec(), "fast")
