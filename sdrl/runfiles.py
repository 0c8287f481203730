"""Reading a run directory's CSV files back (for figures, comparisons and recordings)."""

from __future__ import annotations

import csv
from pathlib import Path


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


