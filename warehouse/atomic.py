"""Atomic writes: the project's one way to put a file or a folder in place.

A file is written to a uniquely named temporary file beside its target (``mkstemp``, so two
threads or processes never share one), flushed and synced to disk, given the mode a plain
``open`` would have given it, and renamed over the target (:func:`os.replace`); the folder is
then synced so the rename survives a power cut. A reader sees the old file or the new one,
never half of either; an exception, Ctrl-C or a full disk leaves the target untouched and
no temporary file behind. A finished folder replaces another in one step with
:func:`replace_dir` (Linux ``renameat2(RENAME_EXCHANGE)``), so there is no moment without it.
"""

from __future__ import annotations

import ctypes
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def _fsync_dir(folder: Path) -> None:
    """Sync a folder's entries (the rename); a filesystem that cannot is left as it is."""
    try:
        handle = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def _fsync_path(path: Path) -> None:
    handle = os.open(path, os.O_RDONLY)
    try:
        os.fsync(handle)
    finally:
        os.close(handle)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A fresh temporary path beside ``path`` for a writer that wants a path of its own
    (``torch.save``, ``np.savez``, an image writer); on a clean exit it is synced and
    renamed over ``path``, on an exception it is removed and ``path`` is left as it was."""
    path = Path(path)
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(handle)
    temp = Path(name)
    try:
        yield temp
        _fsync_path(temp)
        os.chmod(temp, 0o666 & ~_umask())  # mkstemp's 0600 is not what open() would give
        os.replace(temp, path)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def write_atomic(path: str | Path, content: str | bytes) -> Path:
    """Write ``content`` (text as UTF-8, or bytes) to ``path`` atomically; returns the path."""
    data = content.encode("utf-8") if isinstance(content, str) else content
    with atomic_path(path) as temp, temp.open("wb") as handle:
        handle.write(data)
    return Path(path)


def _exchange(first: Path, second: Path) -> bool:
    """Swap two paths in one step; False where the system cannot (not Linux, old kernel,
    a filesystem without support)."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    result = renameat2(_AT_FDCWD, os.fsencode(first), _AT_FDCWD, os.fsencode(second),
                       _RENAME_EXCHANGE)
    if result == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(second))


def replace_dir(built: str | Path, target: str | Path) -> None:
    """Put the finished folder ``built`` at ``target``, replacing a folder already there.

    Where the system can swap two paths atomically, a reader finds the old folder or the new
    one at every moment; elsewhere the old one is moved aside first, a brief gap. ``built``
    must lie on the same filesystem as ``target``; the old folder is deleted afterwards.
    """
    built, target = Path(built), Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    if not target.exists():
        os.replace(built, target)
    elif _exchange(built, target):
        shutil.rmtree(built)
    else:
        aside = built.with_name(f"{built.name}.replaced")
        os.replace(target, aside)
        os.replace(built, target)
        shutil.rmtree(aside)
    _fsync_dir(target.parent)
