"""A disk cache for the slow derivations, invalidated whenever any file of derive/ changes.

The key is a hash of every .py source under derive/ (its subpackages too: derive/plants/ holds the
PlantModels the derivations read), the SymPy version and the function's name and arguments, so an
edit anywhere in derive/ (or a SymPy upgrade) recomputes everything.

Where: $IWP_CACHE_DIR/derive if IWP_CACHE_DIR is set (IWP_CACHE_DIR=off: memory only, nothing
written), else $XDG_CACHE_HOME/iwp-codegen/derive, else ~/.cache/iwp-codegen/derive: the user's
cache directory, never the package's (which a pip install may not let us write).
"""
import functools
import hashlib
import os
import pickle
from pathlib import Path

import sympy

PACKAGE_DIR = Path(__file__).resolve().parent


CACHE_ENV = "IWP_CACHE_DIR"


def cache_dir():
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override).expanduser() / "derive"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"  # an XDG path must be absolute
    return base / "iwp-codegen" / "derive"


def disabled():
    return os.environ.get(CACHE_ENV) == "off"


@functools.lru_cache(maxsize=None)
def source_fingerprint():
    digest = hashlib.sha256(sympy.__version__.encode())
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def cached(function):
    """Memoise `function` in memory and on disk (the disk part disabled by IWP_CACHE_DIR=off)."""
    memory = {}

    @functools.wraps(function)
    def wrapper(*args):
        key = hashlib.sha256(f"{source_fingerprint()}|{function.__module__}.{function.__qualname__}|{args!r}"
                             .encode()).hexdigest()
        if key in memory:
            return memory[key]
        disk = None if disabled() else cache_dir() / f"{function.__name__}-{key[:24]}.pkl"
        if disk is not None and disk.exists():
            try:
                memory[key] = pickle.loads(disk.read_bytes())
                return memory[key]
            except Exception:  # a truncated or foreign file: recompute and overwrite
                pass
        value = function(*args)
        memory[key] = value
        if disk is not None:
            disk.parent.mkdir(parents=True, exist_ok=True)
            tmp = disk.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(pickle.dumps(value))
            tmp.replace(disk)
        return value

    return wrapper
