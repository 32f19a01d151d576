"""docs/paper_notes.md, the repository's copy of the team's notes on the paper: what the tests
need of them (errata, plant parameter sets) is read from here, so a checkout stands on its own;
the shared original (shared/paper/NOTES.md above the checkout), when present, is compared with it."""
import re
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COPY = REPO / "docs" / "paper_notes.md"


def _body(text):
    """The notes without the copy's leading HTML comment."""
    return re.sub(r"\A<!--.*?-->\n", "", text, flags=re.S)


def _plant_sets(text):
    """{name: theta} from the notes' "Plant parameters" section (lines '- name ...: theta = (...)')."""
    section = text.split("## Plant parameters", 1)[1].split("\n## ", 1)[0]
    found = {}
    for name, values in re.findall(r"^- ([\w-]+)\b[^\n]*?(?:\n[^\n-][^\n]*)*?theta = \(([^)]*)\)", section, re.M):
        found[name] = tuple(float(v) for v in values.split(","))
    return found


def test_the_copy_holds_errata_and_plant_sets():
    text = COPY.read_text(encoding="utf-8")
    assert re.search(r"^## Errata", text, re.M) and re.search(r"^8\. ", text, re.M)
    assert set(_plant_sets(text)) == {"paper-fit", "heavy-wheel", "spong-2001"}


def test_plants_toml_matches_the_notes_parameter_sets():
    plants = tomllib.loads((REPO / "configs" / "plants.toml").read_text())
    for name, theta in _plant_sets(COPY.read_text(encoding="utf-8")).items():
        assert tuple(plants[name]["theta"]) == theta, name


def test_no_file_names_a_path_of_a_development_machine():
    tracked = [p for p in REPO.rglob("*") if p.is_file() and p.suffix in {".py", ".toml", ".j2", ".c", ".h", ".cpp",
                                                                         ".hpp", ".json", ".md"}
               and not any(part in {".venv", "build", ".cache", ".git"} for part in p.relative_to(REPO).parts)]
    # the character classes keep this pattern from matching its own source, so no file is exempt
    machine_path = re.compile(r"/wor[k]/|/hom[e]/\w")
    offenders = [str(p.relative_to(REPO)) for p in tracked if machine_path.search(p.read_text(errors="replace"))]
    assert offenders == []


def _shared_notes():
    for folder in (REPO, *REPO.parents):
        candidate = folder / "shared" / "paper" / "NOTES.md"
        if candidate.is_file():
            return candidate
    return None


def test_the_copy_equals_the_shared_notes_when_present():
    shared = _shared_notes()
    if shared is None:
        pytest.skip("no shared/paper/NOTES.md above this checkout: the in-repository copy stands alone")
    assert _body(COPY.read_text(encoding="utf-8")) == shared.read_text(encoding="utf-8"), \
        f"docs/paper_notes.md differs from {shared}: copy the new notes in"
