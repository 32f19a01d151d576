"""The derivation report written by make generate."""
import re

import pytest

from derive import checks, errata


@pytest.fixture(scope="module")
def report_text(repo):
    return (repo / "generated" / "derivation_report.md").read_text()


def test_every_checked_equation_is_in_the_report(report_text):
    for c in checks.equation_checks():
        assert f"| {c.number} | `{c.name}` |" in report_text
        assert f"### {c.number} " in report_text


def test_every_erratum_is_in_the_report_with_its_test(report_text):
    for e in errata.errata():
        row = re.search(rf"^\| {e.number} \| .*\| `{re.escape(e.test)}` \|$", report_text, re.M)
        assert row, f"erratum {e.number} missing from the report"
        assert "| yes |" in row.group(0)


def test_report_summary_counts_match_the_registry(report_text):
    cs = checks.equation_checks()
    assert f"{len(cs)} equations checked: {sum(c.agrees for c in cs)} agree" in report_text
    assert "**NO**" not in report_text


def test_report_says_corrected_forms_agree_for_each_disagreement(report_text):
    """Each equation printed wrongly has a table row and a section saying its corrected form
    (NOTES.md) agrees with the derivation."""
    disagreeing = [c for c in checks.equation_checks() if not c.agrees]
    assert disagreeing
    sections = re.split(r"^### ", report_text, flags=re.M)
    for c in disagreeing:
        assert c.corrected_agrees, c.number
        row = re.search(rf"^\| {re.escape(c.number)} \| `{c.name}` \|.*$", report_text, re.M)
        assert row and row.group(0).startswith(f"| {c.number} |") and row.group(0).endswith("| **no** | "
                                                                                            f"{c.erratum} | yes |")
        (section,) = [s for s in sections if s.startswith(f"{c.number} ")]
        assert "Corrected (NOTES.md), which agrees with the derivation: yes" in section, c.number
        assert "Verdict: differs as printed." in section, c.number
