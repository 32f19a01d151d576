"""Golden files: regenerating into a temporary folder reproduces the committed generated/ (and the
Furuta pendulum's generated-furuta/). This is also the determinism check: the committed files were
written by another process (another hash seed, another cache state), so a generator whose output
depends on either fails here; two generations in one process could not show that.

On a difference the test prints a unified diff of what moved. `make golden` (or
`pytest tests/test_golden.py --update-golden`) rewrites generated/ from the current sources.
"""
import difflib

import pytest

from codegen import generate

DIFF_LINES = 200  # at most this many diff lines per failure


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def unified_diff(committed, fresh):
    """The unified diff from the committed tree to the fresh one (file sets and contents)."""
    lines = []
    for name in sorted(set(committed) | set(fresh)):
        old, new = committed.get(name), fresh.get(name)
        if old == new:
            continue
        old_text = old.decode(errors="replace").splitlines(keepends=True) if old is not None else []
        new_text = new.decode(errors="replace").splitlines(keepends=True) if new is not None else []
        lines += difflib.unified_diff(old_text, new_text, f"generated/{name}" if old is not None else "/dev/null",
                                      f"fresh/{name}" if new is not None else "/dev/null", n=2)
    return "".join(lines)


# Each committed kit and its config: generated/ is the paper's; the Furuta pendulum's kit is a sibling
# (a kit is self-contained, so generated/ stays exactly the paper's and holds no second one).
GOLDEN = (("configs/paper.toml", "generated"), ("configs/furuta.toml", "generated-furuta"))


@pytest.mark.parametrize("config, folder", GOLDEN, ids=[folder for _, folder in GOLDEN])
def test_regeneration_matches_committed_generated_folder(repo, tmp_path, request, config, folder):
    generate.generate(repo / config, tmp_path)
    fresh, committed = _tree(tmp_path), _tree(repo / folder)
    if request.config.getoption("--update-golden"):  # rewrite what changed, drop what went
        for name in set(committed) - set(fresh):
            (repo / folder / name).unlink()
        generate.generate(repo / config, repo / folder)
        return
    diff = unified_diff(committed, fresh)
    shown = "".join(diff.splitlines(keepends=True)[:DIFF_LINES])
    assert not diff, (f"{folder}/ is stale: derive/ or codegen/ changed; run `make golden` (or make generate) "
                      f"and commit. What moved:\n{shown}")


def test_the_diff_shows_what_moved():
    diff = unified_diff({"a.c": b"int x;\nint y;\n", "gone.h": b"x\n"}, {"a.c": b"int x;\nint z;\n", "new.h": b"y\n"})
    assert "-int y;\n+int z;\n" in diff and "--- generated/gone.h\n+++ /dev/null" in diff
    assert "--- /dev/null\n+++ fresh/new.h" in diff
    assert unified_diff({"a": b"1"}, {"a": b"1"}) == ""

