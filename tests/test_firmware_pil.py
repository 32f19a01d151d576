"""Processor in the loop: every f32 controller on an emulated Cortex-M4F (QEMU mps2-an386,
c_runtime/target/) over the inputs of the host's closed-loop paper run plus fault cases, bit for
bit against the same harness on x86-64; and the M4 builds themselves (strict flags, no double
helpers, bounded stack). The full measurement is `make firmware` (c_runtime/firmware/firmware.py)."""
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "c_runtime" / "firmware"))
import firmware  # noqa: E402

from codegen.controllers import CONTROLLER_NAMES  # noqa: E402
from simulation import binding  # noqa: E402


@pytest.fixture(scope="module")
def tools():
    try:
        firmware.check_tools()
    except firmware.FirmwareError as error:
        pytest.fail(str(error))


@pytest.fixture(scope="module")
def pil_root(tmp_path_factory):
    return tmp_path_factory.mktemp("pil")


def _statuses(data, n):
    size = len(data) // n
    return np.array([struct.unpack_from("<I", data, i * size)[0] for i in range(n)], dtype=np.uint32)


def test_the_recorded_inputs_replay_the_host_closed_loop(c_build):
    """The recording is what the controller saw: replaying it through the host library gives the
    run's tau bit for bit."""
    records, log = firmware.record_inputs("rac", steps=2000)
    ctl = binding.load("f32").controller("rac")
    tau = np.array([ctl.step(float(a), float(b), float(c))[0] for a, b, c in records])
    assert np.array_equal(tau, log["tau"])


@pytest.mark.parametrize("controller", CONTROLLER_NAMES)
def test_every_output_bit_on_the_cortex_m4_equals_the_host(tools, c_build, pil_root, controller):
    records, _ = firmware.record_inputs(controller)
    inputs = firmware.fault_cases(records)
    target, host = firmware.run_pil(controller, inputs, variant="portable", root=pil_root)
    _assert_bit_identical_through_the_faults(controller, records, inputs, target, host)


# The Furuta pendulum's controller of a new shape (pid's C is the IWP pid's template): its (22) divides by b(q)
FURUTA_PIL = ("model_based",)


@pytest.mark.parametrize("controller", FURUTA_PIL)
def test_every_output_bit_of_the_furuta_pendulum_on_the_cortex_m4_equals_the_host(tools, furuta_build, pil_root,
                                                                                   controller):
    """The same harness, fault cases and assertions over the Furuta kit's closed loop (the plant's simulator,
    configs/furuta.toml with its encoders): its controller with its C prefix on the M4 and on x86-64."""
    kit, sim = furuta_build
    records, log = firmware.record_plant_inputs(sim, controller, kit / "config.toml")
    assert not np.any(log["status"] & binding.FAULT_MASK), "the recorded closed loop itself faulted"
    inputs = firmware.fault_cases(records, kit)
    target, host = firmware.run_pil(controller, inputs, variant="portable", root=pil_root, kit_folder=kit,
                                    c_prefix="furuta_")
    _assert_bit_identical_through_the_faults(f"furuta {controller}", records, inputs, target, host)


