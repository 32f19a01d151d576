"""MISRA C:2012 as far as cppcheck checks it: the generated controllers and the portable math
have no finding beyond the documented deviations (codegen/misra_deviations.toml)."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "c_runtime" / "firmware"))
import misra  # noqa: E402
from codegen.controllers import CONTROLLER_NAMES  # noqa: E402


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One cppcheck run over the kit's units, deviations included (filtered below)."""
    try:
        return misra.raw_findings(tmp_path_factory.mktemp("misra"))
    except misra.MisraError as error:
        pytest.fail(str(error))


@pytest.fixture(scope="module")
def left(run):
    return misra.counts(*run, misra.deviations())


@pytest.fixture(scope="module")
def raw(run):
    return misra.counts(*run)


def test_no_finding_beyond_the_deviations(left):
    assert {name: dict(counts) for name, counts in left.items() if counts} == {}


def test_every_generated_controller_and_the_portable_math_are_checked(left):
    for controller in CONTROLLER_NAMES:
        for precision in misra.PRECISIONS:
            assert f"iwp_{controller}_{precision}.c" in left
    for name in ("portable_math_f32.h", "portable_math_f64.h", "portable_math_f32_use.c", "portable_math_f64_use.c"):
        assert name in left


def test_every_deviation_states_rule_place_and_reason_and_is_used(raw):
    data = misra.deviations()
    seen = {rule for counts in raw.values() for rule in counts}
    for entry in data["deviation"]:
        assert len(entry["why"]) > 40, entry
        assert entry["rule"] in seen, f"deviation {entry['rule']} suppresses nothing: remove it"


def test_a_malformed_deviations_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "dev.toml"
    bad.write_text('[[deviation]]\nrule = "15.5"\nwhere = "*"\n')
    with pytest.raises(misra.MisraError, match=r"\[\[deviation\]\] #1 \(15.5\) lacks why"):
        misra.deviations(bad)


def test_a_section_other_than_deviation_is_a_clear_error(tmp_path):
    bad = tmp_path / "dev.toml"
    bad.write_text('[[pending]]\nrule = "10.3"\nfix = "later"\n')
    with pytest.raises(misra.MisraError, match=r"unknown section pending: expected only \[\[deviation\]\]"):
        misra.deviations(bad)


def test_a_deviation_matches_as_cppcheck_suppressions_do():
    data = {"deviation": [{"rule": "15.5", "where": "*iwp_*.c", "why": "x"}]}
    assert misra.deviated("/k/pid/iwp_pid_f32.c", "15.5", data)
    assert not misra.deviated("/k/pid/iwp_pid_f32.h", "15.5", data)
    assert not misra.deviated("/k/pid/iwp_pid_f32.c", "15.4", data)
