"""The fuzz targets of c_runtime/fuzz/ (clang libFuzzer + ASan + UBSan), one per controller and
precision: the regression corpus of issue 12 replayed on every build, a few seconds of fuzzing
per build (IWP_FUZZ_TEST_SECONDS, default 3), and a planted bug the fuzzer must find; the same
corpus and short runs on the kit of configs/projection.toml (the projection on: its box checked
after every step), and a planted unclipped estimate the box check must find."""
import json
import math
import os
import re
import shutil
import subprocess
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
            if not case.applies(contract):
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


# The short campaigns run on the f32 builds (a sample: the f64 builds replay the whole corpus above, and
# `make fuzz` runs every build's campaign for 600 s).
SHORT_RUN_TARGETS = [t for t in TARGETS if t.endswith("_f32")]


@pytest.mark.parametrize("prefix", SHORT_RUN_TARGETS)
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


@pytest.mark.parametrize("prefix", TARGETS)
def test_the_counts_case_reaches_step_counts_faults(executables, prefix):
    """The corpus's _step_counts case is what it says: 9 steps, 3 of them faults (tick unchanged,
    two counter jumps; the tick that went back re-primes), the rest, a wrap through 2^31 included,
    committed."""
    assert "#define FZ_HAS_STEP_COUNTS 1" in contract_module.target_header(_contract(prefix))
    path = {p.name: p for _, p in driver.regression_inputs(_contract(prefix))}["counts_tick_and_jump_faults"]
    stats = _stats(executables[prefix], path)
    assert (stats["steps"], stats["faulted"]) == (9, 3), stats


def test_contract_reads_the_status_bits_and_layout_from_the_header_and_checks_them_against_the_spec(tmp_path):
    generated = tmp_path / "generated"
    shutil.copytree(REPO / "generated" / "pid", generated / "pid")
    contract = contract_module.load(generated, "pid", "f32")
    assert ("FAULT_TICK", 256) in contract.bits and contract.source.endswith("iwp_pid_f32.spec.json")
    assert [f.name for f in contract.params][:2] == ["period", "saturation"]
    assert ("adaptive", 1) in [(f.name, f.count) for f in contract.state]
    assert contract.moves == {"consecutive_faults": "plus1_on_fault"}
    header = generated / "pid" / "iwp_pid_f32.h"
    text = header.read_text()
    header.write_text(text.replace("#define IWP_PID_F32_FAULT_MASK",
                                   "#define IWP_PID_F32_STATUS_EXTRA 16384u /* test */\n#define IWP_PID_F32_FAULT_MASK"))
    with pytest.raises(contract_module.ContractError, match="differ from the header"):
        contract_module.load(generated, "pid", "f32")


def test_contract_needs_a_spec_of_a_known_version(tmp_path):
    """No fallback to a contract typed here: without its spec, or with a spec_version this
    checkout does not read, the contract is refused, naming the file (and the versions)."""
    generated = tmp_path / "generated"
    shutil.copytree(REPO / "generated" / "pid", generated / "pid")
    spec_path = generated / "pid" / "iwp_pid_f64.spec.json"
    spec = json.loads(spec_path.read_text())
    spec["spec_version"] = 99
    spec_path.write_text(json.dumps(spec))
    with pytest.raises(contract_module.ContractError, match=rf"{re.escape(str(spec_path))}: spec_version 99, "
                                                              r"this iwp-codegen reads spec_version 3"):
        contract_module.load(generated, "pid", "f64")
    spec_path.unlink()
    with pytest.raises(contract_module.ContractError, match=rf"{re.escape(str(spec_path))} is missing"):
        contract_module.load(generated, "pid", "f64")


