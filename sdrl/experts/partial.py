"""The folder of finished attempts of an unfinished generation run, written atomically.

Every finished attempt is one ``.npz`` under ``DATA_DIR/.partial/<dataset>/`` (temp file +
rename), stamped with the spec it belongs to, so a rerun of the same command skips them
and an interrupted run resumes to the same dataset.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from sdrl.errors import GenerationError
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


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    temp = path.with_name(path.name + ".tmp")
    temp.write_text(text)
    os.replace(temp, path)


class PartialRun:
    """The finished attempts of one (spec, out_dir)."""

    def __init__(self, out_dir: Path, spec: ExpertSpec, overwrite: bool):
        self.root = out_dir / ".partial" / spec.dataset_id.replace("/", "__")
        stamp = {**spec.to_dict(), "key": spec.cache_key()}
        marker = self.root / "spec.json"
        if marker.exists() and json.loads(marker.read_text()) != stamp:
            if not overwrite:
                raise GenerationError(
                    f"{self.root} holds an unfinished run with other settings; "
                    "rerun with its settings to resume, or pass --overwrite to start over"
                )
            shutil.rmtree(self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        if not marker.exists():
            atomic_write_text(marker, json.dumps(stamp, sort_keys=True))

    def path(self, index: int) -> Path:
        return self.root / f"attempt-{index:07d}.npz"

    def done(self) -> list[int]:
        """Indices of the finished attempts, ascending."""
        return sorted(int(p.name[8:15]) for p in self.root.glob("attempt-???????.npz"))

    def save(self, attempt: Attempt) -> None:
        target = self.path(attempt.index)
        temp = target.with_suffix(".tmp.npz")
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(attempt.meta)), **attempt.arrays}
        np.savez(temp, **arrays)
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
