"""The Frama-C Eva proofs of c_runtime/prove/ (issue 20): the f32 reachable mode of every
controller of generated/ (0 alarms, tau finite, |tau| <= saturation, tau = 0 on a fault), run in
parallel at the lowest precision that proves them; the result cache's key; and the driver
generator on its own (what it asserts comes from the spec). `make prove` runs all 8 builds in
both modes at prove.EVA_PRECISION and writes results/proof.md."""
import copy
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "c_runtime" / "prove"))

import wp_contract  # noqa: E402
import driver  # noqa: E402
import prove  # noqa: E402

CONTROLLERS = prove.kit_controllers()
needs_frama_c = pytest.mark.skipif(shutil.which(prove.FRAMA_C) is None,
                                   reason="frama-c not installed (make setup installs frama-c-base)")


# make prove's level of the reachable mode: the lowest -eva-precision at which every build still
# has 0 alarms and every non-relational property proven (measured on Frama-C 25)
TEST_LEVEL = prove.EVA_PRECISION["reachable"]


@pytest.fixture(scope="module")
def f32_reachable(tmp_path_factory):
    """The four f32 reachable analyses, two at a time (the slowest first), run once for the module."""
    if shutil.which(prove.FRAMA_C) is None:
        pytest.skip("frama-c not installed (make setup installs frama-c-base)")
    build = tmp_path_factory.mktemp("prove")
    builds = [(c, "f32", "reachable") for c in CONTROLLERS]
    results = prove.analyse_all(builds, jobs=2, build=build, level=TEST_LEVEL)
    return build, dict(zip(CONTROLLERS, results))


@needs_frama_c
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_f32_reachable_states_are_proven(controller, f32_reachable):
    result = f32_reachable[1][controller]
    assert not result.reused and result.level == TEST_LEVEL
    assert result.alarms == []
    for name in ("tau_finite", "tau_bounded", "fault_tau_zero"):
        valid, total, unknown = result.properties[name]
        assert total > 0 and valid == total, (name, unknown)
    # the parameters and what _init derives from them are constants Eva holds exactly
    valid, total, unknown = result.properties["fault_unchanged"]
    assert not any(u.startswith("s.params.") for u in unknown), unknown
    assert result.proven


@needs_frama_c
def test_an_unchanged_build_is_not_analysed_again(f32_reachable, tmp_path):
    build, results = f32_reachable
    again = prove.analyse("pid", "f32", "reachable", build=build, level=TEST_LEVEL, reuse=True)
    assert again.reused and again.alarms == results["pid"].alarms
    assert again.properties == results["pid"].properties
    # the key is the content: Frama-C's version, the options, the driver, the source and header
    generated = tmp_path / "pid"
    shutil.copytree(REPO / "generated" / "pid", generated)
    stem = generated / "iwp_pid_f32"
    options = prove.eva_options("iwp_pid_f32", TEST_LEVEL)
    key = prove.inputs_digest("25.0", options, "driver", stem)
    assert key == prove.inputs_digest("25.0", list(options), "driver", stem)
    assert key != prove.inputs_digest("26.0", options, "driver", stem)
    assert key != prove.inputs_digest("25.0", prove.eva_options("iwp_pid_f32", TEST_LEVEL + 1), "driver", stem)
    assert key != prove.inputs_digest("25.0", options, "driver ", stem)
    # a comment's words are not what Frama-C reads; a line it adds moves every alarm's line
    source = stem.with_suffix(".c")
    text = source.read_text()
    source.write_text(text.replace("/* ", "/* reworded: ", 1))
    assert key == prove.inputs_digest("25.0", options, "driver", stem)
    source.write_text(text.replace("/* ", "/*\n ", 1))
    assert key != prove.inputs_digest("25.0", options, "driver", stem)
    source.write_text(text)
    header = stem.with_suffix(".h")
    header.write_text(header.read_text().replace("#define", "#define  ", 1))
    assert key != prove.inputs_digest("25.0", options, "driver", stem)


def _spec(controller="rac", precision="f32"):
    spec, _ = driver.load_spec(REPO / "generated", controller, precision)
    return spec


def test_driver_asserts_every_state_field_but_the_moving_ones():
    spec = _spec()
    names = {lvalue for _, lvalue in driver.unchanged_assertions(spec)}
    assert "consecutive_faults" not in names
    assert {"q_prev[0]", "q_prev[1]", "adaptive[3]", "tick_prev", "params.gamma[3]", "params.saturation"} <= names
    # every params-typed state field (the parameters in use and issue 19's staged slot) counts each
    # parameter element once
    elements = sum(f["count"] for f in spec["state"] if f["ctype"] != "params" and f["name"] != "consecutive_faults")
    params_fields = sum(1 for f in spec["state"] if f["ctype"] == "params")
    assert params_fields == 2 and "staged.saturation" in names
    assert len(names) == elements + params_fields * sum(f["count"] for f in spec["params"])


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


def test_contract_states_every_unchanged_element_and_the_bound():
    spec = _spec()
    text = wp_contract.render(spec)
    mask = f"(\\result & {spec['macro_prefix']}_FAULT_MASK)"
    for name, lvalue in driver.unchanged_assertions(spec):
        assert f"ensures {name}: {mask} != 0 ==> s->{lvalue} == \\old(s->{lvalue});" in text
    assert "consecutive_faults" not in text
    assert f"ensures tau_bounded: {mask} == 0 ==>" in text and "<= s->params.saturation;" in text
    assert "\\separated(s, out)" in text
    inlined = wp_contract.static_functions(REPO / "generated" / "rac" / "iwp_rac_f32.c", "iwp_rac_f32")
    assert {"iwp_rac_f32_fault", "iwp_rac_f32_count_step", "iwp_rac_f32_wrap_position"} <= set(inlined)
    assert "iwp_rac_f32_step_counts" not in inlined and "iwp_rac_f32_init" not in inlined
