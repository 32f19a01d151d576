"""MISRA C:2012 as far as cppcheck checks it: the generated controllers and the portable math
have no finding beyond the documented deviations (codegen/misra_deviations.toml) other than the
pending template fixes listed there, exactly (a fix made without updating the list fails too)."""
import collections
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "firmware"))
import misra  # noqa: E402


@pytest.fixture(scope="module")
def left(tmp_path_factory):
    try:
        return misra.findings(tmp_path_factory.mktemp("misra"))
    except misra.MisraError as error:
        pytest.fail(str(error))


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    return misra.findings(tmp_path_factory.mktemp("misra_raw"), suppress=False)


def test_findings_beyond_the_deviations_are_exactly_the_pending_template_fixes(left):
    expected = misra.expected_pending()
    actual = {name: counts for name, counts in left.items() if counts}
    assert actual == expected


def test_the_portable_math_has_no_finding_beyond_the_deviations(left):
    for name in ("portable_math_f32.h", "portable_math_f64.h", "portable_math_f32_use.c", "portable_math_f64_use.c"):
        assert left[name] == collections.Counter(), name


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
