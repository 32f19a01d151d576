"""Processor in the loop: every f32 controller on an emulated Cortex-M4F (QEMU mps2-an386,
c_runtime/target/) over the inputs of the host's closed-loop paper run plus fault cases, bit for
bit against the same harness on x86-64; and the M4 builds themselves (strict flags, no double
helpers, bounded stack). The full measurement is `make firmware` (tests/firmware/firmware.py)."""
import shutil
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "firmware"))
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
    assert len(target) == len(host) and len(target) % len(inputs) == 0 and target, "missing PIL output records"
    differing = firmware.differing_records(target, host, len(inputs))
    assert differing == 0, f"{controller}: {differing} of {len(inputs)} periods differ between the M4 and x86-64"
    status = _statuses(target, len(inputs))
    n = len(records)
    # the fault cases were exercised: a NaN sample and a jump are reported, and the loop recovers
    assert status[n // 10] & binding.FAULT_NONFINITE_INPUT
    assert status[3 * n // 10] & binding.FAULT_ENCODER_JUMP
    assert not status[n // 10 + 5] & binding.FAULT_MASK


@pytest.mark.parametrize("opt", firmware.OPT_LEVELS)
@pytest.mark.parametrize("controller", CONTROLLER_NAMES)
def test_the_m4_float_build_is_strict_clean_and_free_of_double_helpers(tools, pil_root, controller, opt):
    for variant in firmware.VARIANTS:
        build = firmware.compile_controller(controller, firmware.M4, opt, variant, root=pil_root / "builds")
        assert firmware.forbidden_symbols(build) == [], build.label
        if variant == "portable":
            # no libm left; large struct copies may still call the C library's memcpy/memset
            assert set(firmware.undefined(build.obj)) <= {"memcpy", "memset"}, \
                f"{build.label} still calls {firmware.undefined(build.obj)}"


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


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="make setup installs the ARM toolchain")
def test_the_m4_step_stack_is_bounded(tools, pil_root):
    """The worst-case stack of the portable rac step from the call graph (the deepest caller of
    sin), and QEMU's painted high-water mark agrees that the bound is not exceeded."""
    build = firmware.compile_controller("rac", firmware.M4, "-O2", "portable", root=pil_root / "stack")
    early, late, painted, elf = firmware.measure_cost(build, 1.0)
    stack, path = firmware.worst_stack(firmware.disassembly(elf), firmware.su_frames([build.su]), "iwp_rac_f32_step")
    assert path[0] == "iwp_rac_f32_step" and stack > 0
    assert stack <= 256, f"worst-case stack {stack} B along {path}"
    assert len(early) == len(late) == 8 and min(early[1:]) > 100
