"""The kit's board example (board/: an STM32F4 application of the f32 RAC, issue 22) builds for the
Cortex-M4F with the kit's CMake and toolchain file, -Werror on, with nothing undefined, its vector
table in place, and the footprint results/firmware.md reports (c_runtime/firmware/board.py)."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "c_runtime" / "firmware"))
import board  # noqa: E402

pytestmark = pytest.mark.skipif(bool(board.tools_missing()), reason="cmake and arm-none-eabi-gcc are required "
                                                                      "(make setup installs them)")


@pytest.fixture(scope="module")
def elves(repo, tmp_path_factory):
    root = tmp_path_factory.mktemp("board")
    return {opt: board.build(repo / "generated", root / opt.lstrip("-"), opt) for opt in board.OPT_LEVELS}


def test_the_board_example_links_for_the_m4_with_its_vector_table(elves):
    elf = elves["-O2"]
    assert board.undefined(elf) == []
    assert board.vector(elf, 0) == 0x20000000 + 128 * 1024                          # the stack top
    assert board.vector(elf, 1) == board.symbol(elf, "Reset_Handler") | 1          # Thumb
    assert board.vector(elf, 16 + 54) == board.symbol(elf, "TIM6_DAC_IRQHandler") | 1
    assert board.vector(elf, 16 + 53) == board.symbol(elf, "Default_Handler") | 1
    assert board.symbol(elf, "iwp_rac_f32_step_counts") and board.symbol(elf, "main")


def test_gc_sections_dropped_what_the_application_does_not_call(elves):
    out = board.subprocess.run(["arm-none-eabi-nm", str(elves["-O2"])], capture_output=True, text=True).stdout
    assert " iwp_rac_f32_step_counts" in out
    assert " iwp_rac_f32_step_full" not in out and " iwp_rac_f32_set_adaptive" not in out  # unused: gone


def test_results_firmware_md_reports_this_footprint(repo, elves):
    text = (repo / "results" / "firmware.md").read_text()
    assert board.HEADING in text, "run make firmware (or python c_runtime/firmware/board.py --out results/firmware.md)"
    section = text[text.index(board.HEADING):]
    for opt, elf in elves.items():
        f = board.footprint(elf)
        s = f["sections"]
        row = (f"| {opt} | {f['flash']} | {f['ram']} | {s['.isr_vector']} | {s['.text']} | {s['.data']} | "
               f"{s['.bss']} | {s['.stack']} |")
        assert row in section, f"{row} not in results/firmware.md: regenerate it"
