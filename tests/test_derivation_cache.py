"""derive/cache.py: the disk cache of the slow derivations and its invalidation."""
import pickle

import pytest
import sympy as sp

from derive import cache

CALLS = []


def _slow_square(n):
    """Stands in for a slow derivation; records every real computation."""
    CALLS.append(n)
    x = sp.Symbol("x")
    return sp.expand((x + n) ** 2)


def _files(folder):
    return sorted(p for p in folder.rglob("*") if p.is_file())


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("IWP_CACHE_DIR", str(tmp_path / "iwp-cache"))
    CALLS.clear()
    return tmp_path / "iwp-cache" / "derive"


def test_cache_dir_follows_the_environment(cache_dir):
    assert cache.cache_dir() == cache_dir


def test_default_cache_dir_is_the_users(tmp_path, monkeypatch):
    """XDG_CACHE_HOME, else ~/.cache; never inside the package (a pip install may be read-only)."""
    monkeypatch.delenv("IWP_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "iwp-codegen" / "derive"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.cache_dir() == tmp_path / "home" / ".cache" / "iwp-codegen" / "derive"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/path")  # the XDG spec: ignore a relative path
    assert cache.cache_dir() == tmp_path / "home" / ".cache" / "iwp-codegen" / "derive"


def test_computed_once_then_loaded_from_disk(cache_dir):
    first = cache.cached(_slow_square)
    value = first(3)
    assert CALLS == [3]
    assert first(3) == value and CALLS == [3]  # memory
    files = _files(cache_dir)
    assert len(files) == 1 and files[0].suffix == ".pkl" and files[0].name.startswith("_slow_square-")
    assert pickle.loads(files[0].read_bytes()) == value

    second = cache.cached(_slow_square)  # a new wrapper has an empty memory: must read the disk
    assert second(3) == value
    assert CALLS == [3]

    assert second(4) != value  # other arguments, other key
    assert CALLS == [3, 4]
    assert len(_files(cache_dir)) == 2


def test_changed_source_changes_the_key_and_recomputes(cache_dir, monkeypatch):
    cache.cached(_slow_square)(5)
    assert CALLS == [5]
    (before,) = _files(cache_dir)

    real = cache.source_fingerprint()
    monkeypatch.setattr(cache, "source_fingerprint", lambda: "edited-" + real)
    value = cache.cached(_slow_square)(5)
    assert CALLS == [5, 5]
    after = set(_files(cache_dir)) - {before}
    assert len(after) == 1 and after.pop().name != before.name
    assert value == sp.expand((sp.Symbol("x") + 5) ** 2)


def test_fingerprint_covers_the_derive_sources(tmp_path, monkeypatch):
    """Copy derive/ elsewhere, edit one file (at the top or in derive/plants/): the fingerprint changes."""
    copy = tmp_path / "derive"
    for path in cache.PACKAGE_DIR.rglob("*.py"):
        target = copy / path.relative_to(cache.PACKAGE_DIR)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(path.read_bytes())
    fingerprint = cache.source_fingerprint.__wrapped__
    monkeypatch.setattr(cache, "PACKAGE_DIR", copy)
    seen = [fingerprint()]
    for edited in (copy / "model.py", copy / "plants" / "iwp.py"):
        with open(edited, "a") as handle:
            handle.write("\n# an edit\n")
        seen.append(fingerprint())
    (copy / "plants" / "new_plant.py").write_text("x = 1\n")
    seen.append(fingerprint())
    assert len(set(seen)) == len(seen)


def test_corrupt_file_is_recomputed_and_overwritten(cache_dir):
    value = cache.cached(_slow_square)(6)
    (path,) = _files(cache_dir)
    path.write_bytes(b"not a pickle")
    assert cache.cached(_slow_square)(6) == value
    assert CALLS == [6, 6]
    assert pickle.loads(path.read_bytes()) == value
    assert _files(cache_dir) == [path]  # no temporary file left behind
    assert cache.cached(_slow_square)(6) == value and CALLS == [6, 6]


def test_truncated_file_is_recomputed(cache_dir):
    value = cache.cached(_slow_square)(7)
    (path,) = _files(cache_dir)
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    assert cache.cached(_slow_square)(7) == value
    assert CALLS == [7, 7]
    assert pickle.loads(path.read_bytes()) == value


def test_off_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("IWP_CACHE_DIR", "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    default = tmp_path / "xdg" / "iwp-codegen" / "derive"
    before = set(default.glob("_slow_square-*")) if default.exists() else set()
    CALLS.clear()
    wrapper = cache.cached(_slow_square)
    value = wrapper(8)
    assert wrapper(8) == value and CALLS == [8]  # memoised in memory still
    assert cache.cached(_slow_square)(8) == value and CALLS == [8, 8]  # but never on disk
    assert _files(tmp_path) == []
    after = set(default.glob("_slow_square-*")) if default.exists() else set()
    assert after == before


def _template_env(folder, **options):
    import jinja2
    from codegen import template_cache
    (folder / "t.j2").write_text("{{ x | double }}\n")
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(folder), **options,
                             bytecode_cache=template_cache.bytecode_cache(**options))
    env.filters["double"] = lambda v: 2 * v
    return env


def test_compiled_templates_are_kept_beside_the_derivations(cache_dir, tmp_path, monkeypatch):
    """codegen/template_cache.py: a second process's Environment loads the compiled template (Jinja
    compiles nothing); a corrupt file is compiled again; other options use another folder."""
    import jinja2
    assert _template_env(tmp_path).get_template("t.j2").render(x=2) == "4"
    (stored,) = _files(cache_dir.parent / "templates")
    compiled, original = [], jinja2.Environment.compile
    monkeypatch.setattr(jinja2.Environment, "compile",
                        lambda self, *a, **k: compiled.append(a) or original(self, *a, **k))
    assert _template_env(tmp_path).get_template("t.j2").render(x=3) == "6" and compiled == []
    stored.write_bytes(stored.read_bytes()[:20])  # truncated after Jinja's header
    assert _template_env(tmp_path).get_template("t.j2").render(x=4) == "8" and len(compiled) == 1
    _template_env(tmp_path, trim_blocks=True).get_template("t.j2")
    assert len(_files(cache_dir.parent / "templates")) == 2  # another folder, the first one kept


def test_template_cache_off_or_unwritable(tmp_path, monkeypatch):
    monkeypatch.setenv("IWP_CACHE_DIR", "off")
    assert _template_env(tmp_path).bytecode_cache is None
    monkeypatch.setenv("IWP_CACHE_DIR", str(tmp_path / "file"))
    (tmp_path / "file").write_text("a file where the cache folder would be")
    assert _template_env(tmp_path).get_template("t.j2").render(x=5) == "10"
