"""Write an output folder whole: it is always wholly the old one or wholly the new one.

`write_tree` writes every file into a temporary sibling folder (.<name>.new-XXXX, same file
system), then swaps it in: on Linux with renameat2(RENAME_EXCHANGE), one atomic step; elsewhere
with two renames (the old folder moved aside first, so an interruption between them leaves the
old folder beside the missing one, never a mixture). The old folder is removed only after the
swap. A full disk, a permission error or an interrupt while writing removes the temporary folder
and leaves the output folder untouched. Files whose content did not change are copied from the
old folder with their timestamps, so make rebuilds nothing needlessly; when nothing changed at
all, nothing is swapped.

There is no library for this in the standard library or a well-kept package (tempfile and
os.replace handle single files; folders need the exchange), hence this module.
"""
import contextlib
import ctypes
import errno
import os
import shutil
import tempfile
from pathlib import Path

RENAME_EXCHANGE = 2
AT_FDCWD = -100


class OutputError(Exception):
    """The output folder cannot be written: one line naming the path and the reason."""


def _reason(error):
    return error.strerror or str(error) if isinstance(error, OSError) else str(error)


def _exchange(a, b):
    """Swap two paths atomically (Linux renameat2); False where the call is not available."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def check_target(out_dir, marker=None):
    """OutputError unless out_dir can be (re)placed by write_tree: a folder or nothing, under a folder."""
    out_dir = Path(out_dir)
    if out_dir.is_symlink() or (out_dir.exists() and not out_dir.is_dir()):
        raise OutputError(f"{out_dir}: exists and is not a folder (expected a folder to write into)")
    for parent in out_dir.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{out_dir}: {parent} is a file, not a folder")
            break
    if out_dir.is_dir() and marker and any(out_dir.iterdir()) and not (out_dir / marker).exists():
        raise OutputError(f"{out_dir}: refusing to replace a folder that was not generated (it has files "
                          f"but no {marker})")


def _existing(out_dir):
    if not out_dir.is_dir():
        return []
    return sorted(p.relative_to(out_dir).as_posix() for p in out_dir.rglob("*") if p.is_file() or p.is_symlink())


def _unchanged(old, text):
    return old.is_file() and not old.is_symlink() and old.read_bytes() == text.encode()


def _fill(temp, out_dir, files):
    for name, text in files:
        target = temp / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if _unchanged(out_dir / name, text):
            shutil.copy2(out_dir / name, target)  # same content: keep the timestamp
        else:
            target.write_bytes(text.encode())


def write_tree(out_dir, files, *, marker=None):
    """Make out_dir hold exactly `files` ((relative path, text) pairs). Returns (path, state) per
    file in order, state "changed" or "unchanged", then (path, "removed") for each file of the old
    folder that is not among them.

    marker: a file name every generated folder holds; an existing non-empty folder without it is
    not replaced (so --out pointing at the wrong folder cannot wipe it). OutputError on any
    failure, with out_dir left as it was; KeyboardInterrupt is re-raised after the cleanup."""
    out_dir = Path(out_dir)
    for name, _ in files:
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise ValueError(f"write_tree: {name!r} is not a path inside the output folder")
    check_target(out_dir, marker)
    work = Path(os.path.abspath(out_dir))  # "." or "x/.." have no name to make a sibling of
    try:
        names = {name for name, _ in files}
        result = [(out_dir / name, "unchanged" if _unchanged(work / name, text) else "changed")
                  for name, text in files]
        result += [(out_dir / name, "removed") for name in _existing(work) if name not in names]
        if all(state == "unchanged" for _, state in result):
            return result
        work.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{out_dir}: cannot write: {_reason(error)}") from None
    temp = None
    try:
        temp = Path(tempfile.mkdtemp(prefix=f".{work.name}.new-", dir=work.parent))
        _fill(temp, work, files)
        temp.chmod(0o777 & ~_umask())
        _swap(temp, work)
    except OSError as error:
        raise OutputError(f"{out_dir}: cannot write: {_reason(error)} (the folder is unchanged)") from None
    finally:
        if temp is not None and temp.exists():
            shutil.rmtree(temp, ignore_errors=True)
    return result


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _swap(temp, out_dir):
    """Put temp at out_dir; afterwards temp holds the old folder (or is gone)."""
    if not out_dir.exists():
        os.rename(temp, out_dir)
        return
    if _exchange(temp, out_dir):
        return
    aside = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.parent))
    aside.rmdir()
    os.rename(out_dir, aside)
    try:
        os.rename(temp, out_dir)
    except BaseException:
        os.rename(aside, out_dir)
        raise
    with contextlib.suppress(OSError):
        os.rename(aside, temp)  # the caller's cleanup removes it


def write_file(path, text):
    """One file, atomically (a temporary sibling, then os.replace); OutputError on failure."""
    path = Path(path)
    if path.exists() and not path.is_file():
        raise OutputError(f"{path}: exists and is not a file")
    temp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.new-", dir=path.parent)
        temp = Path(name)
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.chmod(temp, 0o666 & ~_umask())
        os.replace(temp, path)
        temp = None
    except (OSError, ValueError) as error:
        raise OutputError(f"{path}: cannot write: {_reason(error)}") from None
    finally:
        if temp is not None and temp.exists():
            temp.unlink()
    return path
