"""Golden files: regenerating into a temporary folder reproduces the committed generated/."""
from codegen import generate


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_regeneration_matches_committed_generated_folder(repo, tmp_path):
    generate.generate(repo / "configs/paper.toml", tmp_path)
    fresh, committed = _tree(tmp_path), _tree(repo / "generated")
    assert sorted(fresh) == sorted(committed), "generated/ holds other files than make generate writes"
    stale = [name for name in fresh if fresh[name] != committed[name]]
    assert not stale, f"stale generated files {stale}: derive/ or codegen/ changed; run make generate and commit"


def test_generation_is_deterministic(repo, tmp_path):
    generate.generate(repo / "configs/paper.toml", tmp_path / "a")
    generate.generate(repo / "configs/paper.toml", tmp_path / "b")
    assert _tree(tmp_path / "a") == _tree(tmp_path / "b")
