"""The kit's board example (board/: an STM32F4 application of the f32 RAC) built for the
Cortex-M4F with the kit's own CMake and toolchain file, and its footprint read from the linker map:
flash = the vector table, code, constants and the initial values of .data; RAM = .data, .bss and the
stack the linker script reserves. `make firmware` writes the table into results/firmware.md
(firmware.py calls board_section); tests/test_board.py builds it in `make test`.

    python c_runtime/firmware/board.py [--kit generated] [--out results/firmware.md]   # the section alone
"""
import argparse
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TOOLCHAIN = "cmake/arm-none-eabi-cortex-m4f.cmake"
ELF = "iwp_board_stm32f4.elf"
OPT_LEVELS = ("-O2", "-Os")  # as the controller tables of results/firmware.md (CMake's Release flags replaced)
FLASH_SECTIONS = (".isr_vector", ".text", ".ARM.exidx")
RAM_SECTIONS = (".data", ".bss", ".stack")
# The map's output-section lines: name, address, size (a long name puts the numbers on the next line).
_SECTION = re.compile(r"^(\.[\w.]+)\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)", re.M)


class BoardError(RuntimeError):
    pass


def tools_missing():
    return [t for t in ("cmake", "arm-none-eabi-gcc") if shutil.which(t) is None]


def build(kit, folder, opt="-O2", werror=True):
    """Configure and build the kit for the M4 into folder (cmake, the kit's toolchain file, a
    Release build at opt); the ELF."""
    kit, folder = Path(kit), Path(folder)
    configure = ["cmake", "-S", str(kit), "-B", str(folder), f"-DCMAKE_TOOLCHAIN_FILE={kit / TOOLCHAIN}",
                 "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_C_FLAGS_RELEASE={opt}",
                 f"-DIWP_WARNINGS_AS_ERRORS={'ON' if werror else 'OFF'}"]
    for command in (configure, ["cmake", "--build", str(folder), "-j2", "--target", "iwp_board_stm32f4"]):
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise BoardError(f"{' '.join(command)}:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return folder / ELF


def map_sections(map_path):
    """{output section: (address, size)} of a GNU ld map file."""
    text = Path(map_path).read_text()
    memory_map = text[text.index("Linker script and memory map"):]
    return {m.group(1): (int(m.group(2), 16), int(m.group(3), 16)) for m in _SECTION.finditer(memory_map)}


def footprint(elf):
    """flash and RAM bytes of the linked application, from its map (ELF.map), and the sections."""
    sections = map_sections(Path(f"{elf}.map"))
    size = {name: sections.get(name, (0, 0))[1] for name in (*FLASH_SECTIONS, *RAM_SECTIONS)}
    return dict(flash=sum(size[n] for n in FLASH_SECTIONS) + size[".data"],
                ram=sum(size[n] for n in RAM_SECTIONS), sections=size)


def vector(elf, index):
    """The index-th word of the vector table at the start of flash (the ELF's .isr_vector)."""
    dump = subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", "--only-section=.isr_vector", str(elf),
                           "/dev/stdout"], capture_output=True, check=True).stdout
    return struct.unpack_from("<I", dump, 4 * index)[0]


def symbol(elf, name):
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    raise BoardError(f"{elf}: no symbol {name}")


def undefined(elf):
    out = subprocess.run(["arm-none-eabi-nm", "-u", str(elf)], capture_output=True, text=True, check=True).stdout
    return [line.split()[-1] for line in out.splitlines() if line.strip()]


def board_section(kit=REPO / "generated", root=REPO / "build" / "board"):
    """The Markdown section of results/firmware.md: the board example's footprint at -O2 and -Os."""
    rows = []
    for opt in OPT_LEVELS:
        folder = Path(root) / opt.lstrip("-")
        shutil.rmtree(folder, ignore_errors=True)  # a fresh configure: the cache names its source folder
        elf = build(kit, folder, opt)
        f = footprint(elf)
        s = f["sections"]
        rows.append(f"| {opt} | {f['flash']} | {f['ram']} | {s['.isr_vector']} | {s['.text']} | "
                    f"{s['.data']} | {s['.bss']} | {s['.stack']} |")
    flags = _flags(Path(root) / OPT_LEVELS[0].lstrip("-"))
    return "\n".join([
        HEADING, "",
        "The kit's board/ (iwp_board_stm32f4.c: the f32 RAC through _step_counts from two 16-bit timers in encoder "
        "mode, a timer interrupt at T and a 12-bit DAC, with its reset, vector table and linker script; "
        "board/stm32f4_regs.h is the only register header, no vendor code), built by the kit's CMake with its "
        "toolchain file (cmake/arm-none-eabi-cortex-m4f.cmake: " + flags + ", `-ffunction-sections "
        "-fdata-sections`, linked `-Wl,--gc-sections` with newlib-nano). Bytes from the linker map: flash = "
        "vectors + code and constants + .data's initial values, RAM = .data + .bss + the 4 KiB stack the "
        "linker script reserves (c_runtime/firmware/board.py).", "",
        "| build | flash B | RAM B | vectors | .text (code, constants) | .data | .bss | stack |",
        "|---|---|---|---|---|---|---|---|", *rows, ""])


HEADING = "## The board example: a whole STM32F4 application"


def with_board_section(text, section=None):
    """text (results/firmware.md) with the board section replaced, or appended when absent."""
    section = section if section is not None else board_section()
    start = text.find(HEADING)
    if start < 0:
        return text.rstrip("\n") + "\n\n" + section
    end = text.find("\n## ", start + len(HEADING))
    return text[:start] + section + ("" if end < 0 else text[end + 1:])


def _flags(folder):
    """The toolchain file's target flags, as CMake recorded them."""
    cache = (Path(folder) / "CMakeCache.txt").read_text()
    init = re.search(r"^CMAKE_C_FLAGS:\w+=(.*)$", cache, re.M).group(1).strip()
    return f"`{init.split(' -ffunction')[0]}`"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kit", default=str(REPO / "generated"))
    parser.add_argument("--out", help="replace (or add) the section in this report, e.g. results/firmware.md")
    args = parser.parse_args(argv)
    missing = tools_missing()
    if missing:
        print(f"board: {', '.join(missing)} not installed (make setup installs them)", file=sys.stderr)
        return 2
    section = board_section(args.kit)
    print(section)
    if args.out:
        out = Path(args.out)
        out.write_text(with_board_section(out.read_text(encoding="utf-8"), section), encoding="utf-8")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
