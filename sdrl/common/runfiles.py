"""Reading a run directory's CSV files back (for figures, comparisons and recordings), and
one error for a write that fails for want of disk (files are written with
:mod:`warehouse.atomic`)."""

from __future__ import annotations

import csv
import errno
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sdrl.errors import SdrlError

DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO})
"""A write failing with one of these (no space, over quota, a read-only or failing disk) is
the disk's fault, not the command's: it is reported on one line, not as a traceback."""


def disk_full_error(path: Path | str | None, exc: OSError) -> SdrlError:
    """The one-line error for ``exc``, a write of ``path`` refused by the disk."""
    where = f"cannot write {path}" if path is not None else "a write failed"
    return SdrlError(f"{where}: disk full or unwritable ({exc.strerror or exc}); free some "
                     "space or give another path")


@contextmanager
def disk_errors(path: Path) -> Iterator[None]:
    """Turn an :class:`OSError` of :data:`DISK_ERRNOS` raised inside into
    :func:`disk_full_error` naming ``path`` (a writer given a file object, such as
    ``torch.save``, raises one without a file name)."""
    try:
        yield
    except OSError as exc:
        if exc.errno not in DISK_ERRNOS:
            raise
        raise disk_full_error(path, exc) from None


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