def _assert_bit_identical_through_the_faults(controller, records, inputs, target, host):
    assert len(target) == len(host) and len(target) % len(inputs) == 0 and target, "missing PIL output records"
    differing = firmware.differing_records(target, host, len(inputs))
    assert differing == 0, f"{controller}: {differing} of {len(inputs)} periods differ between the M4 and x86-64"
    status = _statuses(target, len(inputs))
    n = len(records)
    # the fault cases were exercised: a NaN sample and a jump are reported, and the loop recovers
    assert status[n // 10] & binding.FAULT_NONFINITE_INPUT
    assert status[3 * n // 10] & binding.FAULT_ENCODER_JUMP
    assert not status[n // 10 + 5] & binding.FAULT_MASK
    # _step_counts: a count jump and a repeated tick are refused, wraps and missed ticks are not
    counts = (n - 1) + n // 10
    assert inputs["mode"][counts] == 1 and inputs["mode"][counts - 1] == 0
    assert status[counts + n // 7] == binding.FAULT_ENCODER_JUMP
    assert status[counts + n // 3] == binding.FAULT_TICK
    c32 = status[counts:counts + n - 5]
    assert np.count_nonzero(c32 & binding.FAULT_MASK) == 2, "only the jump and the repeated tick fault"
    sixteen = int(np.flatnonzero(inputs["mode"] == 2)[0])
    c16 = status[sixteen + 1:]
    assert status[sixteen] == 0 and np.count_nonzero(c16 & binding.FAULT_MASK) == 1
    assert c16[n // 8] == binding.FAULT_ENCODER_JUMP


@pytest.mark.parametrize("opt", firmware.OPT_LEVELS)
@pytest.mark.parametrize("controller", CONTROLLER_NAMES)
def test_the_m4_float_build_is_strict_clean_and_free_of_double_helpers(tools, pil_root, controller, opt):
    for variant in firmware.VARIANTS:
        build = firmware.compile_controller(controller, firmware.M4, opt, variant, root=pil_root / "builds")
        assert firmware.forbidden_symbols(build) == [], build.label
        called = set(firmware.undefined(build.obj))
        if variant == "portable":
            # no libm left; large struct copies may still call the C library's memcpy/memset
            assert called <= {"memcpy", "memset"}, f"{build.label} still calls {called}"
        else:
            assert {"sinf", "cosf"} <= called, f"{build.label} does not call newlib's math: {called}"


def test_the_libm_variant_is_a_kit_generated_with_math_libm(tools):
    assert firmware.kit("portable") == firmware.GENERATED
    folder = firmware.kit("libm")
    assert (folder / "manifest.json").is_file() and folder != firmware.GENERATED
    assert 'math = "libm"' in (folder / "config.toml").read_text()
    with pytest.raises(firmware.FirmwareError, match="unknown variant 'fast'"):
        firmware.kit("fast")


def test_the_math_override_keeps_the_rest_of_the_config():
    base = '[meta]\nname = "x"\n'
    assert firmware.with_math(base, "libm") == base + '\n[codegen]\nmath = "libm"\n'
    assert firmware.with_math('[codegen]\nmath = "portable"\n', "libm") == '[codegen]\nmath = "libm"\n'
    assert firmware.with_math('[codegen] # c\n[nnc]\n', "libm") == '[codegen] # c\nmath = "libm"\n[nnc]\n'


def test_the_stack_bound_follows_the_call_graph_and_refuses_recursion():
    functions = {"a": {"frame": 16, "calls": {"b", "c"}, "indirect": False},
                 "b": {"frame": 8, "calls": set(), "indirect": False},
                 "c": {"frame": 4, "calls": {"d"}, "indirect": False},
                 "d": {"frame": 24, "calls": set(), "indirect": False}}
    assert firmware.worst_stack(functions, {"b": 40}, "a") == (56, ("a", "b"))
    assert firmware.worst_stack(functions, {}, "a") == (44, ("a", "c", "d"))
    functions["d"]["calls"] = {"a"}
    with pytest.raises(firmware.FirmwareError, match="recursion through a"):
        firmware.worst_stack(functions, {}, "a")


def test_the_call_counter_splits_the_trace_at_the_returns():
    # entry 0x100; the caller's range 0x200-0x20f; two calls of 3 and 2 instructions
    pcs = [0x200, 0x100, 0x104, 0x300, 0x204, 0x100, 0x102, 0x208]
    assert firmware.instructions_per_call(pcs, 0x100, (0x200, 0x10)) == [3, 2]


def test_the_m4_cost_harness_counts_both_apis_without_faults(tools, pil_root):
    """bench_main.c on QEMU: _step_counts at tick 0 and after one day, and _step, each call counted
    (the harness refuses a faulted period); the stack bounds of both entry points follow the call
    graph. The figures and their goals are `make firmware`'s and `make bench`'s, not asserted here."""
    row = firmware.measure("rac", firmware.M4, "-O2", "portable", root=pil_root / "cost")
    cost = row["cost"]
    assert [len(c) for c in (cost.counts_tick0, cost.counts_day, cost.step_t0, cost.step_late)] == [8] * 4
    assert min(cost.counts_tick0[1:] + cost.counts_day + cost.step_t0[1:] + cost.step_late) > 100
    for name, (stack, path) in row["stacks"].items():
        assert path[0] == f"iwp_rac_f32_{name}" and stack > 0


def test_the_bench_section_skips_in_one_line_without_the_arm_tools(monkeypatch, capsys):
    monkeypatch.setattr(firmware.shutil, "which", lambda tool: None)
    firmware.bench_table()
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and "skipped, missing Debian packages" in lines[0] and "make setup" in lines[0]


def test_every_period_of_the_closed_loop_is_counted_as_the_trace_counts(tools, c_build, pil_root):
    """The goals' figures: count_plugin.c counts every call of the closed loop (>= 10^4 periods with
    faults and wraps), and it counts bench_main.c's calls exactly as the per-instruction trace does
    (measure_cost checks it; a differing count is refused)."""
    build = firmware.compile_controller("pid", firmware.M4, "-O2", "portable", root=pil_root / "loop")
    cost, elf = firmware.measure_cost(build)
    loop = firmware.measure_loop(build)
    inputs = firmware.loop_inputs("pid")
    assert len(loop.counts) == np.count_nonzero(inputs["mode"] == 1) >= 10**4
    assert len(loop.steps) == np.count_nonzero(inputs["mode"] == 0)
    assert loop.faulted_counts >= 3 and loop.faulted_steps >= 3
    assert min(loop.counts) > 0 and firmware.loop_summary(loop)["max"] == max(loop.counts)
    with pytest.raises(firmware.FirmwareError, match="count_plugin.c counted"):
        firmware.check_plugin_against_trace(build, elf, cost.counts_tick0 + cost.counts_day[:1], cost.step_t0)


def test_the_worst_call_profile_accounts_for_every_instruction(tools, c_build):
    """worst_call_profile attributes the worst closed-loop call's instructions to functions; it
    refuses a profile whose sum is not the call's count, so the sum is the loop's max."""
    total, rows = firmware.worst_call_profile("pid", root=firmware.BUILD / "profile-test")
    assert total == sum(n for _, n in rows) and dict(rows)["step_counts"] > 0
    build = firmware.compile_controller("pid", firmware.M4, "-O2", "portable", root=firmware.BUILD / "profile-test")
    assert total == max(firmware.measure_loop(build).counts)
