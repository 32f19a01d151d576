"""The fuzz targets of c_runtime/fuzz/ (clang libFuzzer + ASan + UBSan), one per controller and
precision: the regression corpus of issue 12 replayed on every build, a few seconds of fuzzing
per build (IWP_FUZZ_TEST_SECONDS, default 3), and a planted bug the fuzzer must find."""
import json
import os
import re
import shutil
import sys

import pytest

from conftest import REPO

FUZZ = REPO / "c_runtime" / "fuzz"
sys.path.insert(0, str(FUZZ))
import contract as contract_module  # noqa: E402
import fuzz as driver  # noqa: E402
import regression  # noqa: E402

SECONDS = int(os.environ.get("IWP_FUZZ_TEST_SECONDS", "3"))
TARGETS = [f"iwp_{c}_{p}" for c, p in driver.targets()]


@pytest.fixture(scope="module")
def executables():
    return {f"iwp_{c}_{p}": driver.build_target(c, p) for c, p in driver.targets()}


def _contract(prefix):
    controller, precision = prefix[len("iwp_"):].rsplit("_", 1)
    return contract_module.load(driver.GENERATED, controller, precision)


def _regression_params():
    params = []
    for prefix in TARGETS:
        contract = _contract(prefix)
        for case in regression.CASES:
            if contract.controller not in case.controllers:
                continue
            reason = case.expected_failure(prefix)
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            params.append(pytest.param(prefix, case.name, marks=marks, id=f"{prefix}-{case.name}"))
        raw = FUZZ / "corpus" / prefix
        for path in sorted(raw.iterdir()) if raw.is_dir() else ():
            params.append(pytest.param(prefix, path.name, id=f"{prefix}-raw-{path.name}"))
    return params


@pytest.mark.parametrize("prefix, name", _regression_params())
def test_regression_corpus(executables, prefix, name):
    inputs = {path.name: path for _, path in driver.regression_inputs(_contract(prefix))}
    code, err = driver.replay(executables[prefix], inputs[name])
    assert code == 0, f"{prefix} {name}:\n{err[-3000:]}"


def test_every_reproducer_of_the_issue_is_in_the_corpus():
    issues = {case.issue for case in regression.CASES}
    assert {"C1", "C2", "C3", "C4"} <= issues
    assert sum(case.issue == "C1" for case in regression.CASES) >= 2


def test_every_known_open_class_has_a_strict_xfail_reproducer():
    """A tolerated class without a strict xfail reproducer would hide a regression for good."""
    open_classes = set(driver.known_open())
    xfailed = {case.issue for case in regression.CASES if case.xfail}
    assert open_classes <= xfailed


@pytest.mark.parametrize("prefix", TARGETS)
def test_short_fuzz_run(executables, prefix, tmp_path):
    contract = _contract(prefix)
    code, err = driver.fuzz(executables[prefix], contract, SECONDS, tolerate=tuple(driver.known_open()),
                            extra=(f"-seed={1 + TARGETS.index(prefix)}",), corpus=tmp_path / "corpus")
    assert code == 0, f"{prefix}:\n{err[-4000:]}"
    assert "Done" in err and "stat::number_of_executed_units" in err


def test_the_fuzzer_finds_a_planted_bug(tmp_path):
    """Without the output clamp the law's value reaches the DAC: the fuzzer must say so."""
    source = (REPO / "generated" / "rac" / "iwp_rac_f64.c").read_text()
    clamp = "out->tau = p->saturation;"
    assert clamp in source
    mutated = tmp_path / "iwp_rac_f64.c"
    mutated.write_text(source.replace(clamp, "out->tau = out->tau_unsaturated;"))
    exe = driver.build_target("rac", "f64", build=tmp_path / "build", source=mutated)
    code, err = driver.fuzz(exe, _contract("iwp_rac_f64"), 60, build=tmp_path / "build",
                            tolerate=tuple(driver.known_open()), extra=("-seed=1",))
    assert code != 0
    # the first input to reach it may be a plain run ([contract]) or one that edited a parameter
    # first ([C4]): which comes first depends on libFuzzer's timing, not on the bug
    assert re.search(r"contract violation \[(contract|C4)\]", err) and "exceeds the saturation" in err


def test_contract_reads_the_status_bits_and_layout_from_the_header(tmp_path):
    generated = tmp_path / "generated"
    shutil.copytree(REPO / "generated" / "pid", generated / "pid")
    for spec in (generated / "pid").glob("*.spec.json"):
        spec.unlink()  # the header alone
    header = generated / "pid" / "iwp_pid_f32.h"
    text = header.read_text()
    header.write_text(text.replace("#define IWP_PID_F32_FAULT_MASK",
                                   "#define IWP_PID_F32_STATUS_PROJECTED 1024u /* test */\n#define IWP_PID_F32_FAULT_MASK"))
    contract = contract_module.load(generated, "pid", "f32")
    declared = 0
    for _, value in contract.bits:
        declared |= value
    assert ("STATUS_PROJECTED", 1024) in contract.bits and declared & 1024
    assert f"#define FZ_DECLARED_BITS {declared}u" in contract_module.target_header(contract)
    assert [f.name for f in contract.params][:2] == ["period", "saturation"]
    assert ("adaptive", 1) in [(f.name, f.count) for f in contract.state]
    assert contract.moves == {"consecutive_faults": "plus1_on_measurement_fault"}


def test_contract_takes_moves_and_angle_from_the_spec_and_checks_its_bits(tmp_path):
    generated = tmp_path / "generated"
    shutil.copytree(REPO / "generated" / "pid", generated / "pid")
    base = contract_module.load(generated, "pid", "f64")
    spec = generated / "pid" / "iwp_pid_f64.spec.json"
    bits = [{"name": f"IWP_PID_F64_{n}", "value": v} for n, v in base.bits]
    spec.write_text(json.dumps({"status_bits": bits, "fault_moves": {}, "max_abs_angle": 1000.0}))
    contract = contract_module.load(generated, "pid", "f64")
    assert contract.moves == {} and contract.max_abs_angle == 1000.0
    spec.write_text(json.dumps({"status_bits": bits[:-1]}))
    with pytest.raises(contract_module.ContractError, match="differ from the header"):
        contract_module.load(generated, "pid", "f64")


def test_contract_reads_the_spec_fault_contract_and_defined_array_sizes():
    """The generated spec's fault_contract.moves, and array sizes written as #defined names and
    their products (NUM_NN_INPUTS * NUM_NEURONS), agree with the spec's own counts."""
    for controller, precision in driver.targets():
        contract = contract_module.load(driver.GENERATED, controller, precision)
        spec_path = contract.header.with_suffix(".spec.json")
        if not spec_path.exists():
            pytest.skip("generated/ has no specs")
        spec = json.loads(spec_path.read_text())
        assert {f.name: f.count for f in contract.params} == {p["name"]: p["count"] for p in spec["params"]}
        assert {f.name: f.count for f in contract.state} == {p["name"]: p["count"] for p in spec["state"]}
        assert contract.moves == {m["field"]: "plus1_on_fault" for m in spec["fault_contract"]["moves"]}
        glue = contract_module.target_header(contract)
        if not contract.step_takes_params:  # the steps use the params init copied into the state
            assert "FZ(step)(s, q1, q2, t, out)" in glue
        assert ("#define FZ_HAS_SET_PARAMS 1" in glue) == contract.has_set_params
