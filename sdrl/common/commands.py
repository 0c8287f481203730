"""What every ``sdrl`` command line shares: parsing (:mod:`warehouse.cli`), one error style.

Flags and their help come from the command's frozen dataclass (its field docstrings); a bad
flag or a project error (:class:`~sdrl.errors.SdrlError`,
:class:`~warehouse.errors.WarehouseError`), or a write the disk refused (full, read-only),
prints ``PROG: error: ...`` on one line and exits 2; Ctrl-C prints ``PROG: interrupted`` and
exits 130, also during start-up (:mod:`sdrl.common.interrupts`). Every output path is
checked before any work (:func:`check_output_file`, :func:`check_output_dir`).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

from sdrl.common.interrupts import hand_back
from sdrl.common.runfiles import DISK_ERRNOS, disk_full_error
from sdrl.errors import SdrlError, TrainConfigError
from warehouse.cli import UsageError, parse, program
from warehouse.errors import WarehouseError

Args = TypeVar("Args")


def run_cli(
    cls: type[Args],
    argv: Sequence[str],
    prog: str,
    body: Callable[[Args], int],
    defaults: Callable[[Path], Args] | None = None,
) -> int:
    """Parse ``argv`` into ``cls`` and run ``body`` on it; the exit code.

    Args:
        cls: the command's dataclass.
        argv: the arguments (without the program name).
        prog: the program name shown in the usage line.
        body: the command; returns its exit code.
        defaults: for commands whose first argument is a file (a checkpoint): the flags'
            defaults read from that file, so that ``--help`` after it shows them.
    """
    prog = program(prog)  # the console script's own name when run as one
    try:
        hand_back()  # Ctrl-C from here on is the KeyboardInterrupt caught below
        default = None
        if defaults is not None and argv and not argv[0].startswith("-"):
            default = defaults(Path(argv[0]))
        return body(parse(cls, argv, prog, default))
    except (SdrlError, WarehouseError, UsageError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno not in DISK_ERRNOS:
            raise
        print(f"{prog}: error: {disk_full_error(exc.filename, exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def _check_creatable(folder: Path, flag: str, path: Path) -> None:
    """Prove that files can be created in ``folder`` or, while it does not exist, in its
    nearest existing ancestor (the writers create the rest), by creating and removing one:
    ``os.access`` says yes to root everywhere and knows nothing of read-only mounts (/proc,
    /sys)."""
    found = folder
    try:
        while not found.exists() and found != found.parent:
            found = found.parent
        if not found.is_dir():
            raise TrainConfigError(f"{flag} {path}: {found} is a file, not a folder; give "
                                   "another path")
        handle, probe = tempfile.mkstemp(dir=found, prefix=".write-test-")
    except OSError as exc:  # also a folder on the way that may not be looked into
        raise TrainConfigError(f"{flag} {path} is not writable ({exc.strerror or exc} in "
                               f"{found}); give another path") from None
    os.close(handle)
    os.unlink(probe)


def check_output_file(path: Path, flag: str) -> None:
    """Refuse an output file the command could not write at its end: a directory, a path
    under a file, a place where no file can be created (a read-only folder or mount, /proc),
    a read-only file, and a device or pipe (the atomic write would put a file in its place).
    A missing folder is fine (the writers create it).

    Raises:
        TrainConfigError: naming ``flag`` and what to give instead.
    """
    if os.path.isdir(path):  # os.path's tests are False where a folder cannot be looked in
        raise TrainConfigError(f"{flag} {path} is a directory; give the path of a file to write")
    _check_creatable(path.parent, flag, path)
    if path.exists() and not path.is_file():
        raise TrainConfigError(f"{flag} {path} is not a regular file; give the path of a file "
                               "to write")
    if path.exists() and not os.access(path, os.W_OK):
        raise TrainConfigError(f"{flag} {path} is not writable; give another path")


def check_output_dir(path: Path, flag: str) -> None:
    """Refuse an output folder the command could not fill: a file, a path under a file, a
    place where no file can be created. A missing folder is fine (it is created).

    Raises:
        TrainConfigError: naming ``flag`` and what to give instead.
    """
    if os.path.exists(path) and not os.path.isdir(path):
        raise TrainConfigError(f"{flag} {path} is a file; give a directory")
    _check_creatable(path, flag, path)
