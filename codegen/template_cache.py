"""Jinja's compiled templates kept on disk beside the derivation cache (a warm `iwp generate`
compiled its 23 templates again: a sixth of its CPU).

Jinja keys each file by the template's name and checks its source's hash; the folder's name adds
everything else the compiled code depends on: Jinja's version, the Environment's options and every
codegen/ source (the filters' code: Jinja folds a filter of constants at compile time and compiles
in whether a filter takes the context). Python's version is in Jinja's own header. A cache that
cannot be read or written is ignored: the templates are compiled as before.
"""
import hashlib
import os
from pathlib import Path

import jinja2

from derive import cache as derive_cache

CODEGEN = Path(__file__).resolve().parent


def _fingerprint(options):
    digest = hashlib.sha256(repr((jinja2.__version__, sorted(options.items()))).encode())
    for path in sorted(CODEGEN.rglob("*.py")):
        digest.update(path.relative_to(CODEGEN).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:24]


class _BytecodeCache(jinja2.FileSystemBytecodeCache):
    def load_bytecode(self, bucket):
        try:
            super().load_bytecode(bucket)
        except Exception:  # a truncated or foreign file: compile again (and overwrite it)
            bucket.reset()

    def dump_bytecode(self, bucket):
        try:
            os.makedirs(self.directory, exist_ok=True)
            super().dump_bytecode(bucket)
        except OSError:  # a read-only or full cache folder: compile again next time
            pass


def bytecode_cache(**options):
    """The bytecode cache of an Environment built with these options; None with IWP_CACHE_DIR=off."""
    if derive_cache.disabled():
        return None
    return _BytecodeCache(str(derive_cache.cache_dir().parent / "templates" / _fingerprint(options)))
