"""What every ``sdrl`` command line shares: parsing (:mod:`warehouse.cli`), one error style.

Flags and their help come from the command's frozen dataclass (its field docstrings); a bad
flag or a project error (:class:`~sdrl.errors.SdrlError`,
:class:`~warehouse.errors.WarehouseError`) prints ``PROG: error: ...`` on one line and exits
2; Ctrl-C exits 130.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

from sdrl.errors import SdrlError, TrainConfigError
from warehouse.cli import UsageError, parse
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
    try:
        default = None
        if defaults is not None and argv and not argv[0].startswith("-"):
            default = defaults(Path(argv[0]))
        return body(parse(cls, argv, prog, default))
    except (SdrlError, WarehouseError, UsageError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def check_output_file(path: Path, flag: str) -> None:
    """Refuse an output file the command could not write at its end: a directory, a path
    under a file or a folder it cannot create, a read-only folder or file. A missing folder
    is fine (the writers create it), if its nearest existing ancestor is a writable folder.

    Raises:
        TrainConfigError: naming ``flag`` and what to give instead.
    """
    if path.is_dir():
        raise TrainConfigError(f"{flag} {path} is a directory; give the path of a file to write")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise TrainConfigError(f"{flag} {path}: {folder} is a file, not a folder; give another "
                               "path")
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise TrainConfigError(f"{flag} {path} is not writable; give another path")
