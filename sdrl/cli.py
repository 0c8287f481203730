"""What every ``sdrl`` command line shares: parsing (:mod:`warehouse.cli`), one error style.

Flags and their help come from the command's frozen dataclass (its field docstrings); a bad
flag or a project error (:class:`~sdrl.errors.SdrlError`,
:class:`~warehouse.errors.WarehouseError`) prints ``PROG: error: ...`` on one line and exits
2; Ctrl-C exits 130.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

from sdrl.errors import SdrlError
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
