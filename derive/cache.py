"""A disk cache for the slow derivations, invalidated whenever any file of derive/ changes.

The key is a hash of every derive/*.py source, the SymPy version and the function's name and
arguments, so an edit anywhere in derive/ (or a SymPy upgrade) recomputes everything.
"""
import functools
import hashlib
import os
import pickle
from pathlib import Path

import sympy

PACKAGE_DIR = Path(__file__).resolve().parent


def cache_dir():
    return Path(os.environ.get("IWP_DERIVE_CACHE", PACKAGE_DIR.parent / ".cache" / "derive"))


@functools.lru_cache(maxsize=None)
def source_fingerprint():
    digest = hashlib.sha256(sympy.__version__.encode())
    for path in sorted(PACKAGE_DIR.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def cached(function):
    """Memoise `function` in memory and on disk (disabled by IWP_DERIVE_CACHE=off)."""
    memory = {}

    @functools.wraps(function)
    def wrapper(*args):
        key = hashlib.sha256(f"{source_fingerprint()}|{function.__module__}.{function.__qualname__}|{args!r}"
                             .encode()).hexdigest()
        if key in memory:
            return memory[key]
        disk = None if os.environ.get("IWP_DERIVE_CACHE") == "off" else cache_dir() / f"{function.__name__}-{key[:24]}.pkl"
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
