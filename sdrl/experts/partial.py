"""The folder of finished attempts of an unfinished generation run, written atomically.

Every finished attempt is one ``.npz`` under ``DATA_DIR/.partial/<dataset>/`` (a uniquely
named temporary file, then a rename), stamped with the spec it belongs to, so a rerun of the
same command skips them and an interrupted run resumes to the same dataset. An attempt file
that does not read back whole (a bad CRC, a truncated zip) is redone, with a warning.

One generator at a time: :class:`PartialRun` holds ``DATA_DIR/.partial/<dataset>.lock``, a
file created with ``O_EXCL`` that names the holder's pid and host, from before it looks at
the folder until it is closed. A second generator on the same dataset gets a
:class:`PartialLocked` error naming the holder; a lock left by a dead process of this host
is taken over.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from sdrl.common.runfiles import write_atomic
from sdrl.errors import GenerationError, PartialLocked
from sdrl.experts.episode import Attempt
from sdrl.experts.spec import ExpertSpec


def check_writable(out_dir: Path) -> None:
    """Create ``out_dir`` and prove it writable, or raise :class:`GenerationError`."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise GenerationError(f"cannot write to {out_dir}: {exc.strerror or exc}") from None


def _read_json(path: Path) -> Any:
    """A JSON file's value, None if it is missing or does not parse."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _alive_here(holder: dict[str, Any]) -> bool:
    """Whether a lock's holder may still run: on another host we cannot tell, so yes."""
    if holder.get("host") != socket.gethostname():
        return True
    try:
        os.kill(int(holder["pid"]), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, KeyError, TypeError, ValueError):
        return True  # another user's process, or a lock being written
    return True


class Lock:
    """An ``O_EXCL`` lock file holding ``{"pid", "host"}``; see the module doc."""

    def __init__(self, path: Path):
        self.path = path
        self.text = json.dumps({"pid": os.getpid(), "host": socket.gethostname()})

    def acquire(self) -> None:
        """Take the lock, taking over a stale one once.

        Raises:
            PartialLocked: a live process holds it (the message names it and the lock file).
        """
        for _ in range(2):
            try:
                handle = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                held = self._read()
                if held is None or _alive_here(held) or not self._take_over(held):
                    break
                continue
            with os.fdopen(handle, "w") as file:
                file.write(self.text)
            return
        held = self._read() or {}
        raise PartialLocked(
            f"another generator (pid {held.get('pid', '?')} on {held.get('host', '?')}) is "
            f"writing this dataset (lock {self.path}); wait for it to finish, or delete the "
            "lock if that process is gone"
        )

    def _read(self) -> dict[str, Any] | None:
        held = _read_json(self.path)
        return held if isinstance(held, dict) else None

    def _take_over(self, stale: dict[str, Any]) -> bool:
        """Move a dead holder's lock aside; False if another process took it over first."""
        aside = self.path.with_name(f"{self.path.name}.stale-{os.getpid()}")
        try:
            os.replace(self.path, aside)
        except FileNotFoundError:
            return True  # someone else moved it: try to create ours
        if _read_json(aside) != stale:
            # A live lock was created between our read and the move: put it back.
            os.replace(aside, self.path)
            return False
        aside.unlink()
        print(f"warning: took over the lock {self.path} of pid {stale.get('pid')}, which is no "
              "longer running", file=sys.stderr)
        return True

    def release(self) -> None:
        if self._read() == json.loads(self.text):
            self.path.unlink()


class PartialRun:
    """The finished attempts of one (spec, out_dir), under the folder's lock.

    A context manager: the lock is taken on entry, then the dataset and the folder are
    checked (an existing dataset needs ``overwrite``, and so does a folder of other
    settings); the lock is released on exit.
    """

    def __init__(self, out_dir: Path, spec: ExpertSpec, overwrite: bool):
        name = spec.dataset_id.replace("/", "__")
        self.target = out_dir / spec.dataset_id
        self.root = out_dir / ".partial" / name
        self.stamp = {**spec.to_dict(), "key": spec.cache_key()}
        self.overwrite = overwrite
        (out_dir / ".partial").mkdir(parents=True, exist_ok=True)
        self.lock = Lock(out_dir / ".partial" / f"{name}.lock")

    def __enter__(self) -> PartialRun:
        self.lock.acquire()
        try:
            self._open()
        except BaseException:
            self.lock.release()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.lock.release()

    def _open(self) -> None:
        if self.target.exists() and not self.overwrite:
            raise GenerationError(f"{self.target} exists; pass --overwrite to replace it")
        marker = self.root / "spec.json"
        if marker.exists() and _read_json(marker) != self.stamp:
            if not self.overwrite:
                raise GenerationError(
                    f"{self.root} holds an unfinished run with other settings; "
                    "rerun with its settings to resume, or pass --overwrite to start over"
                )
            shutil.rmtree(self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        for temp in self.root.glob("*.tmp*"):  # left by a killed run; we hold the lock
            temp.unlink()
        if not marker.exists():
            write_atomic(marker, json.dumps(self.stamp, sort_keys=True))

    def path(self, index: int) -> Path:
        return self.root / f"attempt-{index:07d}.npz"

    def finished(self) -> dict[int, dict[str, Any]]:
        """The metadata of every finished attempt that reads back whole, by index; a damaged
        attempt file is deleted (with a warning), so it is planned again."""
        metas = {}
        for path in sorted(self.root.glob("attempt-???????.npz")):
            index = int(path.name[8:15])
            try:
                with zipfile.ZipFile(path) as archive:
                    bad = archive.testzip()  # every member's CRC
                if bad is not None:
                    raise zipfile.BadZipFile(f"bad CRC in {bad}")
                metas[index] = self.meta(index)
            except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
                print(f"warning: {path} is damaged ({exc}); attempt {index} is redone",
                      file=sys.stderr)
                path.unlink()
        return metas

    def save(self, attempt: Attempt) -> None:
        target = self.path(attempt.index)
        handle, temp = tempfile.mkstemp(dir=self.root, prefix=f"{target.stem}.", suffix=".tmp")
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(attempt.meta)), **attempt.arrays}
        with os.fdopen(handle, "wb") as file:
            np.savez(file, **arrays)
        os.replace(temp, target)

    def meta(self, index: int) -> dict[str, Any]:
        with np.load(self.path(index)) as data:
            return json.loads(str(data["meta"]))

    def load(self, index: int) -> Attempt:
        with np.load(self.path(index)) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k] for k in data.files if k != "meta"}
        return Attempt(index=index, meta=meta, arrays=arrays)

    def remove(self) -> None:
        shutil.rmtree(self.root)
