"""One writer per folder: an advisory lock that dies with its holder.

:class:`FolderLock` takes ``filelock``'s ``flock`` lock on a lock file without waiting. The
kernel releases it when the holder exits however it exits (``kill -9`` included), so a lock
left by a dead process, an empty lock file (a kill between create and write) or a pid since
reused by a live process never blocks anyone: there is nothing stale to take over. A second
writer gets :class:`FolderLocked` at once, naming the holder (pid and host, from a small
``<lock>.holder`` note the holder writes after taking the lock) and the lock file.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path
from types import TracebackType

from filelock import FileLock, Timeout

from sdrl.errors import SdrlError
from warehouse.atomic import write_atomic


class FolderLocked(SdrlError):
    """Another live process holds a folder's lock."""


class FolderLock:
    """A non-blocking exclusive lock on ``path`` for the ``what`` it guards (the words of
    the error: "a trainer", "another generator"); a context manager, or acquire/release."""

    def __init__(self, path: Path, what: str):
        self.path = Path(path)
        self.what = what
        self.holder_note = self.path.with_name(self.path.name + ".holder")
        self._lock = FileLock(self.path, timeout=0, thread_local=False)

    def acquire(self) -> None:
        """Take the lock, or raise :class:`FolderLocked` naming who holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._lock.acquire()
        except Timeout:
            held = self.holder()
            raise FolderLocked(
                f"{self.what} (pid {held.get('pid', '?')} on {held.get('host', '?')}) is "
                f"using this folder (lock {self.path}); wait for it to finish or stop it"
            ) from None
        write_atomic(self.holder_note,
                     json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))

    def holder(self) -> dict[str, object]:
        """The last holder's note (empty when there is none or it does not read)."""
        try:
            held = json.loads(self.holder_note.read_text())
        except (OSError, ValueError):
            return {}
        return held if isinstance(held, dict) else {}

    @property
    def held(self) -> bool:
        return self._lock.is_locked

    def release(self) -> None:
        if self._lock.is_locked:
            self.holder_note.unlink(missing_ok=True)
            self._lock.release()

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.release()