def test_contract_reads_the_spec_fault_contract_and_defined_array_sizes():
    """The generated spec's fault_contract.moves, and array sizes written as #defined names and
    their products (NUM_NN_INPUTS * NUM_NEURONS), agree with the spec's own counts."""
    for controller, precision in driver.targets():
        contract = contract_module.load(driver.GENERATED, controller, precision)
        spec = json.loads(contract.header.with_suffix(".spec.json").read_text())
        assert {f.name: f.count for f in contract.params} == {p["name"]: p["count"] for p in spec["params"]}
        assert {f.name: f.count for f in contract.state} == {p["name"]: p["count"] for p in spec["state"]}
        assert contract.moves == {m["field"]: "plus1_on_fault" for m in spec["fault_contract"]["moves"]}
        glue = contract_module.target_header(contract)
        if not contract.step_takes_params:  # the steps use the params init copied into the state
            assert "FZ(step)(s, q1, q2, t, out)" in glue
        assert ("#define FZ_HAS_SET_PARAMS 1" in glue) == contract.has_set_params


# ---------------------------------------------------------------------------------------------
# The kit of configs/projection.toml (conftest.projection_kit): rac and nnc clip their estimates
# to a box and report STATUS_PROJECTED; the target checks the box after every step.
# ---------------------------------------------------------------------------------------------

ALL_TARGETS = driver.targets(REPO / "generated")  # the paper kit's: the projection kit has the same builds
PROJECTED = [(c, p) for c, p in ALL_TARGETS if c in ("rac", "nnc")]


@pytest.fixture(scope="module")
def projection_targets(projection_kit, tmp_path_factory):
    """(kit, build folder, {prefix: executable}) of the projection kit's 8 targets."""
    build = tmp_path_factory.mktemp("fuzz-projection")
    assert driver.targets(projection_kit) == ALL_TARGETS
    return projection_kit, build, {f"iwp_{c}_{p}": driver.build_target(c, p, generated=projection_kit, build=build)
                                   for c, p in ALL_TARGETS}


@pytest.mark.parametrize("controller, precision", ALL_TARGETS, ids=[f"iwp_{c}_{p}" for c, p in ALL_TARGETS])
def test_projection_kit_regression_corpus(projection_targets, controller, precision):
    """Every case that applies to the build (the projection cases need its box fields) and the raw
    reproducers: a strict xfail case must still fail, every other input pass."""
    kit, build, exes = projection_targets
    contract = contract_module.load(kit, controller, precision)
    results = []
    for case, path in driver.regression_inputs(contract, build):
        code, err = driver.replay(exes[contract.prefix], path)
        expected = case.expected_failure(contract.prefix) if case else ""
        if (code != 0) != bool(expected):
            results.append(f"{path.name}: rc {code}{' (expected to fail: ' + expected + ')' if expected else ''}\n"
                           f"{err[-1500:]}")
    assert not results, f"{contract.prefix}:\n" + "\n".join(results)
    if controller in ("rac", "nnc"):
        assert f"projection_{controller}_box_narrowed" in {p.name for _, p in driver.regression_inputs(contract, build)}


# (pid and model_based of this kit differ from generated/'s only in their default params: the
# short runs are for the builds with the projection)
@pytest.mark.parametrize("controller, precision", PROJECTED, ids=[f"iwp_{c}_{p}" for c, p in PROJECTED])
def test_projection_kit_short_fuzz_run(projection_targets, controller, precision, tmp_path):
    kit, build, exes = projection_targets
    contract = contract_module.load(kit, controller, precision)
    code, err = driver.fuzz(exes[contract.prefix], contract, SECONDS, build=build, tolerate=tuple(driver.known_open()),
                            extra=(f"-seed={1 + PROJECTED.index((controller, precision))}",),
                            corpus=tmp_path / "corpus")
    assert code == 0, f"{contract.prefix}:\n{err[-4000:]}"
    assert "Done" in err and "stat::number_of_executed_units" in err


def _stats(exe, path):
    result = subprocess.run([str(exe), str(path)], capture_output=True, text=True, env=dict(os.environ, IWP_FUZZ_STATS="1"))
    assert result.returncode == 0, result.stderr[-3000:]
    match = re.search(r"steps (\d+), faulted (\d+), saturated (\d+), projected (\d+); set_params accepted (\d+), "
                      r"refused (\d+)", result.stderr)
    assert match, result.stderr[-2000:]
    return dict(zip(("steps", "faulted", "saturated", "projected", "accepted", "refused"), map(int, match.groups())))


