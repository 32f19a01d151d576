"""The build matrix in `make test` (issue 19, items 5 and 6): gcc 12 and clang 14 over a sample of
the standards and optimisation levels with -march=native, every unsafe float flag on both, and
arm-none-eabi-gcc -std=gnu11 on the Cortex-M4 under QEMU; every build of every controller and
precision is refused at compile time (#error), refused by _init (FAULT_BUILD_FLAGS) or
bit-identical to the reference build over the processor-in-the-loop inputs
(c_runtime/firmware/build_matrix.py; `make firmware` writes the table into results/firmware.md)."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "c_runtime" / "firmware"))
import build_matrix  # noqa: E402
import firmware  # noqa: E402


@pytest.fixture(scope="module")
def matrix(c_build, tmp_path_factory):
    try:
        firmware.check_tools()
    except firmware.FirmwareError as error:
        pytest.fail(str(error))
    outcomes, n_records = build_matrix.run_matrix(tmp_path_factory.mktemp("matrix"))
    return {(o.build.compiler, o.build.target, o.build.flags): o for o in outcomes}, n_records


def _verdict(matrix, compiler, flags, target="x86-64"):
    return matrix[0][(compiler, target, tuple(flags))]


def test_every_build_is_refused_or_bit_identical(matrix):
    outcomes = list(matrix[0].values())
    assert len(outcomes) == len(build_matrix.builds())
    bad = [f"{o.build.label} ({o.build.target}): {o.verdict} {o.message[:300]}" for o in outcomes[1:] if not o.ok]
    assert not bad, "\n".join(bad)
    # the matrix covers what the issue names: both compilers, every standard and level, the M4
    flags = [o.build.flags for o in outcomes]
    for option in ("-std=c99", "-std=gnu99", "-std=gnu11", "-std=gnu17", "-O0", "-O2", "-O3", "-Os",
                   "-march=native"):
        for compiler in ("gcc", "clang"):
            assert any(option in o.build.flags and o.build.compiler == compiler for o in outcomes), (option, compiler)
    assert any(o.build.target == "cortex-m4" and o.verdict.startswith("bit-identical") for o in outcomes)
    assert flags[0] == build_matrix.REFERENCE_FLAGS


def test_the_issues_unsafe_builds_are_refused_or_harmless(matrix):
    base = ("-std=gnu11", "-O2", "-march=native")
    # gcc defines __ASSOCIATIVE_MATH__ (and its parts' macros): the headers refuse them
    for flag in ("-funsafe-math-optimizations", "-fassociative-math -fno-signed-zeros -fno-trapping-math",
                 "-freciprocal-math", "-fno-signed-zeros"):
        assert _verdict(matrix, "gcc", base + tuple(flag.split())).refused_at_compile, flag
    # gcc's contraction in GNU modes: the file's pragma holds (inlined code included), bit-identical
    for flags in (("-std=gnu11", "-O2", "-march=native", "-ffp-contract=fast"), ("-std=gnu17", "-O2", "-march=native")):
        assert _verdict(matrix, "gcc", flags).verdict == "bit-identical", flags
    assert _verdict(matrix, firmware.CC, ("-std=gnu11", "-O2"), "cortex-m4").verdict == "bit-identical"
    # clang defines nothing for these: its pragmas make them harmless, and where they cannot
    # (-ffp-contract=fast overrides the pragma) _init's probe refuses the build
    for flag in ("-funsafe-math-optimizations", "-freciprocal-math", "-fno-honor-nans", "-fno-honor-infinities"):
        assert _verdict(matrix, "clang", base + (flag,)).verdict.startswith("bit-identical"), flag
    assert _verdict(matrix, "clang", base + ("-ffp-contract=fast",)).verdict == "refused (_init: FAULT_BUILD_FLAGS)"


def test_the_report_section_lists_every_build(matrix):
    outcomes = list(matrix[0].values())
    text = build_matrix.report_section(outcomes, matrix[1])
    assert text.startswith("## Build matrix")
    assert text.count("\n| ") == len(outcomes) + 1  # a row per build and the header
    assert "every one refused or bit-identical" in text
