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
    for c in checks.equation_checks():
        if not c.agrees:
            assert c.corrected_agrees, c.number
