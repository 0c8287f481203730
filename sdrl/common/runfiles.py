"""Reading a run directory's CSV files back (for figures, comparisons and recordings), and
writing small text files (summaries, markers) atomically."""

from __future__ import annotations

import csv
import os
from pathlib import Path


def write_atomic(path: Path, content: str | bytes) -> None:
    """Write ``content`` (text or bytes) to ``path`` through a hidden temporary file beside
    it and a rename, so a reader (``sdrl.compare`` takes a run with ``summary.json`` as
    finished) never sees half a file."""
    temp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if isinstance(content, bytes):
            temp.write_bytes(content)
        else:
            temp.write_text(content)
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)


def _read_rows(path: Path) -> tuple[tuple[str, ...], list[dict[str, float]]]:
    """The columns and rows of a run's CSV file as floats, empty cells left out (no file:
    none)."""
    if not path.is_file():
        return (), []
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle)
        rows = [{key: float(value) for key, value in row.items() if value != ""}
                for row in reader]
        return tuple(reader.fieldnames or ()), rows


def read_metrics(run_dir: Path) -> list[dict[str, float]]:
    """The rows of ``RUN/metrics.csv`` as floats ([] when the file is missing)."""
    return _read_rows(run_dir / "metrics.csv")[1]


def read_losses(run_dir: Path) -> tuple[tuple[str, ...], list[dict[str, float]]]:
    """The logged keys of ``RUN/losses.csv`` (its columns after ``global_step`` and
    ``wall_time``) and its rows as floats, a key left out where its cell is empty."""
    columns, rows = _read_rows(run_dir / "losses.csv")
    return columns[2:], rows