@pytest.mark.parametrize("controller, precision", PROJECTED, ids=[f"iwp_{c}_{p}" for c, p in PROJECTED])
def test_the_projection_cases_drive_the_estimates_onto_the_box(projection_targets, controller, precision):
    """Not a vacuous check: the corpus's projection case makes the clip act, and its _set_params
    (the narrowed box) is accepted; the case does not apply to the default kit (no box fields)."""
    kit, build, exes = projection_targets
    contract = contract_module.load(kit, controller, precision)
    assert contract.projection is not None
    name = f"projection_{controller}_box_narrowed"
    path = {p.name: p for _, p in driver.regression_inputs(contract, build)}[name]
    stats = _stats(exes[contract.prefix], path)
    assert stats["steps"] == 2048 and stats["faulted"] == 0 and stats["projected"] > 100, stats
    assert (stats["accepted"], stats["refused"]) == (1, 0), stats
    assert name not in {p.name for _, p in driver.regression_inputs(_contract(contract.prefix))}


def test_the_box_check_finds_an_unclipped_estimate(projection_kit, tmp_path):
    """The clip removed (the bit still reported): the projection case must fail on the box (the
    NNC's, whose lower end is the negated scalar w_hat_bound; test_the_contract_reads_the_
    projection_box checks the RAC's indexed ends in the glue)."""
    controller = "nnc"
    source = (projection_kit / controller / f"iwp_{controller}_f32.c").read_text()
    unclipped, n = re.subn(r"next\[i\] = \(?value > high\)? \? high : low;", "next[i] = value;", source)
    assert n >= 1, "the clip of the projection is not in the generated source"
    mutated = tmp_path / f"iwp_{controller}_f32.c"
    mutated.write_text(unclipped)
    exe = driver.build_target(controller, "f32", generated=projection_kit, build=tmp_path / "build", source=mutated)
    contract = contract_module.load(projection_kit, controller, "f32")
    path = {p.name: p for _, p in driver.regression_inputs(contract, tmp_path / "build")}[
        f"projection_{controller}_box_narrowed"]
    code, err = driver.replay(exe, path)
    assert code != 0 and "lies outside its projection box" in err, err[-2000:]


def test_the_contract_reads_the_projection_box(projection_kit, tmp_path):
    for controller, precision in ALL_TARGETS:
        on = contract_module.load(projection_kit, controller, precision)
        off = contract_module.load(driver.GENERATED, controller, precision)
        assert off.projection is None
        assert "#define FZ_HAS_PROJECTION 0" in contract_module.target_header(off)
        if controller == "pid" or controller == "model_based":
            assert on.projection is None
            continue
        glue = contract_module.target_header(on)
        assert "#define FZ_HAS_PROJECTION 1" in glue
        assert ("STATUS_PROJECTED", 128) in on.bits and not on.fault_mask & 128
    rac = contract_module.load(projection_kit, "rac", "f64")
    assert (rac.projection.lower, rac.projection.upper) == (("theta_hat_min", True, False), ("theta_hat_max", True, False))
    assert "#define FZ_BOX_LOW(p, i) ((p)->theta_hat_min[i])" in contract_module.target_header(rac)
    nnc = contract_module.load(projection_kit, "nnc", "f32")
    assert (nnc.projection.lower, nnc.projection.upper) == (("w_hat_bound", False, True), ("w_hat_bound", False, False))
    assert "#define FZ_BOX_LOW(p, i) (-(p)->w_hat_bound)" in contract_module.target_header(nnc)
    # a spec whose box names no params field is refused, not skipped
    kit = tmp_path / "kit"
    shutil.copytree(projection_kit / "rac", kit / "rac")
    spec_path = kit / "rac" / "iwp_rac_f64.spec.json"
    spec = json.loads(spec_path.read_text())
    spec["adaptive"]["projection"]["upper"]["param"] = "theta_hat_top"
    spec_path.write_text(json.dumps(spec))
    with pytest.raises(contract_module.ContractError, match=r"adaptive.projection.upper .*no such params field"):
        contract_module.load(kit, "rac", "f64")
    spec["adaptive"]["projection"] = None
    spec_path.write_text(json.dumps(spec))
    with pytest.raises(contract_module.ContractError, match=r"STATUS_PROJECTED is declared"):
        contract_module.load(kit, "rac", "f64")


