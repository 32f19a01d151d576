"""Two contexts on one state (issue 19, item 8): a writer context changing the parameters while the
timer interrupt steps, interleaved deterministically. c_runtime/host/contexts.c single-steps the
writer with the x86-64 trap flag and runs one period (_take_params, then _step_counts) after every
one of its instructions, so every instruction boundary of the writer (between every field and
byte it writes) gets a period, synchronised on the traps, not on a timer. The staged slot
(_stage_params / _take_params) and _set_params in a critical section: every period runs on the
whole old or the whole new set, the period after the writer returns on the new one, a set
_check_params refuses is not staged and the old one kept. Without the critical section
(_set_params unmasked) the same harness sees periods on a mix: the check can fail."""
import platform
import subprocess

import pytest

from codegen.controllers import CONTROLLER_NAMES
from simulation import binding

pytestmark = pytest.mark.skipif(platform.machine() != "x86_64", reason="the harness single-steps with x86-64's trap flag")


def build(repo, controller, precision, folder):
    spec = binding.load(precision).spec(controller)
    exe = folder / f"contexts_{controller}_{precision}"
    subprocess.run(["gcc", "-D_GNU_SOURCE", "-std=gnu11", "-O2", "-Wall", "-Wextra", "-Werror",
                    f"-I{repo}/generated/{controller}", f"-I{repo}/c_runtime/target", f"-DIWP_CONTROLLER={controller}",
                    f"-DIWP_PRECISION_TAG={precision}", f"-DIWP_FAULT_MASK={spec['fault_mask']}u", "-include",
                    f"iwp_{controller}_{precision}.h", str(repo / "c_runtime/host/contexts.c"),
                    str(repo / f"generated/{controller}/{spec['prefix']}.c"), "-o", str(exe)], check=True)
    return exe


def run(exe, mode, rounds=4):
    out = subprocess.run([str(exe), mode, str(rounds)], capture_output=True, text=True, check=True, timeout=300).stdout
    return {k: int(v) for k, v in (line.split() for line in out.splitlines())}


@pytest.mark.parametrize("precision", ["f32", "f64"])
@pytest.mark.parametrize("controller", CONTROLLER_NAMES)
def test_a_writer_preempted_at_every_instruction_never_shows_a_period_a_mix(repo, c_build, tmp_path, controller,
                                                                            precision):
    exe = build(repo, controller, precision, tmp_path)
    slot = run(exe, "slot")
    # the periods that preempted _stage_params while the slot was odd: every instruction of the copy
    assert slot["inside"] > 50, slot
    assert slot["torn"] == 0 and slot["faults"] == 0, slot
    assert slot["stale"] == 0, slot  # the period after the writer returned took the whole new set
    assert slot["refused"] == 1 and slot["kept"] == 1, slot  # a refused set is not staged: the old one runs
    critical = run(exe, "critical")
    assert critical["torn"] == 0 and critical["faults"] == 0 and critical["stale"] == 0, critical
    unmasked = run(exe, "unmasked")
    assert unmasked["inside"] > 50 and unmasked["torn"] > 0, unmasked  # what the two patterns prevent
