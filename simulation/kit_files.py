"""A kit's files as the binding reads them: its folder, manifest.json, the sources hash the
libraries must carry, the controllers' specs and the config the kit was generated from.

Every path comes from the kit's manifest.json; nothing here loads a library (simulation/library.py).
"""
import functools
import hashlib
import json
from pathlib import Path

from codegen import spec_schema

REPO_ROOT = Path(__file__).resolve().parents[1]
REPO_KIT = REPO_ROOT / "generated"   # this checkout's kit (make generate); its libraries go to build/
REPO_BUILD = REPO_ROOT / "build"


class LibraryError(RuntimeError):
    """The library is missing, stale, of the wrong precision or does not match the binding."""


def read_specs(kit, manifest, precision):
    """{controller: spec_schema.Spec} of one precision of a kit, in the manifest's order."""
    specs = {}
    for name, per_precision in manifest["controllers"].items():
        path = Path(kit) / per_precision[precision]["spec"]
        try:
            specs[name] = spec_schema.load(path)
        except FileNotFoundError:
            raise LibraryError(f"{path} (listed in {Path(kit) / 'manifest.json'}) is missing: "
                               f"{regenerate_advice(kit)}") from None
        except spec_schema.SpecError as e:
            raise LibraryError(f"{e} (listed in {Path(kit) / 'manifest.json'})") from None
    return specs


@functools.lru_cache(maxsize=1)
def repo_specs():
    """This checkout's specs (the controller list and the status bits are the kit's, never
    typed here). An installed package has no checkout's generated/: then there is nothing to
    read and a LibraryError says to name a kit (lib.controllers and lib.spec(c) are its)."""
    if not REPO_KIT.is_dir():
        raise LibraryError(f"{REPO_KIT} does not exist (an installed package has no checkout's kit): the "
                           "controllers and status bits are a kit's: load one with binding.load(precision, "
                           "kit=DIR) and read lib.controllers and lib.spec(controller), or pass --kit DIR")
    return read_specs(REPO_KIT, read_manifest(REPO_KIT), "f64")


def kit_folder(kit=None):
    """The kit folder of `kit`: the folder itself or its manifest.json (default: this checkout's
    generated/)."""
    if kit is None:
        if not REPO_KIT.is_dir():  # an installed package: there is no checkout's generated/
            raise LibraryError("no kit given: pass --kit DIR on the command line (kit= in Python), a folder "
                               "written by `iwp generate --config paper --out DIR` and built by `make -C DIR sim`")
        return REPO_KIT
    kit = Path(kit)
    return kit.parent if kit.name == "manifest.json" else kit


def sources_hash(kit, hashed_sources):
    """sha256 of the concatenated bytes of the files (paths relative to the kit folder), in order:
    what the kit's Makefile (`cat $(HASHED) | $(IWP_SHA256)`) and CMakeLists.txt compute."""
    digest = hashlib.sha256()
    for name in hashed_sources:
        path = Path(kit) / name
        try:
            digest.update(path.read_bytes())
        except FileNotFoundError:
            raise LibraryError(f"{path} (listed in {Path(kit) / 'manifest.json'}) is missing: "
                               f"{regenerate_advice(kit)}") from None
    return digest.hexdigest()


def regenerate_advice(kit):
    """The command that regenerates a kit, runnable from anywhere (from its own config.toml)."""
    if Path(kit).resolve() == REPO_KIT:
        return "run make generate"
    return f"regenerate it: iwp generate --config {Path(kit) / 'config.toml'} --out {kit}"


def rebuild_advice(kit):
    """The command that rebuilds a kit's shared libraries."""
    return "run make generate" if Path(kit).resolve() == REPO_KIT else f"run make -C {kit} sim"


def read_manifest(kit=None):
    """manifest.json of a kit (a folder or its manifest path; default this checkout's generated/)."""
    path = kit_folder(kit) / "manifest.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise LibraryError(f"{path} not found: {regenerate_advice(path.parent)}") from None


def check_config(kit, manifest, config):
    """The config the kit was generated from (its copy, config.toml, unless config= names another
    file) must be unchanged: its sha256 against the manifest's."""
    recorded = manifest.get("config") or {}
    if config is None:
        if "file" not in recorded:
            raise LibraryError(f"{Path(kit) / 'manifest.json'} records no config file: {regenerate_advice(kit)}")
        config = Path(kit) / recorded["file"]
    config = Path(config)
    try:
        digest = hashlib.sha256(config.read_bytes()).hexdigest()
    except FileNotFoundError:
        raise LibraryError(f"config {config} (that {kit} was generated from) not found; pass config=") from None
    if recorded.get("sha256") and digest != recorded["sha256"]:
        raise LibraryError(f"{config} changed since {kit} was generated from it (sha256 {digest}, manifest "
                           f"{recorded['sha256']}): {regenerate_advice(kit)}")