def test_fuzz_py_names_a_folder_that_is_no_kit(tmp_path):
    result = subprocess.run([sys.executable, str(FUZZ / "fuzz.py"), "replay", "--generated", str(tmp_path)],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip() == f"fuzz.py: {tmp_path}: not a generated kit (no manifest.json): run iwp generate " \
                                    f"--out {tmp_path}"


@pytest.mark.parametrize("config, kit", [("projection", "build/generated-projection"),
                                         ("configs/fast-small.toml", "build/generated-fast-small")])
def test_make_fuzz_generates_another_config_into_build_first(config, kit):
    result = subprocess.run(["make", "-n", "fuzz", f"FUZZ_CONFIG={config}", "FUZZ_SECONDS=7", "FUZZ_TARGETS=rac"],
                            cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    toml = config if config.endswith(".toml") else f"configs/{config}.toml"
    generate = next(i for i, line in enumerate(lines) if "app.cli generate" in line)
    assert f"--config {toml} --out {kit}" in lines[generate]
    assert f"c_runtime/fuzz/fuzz.py run --generated {kit} --seconds 7 rac" in lines[generate + 1]
    assert "make generate" not in result.stdout and " -C generated" not in result.stdout  # generated/ untouched


# --- The Furuta pendulum's kit (generated-furuta/): its C prefix, channels and controllers ----------------
# One build, the new law's shape ((22) divided by b(q); its pid is the IWP pid's template): the regression
# corpus, the counts case's faults and a short run (the whole kit: fuzz.py replay --generated generated-furuta).
FURUTA = REPO / "generated-furuta"


def test_the_furuta_model_based_target_keeps_the_contract(tmp_path):
    contract = contract_module.load(FURUTA, "model_based", "f32")
    assert contract.prefix == "furuta_model_based_f32" and contract.channels == ("pendulum", "arm")
    assert "(p)->max_arm_speed" in contract_module.target_header(contract)
    exe = driver.build_target("model_based", "f32", generated=FURUTA, build=tmp_path)
    inputs = driver.regression_inputs(contract, tmp_path)
    assert len(inputs) >= 10 and not any(case.name.endswith("max_wheel_speed_1e-9") for case, _ in inputs)
    for case, path in inputs:
        code, err = driver.replay(exe, path)
        assert code == 0 or (case and case.expected_failure(contract.prefix)), f"{path.name}:\n{err[-3000:]}"
    # the case's wrap through 2^31 steps the pendulum by 40 counts in one period: 0.123 rad of the QUBE's
    # 2048-count encoder, beyond max_pendulum_speed T + one count (0.103 rad), so a 4th fault (the IWP's
    # 4000-count encoder: 0.063 rad, valid)
    spec = json.loads((FURUTA / "model_based" / "furuta_model_based_f32.spec.json").read_text())
    value = {p["name"]: p["default"][0] for p in spec["params"]}
    scale = 2 * math.pi / value["pendulum_counts_per_rev"]
    assert 40 * scale > value["max_pendulum_speed"] * value["period"] + scale
    counts = {p.name: p for _, p in inputs}["counts_tick_and_jump_faults"]
    assert (lambda s: (s["steps"], s["faulted"]))(_stats(exe, counts)) == (9, 4)
    code, err = driver.fuzz(exe, contract, SECONDS, build=tmp_path, tolerate=tuple(driver.known_open()),
                            extra=("-seed=1",), corpus=tmp_path / "corpus")
    assert code == 0 and "stat::number_of_executed_units" in err, err[-4000:]
