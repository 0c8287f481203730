"""The folder of finished attempts of an unfinished generation run, written atomically.

Every finished attempt is one ``.npz`` under ``DATA_DIR/.partial/<dataset>/`` (a uniquely
named temporary file, then a rename), stamped with the spec it belongs to, so a rerun of the
same command skips them and an interrupted run resumes to the same dataset. An attempt file
that does not read back whole (a bad CRC, a truncated zip) is redone, with a warning.

One generator at a time: :class:`PartialRun` holds ``DATA_DIR/.partial/<dataset>.lock``, a
:class:`~sdrl.common.locks.FolderLock` (an ``flock`` the kernel drops when its holder exits,
``kill -9`` included), from before it looks at the folder until it is closed. A second
generator on the same dataset gets a :class:`PartialLocked` error at once, naming the
holder; a lock whose holder died is simply taken, and so is an empty lock file or one that
names a pid since reused: only a live holder of the ``flock`` blocks.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from sdrl.common.locks import FolderLock, FolderLocked
from sdrl.errors import GenerationError, PartialLocked
from sdrl.experts.episode import Attempt
from sdrl.experts.spec import ExpertSpec
from warehouse.atomic import write_atomic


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
        self.lock = FolderLock(out_dir / ".partial" / f"{name}.lock", "another generator")
        self._replayed: dict[int, str] = {}

    def __enter__(self) -> PartialRun:
        left = self.lock.holder()  # the note of a holder that died without releasing
        try:
            self.lock.acquire()
        except FolderLocked as exc:
            raise PartialLocked(str(exc)) from None
        if left.get("pid") not in (None, os.getpid()):
            print(f"warning: took over the lock {self.lock.path} left by pid {left['pid']} on "
                  f"{left.get('host', '?')}, which no longer holds it", file=sys.stderr)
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
        """Write an attempt this process planned and replayed, and remember its digest."""
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(attempt.meta)), **attempt.arrays}
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        data = buffer.getvalue()
        write_atomic(self.path(attempt.index), data)
        self._replayed[attempt.index] = hashlib.sha256(data).hexdigest()

    def replayed_here(self, index: int) -> bool:
        """Whether attempt ``index``'s file holds exactly what this process planned and
        replayed (so reading it back needs no second replay); files of an earlier run, or
        changed since, do not."""
        digest = self._replayed.get(index)
        return digest is not None and hashlib.sha256(
            self.path(index).read_bytes()).hexdigest() == digest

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
