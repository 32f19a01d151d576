"""The build matrix in `make test` (issue 19, items 5 and 6): a sample of it (c_runtime/firmware/
build_matrix.py sample_builds: every build the headers refuse at compile time, and of the builds
that compile, the reference, each standard and level once, gcc's contraction in a GNU mode and
with -ffp-contract=fast, clang's pragmas against -funsafe-math-optimizations and -fno-honor-nans,
the build _init refuses and arm-none-eabi-gcc -std=gnu11 on the Cortex-M4 under QEMU); every
build of every controller and precision is refused at compile time (#error), refused by _init
(FAULT_BUILD_FLAGS) or bit-identical to the reference build over the processor-in-the-loop
inputs. The whole matrix (gcc and clang over the standards x levels with -march=native and every
unsafe flag on both) is `make build-matrix`, and `make firmware` writes it into
results/firmware.md, whose table the last test holds to the matrix's list of builds."""
import re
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
    outcomes, n_records = build_matrix.run_matrix(tmp_path_factory.mktemp("matrix"),
                                                  selection=build_matrix.sample_builds())
    return {(o.build.compiler, o.build.target, o.build.flags): o for o in outcomes}, n_records


def _verdict(matrix, compiler, flags, target="x86-64"):
    return matrix[0][(compiler, target, tuple(flags))]


def test_every_build_is_refused_or_bit_identical(matrix):
    outcomes = list(matrix[0].values())
    assert len(outcomes) == len(build_matrix.sample_builds())
    bad = [f"{o.build.label} ({o.build.target}): {o.verdict} {o.message[:300]}" for o in outcomes[1:] if not o.ok]
    assert not bad, "\n".join(bad)
    # the sample runs every standard and level once, the whole matrix each on both compilers
    for option in ("-std=c99", "-std=gnu99", "-std=gnu11", "-std=gnu17", "-O0", "-O2", "-O3", "-Os",
                   "-march=native"):
        assert any(option in o.build.flags and o.verdict.startswith("bit-identical") for o in outcomes), option
        for compiler in ("gcc", "clang"):
            assert any(option in b.flags and b.compiler == compiler for b in build_matrix.builds()), (option, compiler)
    assert any(o.build.target == "cortex-m4" and o.verdict.startswith("bit-identical") for o in outcomes)
    assert outcomes[0].build.flags == build_matrix.REFERENCE_FLAGS


def test_the_issues_unsafe_builds_are_refused_or_harmless(matrix):
    base = ("-std=gnu11", "-O2", "-march=native")
    # gcc defines __ASSOCIATIVE_MATH__ (and its parts' macros): the headers refuse them
    for flag in ("-funsafe-math-optimizations", "-fassociative-math -fno-signed-zeros -fno-trapping-math",
                 "-freciprocal-math", "-fno-signed-zeros"):
        assert _verdict(matrix, "gcc", base + tuple(flag.split())).refused_at_compile, flag
    for compiler, flags in build_matrix.REFUSED_AT_COMPILE.items():
        for flag in flags:
            assert _verdict(matrix, compiler, base + tuple(flag.split())).refused_at_compile, (compiler, flag)
    # gcc's contraction in GNU modes: the file's pragma holds (inlined code included), bit-identical
    for flags in (("-std=gnu11", "-O2", "-march=native", "-ffp-contract=fast"), ("-std=gnu17", "-O2", "-march=native")):
        assert _verdict(matrix, "gcc", flags).verdict == "bit-identical", flags
    assert _verdict(matrix, firmware.CC, ("-std=gnu11", "-O2"), "cortex-m4").verdict == "bit-identical"
    # clang defines nothing for these: its pragmas make them harmless, and where they cannot
    # (-ffp-contract=fast overrides the pragma) _init's probe refuses the build
    for flag in ("-funsafe-math-optimizations", "-fno-honor-nans"):
        assert _verdict(matrix, "clang", base + (flag,)).verdict.startswith("bit-identical"), flag
    assert _verdict(matrix, "clang", base + ("-ffp-contract=fast",)).verdict == "refused (_init: FAULT_BUILD_FLAGS)"


def test_the_report_section_lists_every_build(matrix):
    outcomes = list(matrix[0].values())
    text = build_matrix.report_section(outcomes, matrix[1])
    assert text.startswith("## Build matrix")
    assert text.count("\n| ") == len(outcomes) + 1  # a row per build and the header
    assert "every one refused or bit-identical" in text


def test_results_firmware_md_holds_the_whole_matrix_every_build_refused_or_bit_identical(repo):
    """make firmware's table (the whole matrix, not run here): a row per build of builds(), each
    refused or bit-identical, the compile-time refusals as REFUSED_AT_COMPILE lists them."""
    text = (repo / "results/firmware.md").read_text().split("## Build matrix", 1)[1]
    rows = {(c, t, f): v for c, t, f, v in re.findall(r"^\| (\S+) \| (\S+) \| `([^`]*)` \| ([^|]*) \|", text, re.M)}
    expected = build_matrix.builds()
    assert len(rows) == len(expected)
    for b in expected[1:]:
        verdict = rows[(b.compiler, b.target, " ".join(b.flags))].strip()
        assert verdict.startswith(("refused", "bit-identical")), (b.label, verdict)
        refused = any(b.flags == ("-std=gnu11", "-O2", *build_matrix.NATIVE, *flag.split())
                      for flag in build_matrix.REFUSED_AT_COMPILE.get(b.compiler, ()))
        assert (verdict == "refused (#error)") == refused, (b.label, verdict)
    assert f"{len(expected) - 1} builds besides the reference: every one refused or bit-identical." in text
