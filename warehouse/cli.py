"""The project's command-line convention: a frozen dataclass parsed by tyro, one-line errors.

Every command (``python -m planners``, ``python -m sdrl.train``, ``tools/gen_experts.py``,
``tools/bench.py``, ...) generates its flags and ``--help`` from a dataclass whose field
docstrings are the help texts. A bad flag or value is one line on stderr,
``PROG: error: ...``, and exit status 2, as a script calling the command expects; tyro's
boxed message is reduced to its sentence. tyro has no public API for the message (its
``console_outputs=False`` drops it, and its error hook is private and unstable), so the box
is read as rendered by the tyro versions ``pyproject.toml`` allows (1.0.x, tested on 1.0.0
and 1.0.17 by ``tests/test_packaging.py``). PROG is the console script's name when the
command runs as one (``sdrl-train``), else the module form (``python -m sdrl.train``).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.metadata
import io
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import tyro

from warehouse.extras import DISTRIBUTION

_VALUE_FLAGS = ("--train-args",)
"""Flags whose value is itself a list of flags: ``--train-args "--num-envs 4"`` is joined
into ``--train-args=--num-envs 4`` so that the value is not read as a flag."""


class UsageError(Exception):
    """A command line that does not parse; the message is one line."""


def parse(cls: Any, argv: Sequence[str], prog: str, default: Any = None,
          description: str | None = None) -> Any:
    """``argv`` parsed into ``cls`` (a dataclass, or a union of them as subcommands), with
    its fields' defaults or ``default``'s.

    ``--help`` prints the help and exits 0 (``SystemExit``).

    Raises:
        UsageError: an unknown flag, a missing or bad value, or a value the dataclass's
            ``__post_init__`` rejects.
    """
    captured = io.StringIO()  # tyro's multi-line error box, condensed below
    kwargs: dict[str, Any] = {} if default is None else {"default": default}
    try:
        with contextlib.redirect_stderr(captured):
            args = tyro.cli(cls, args=_join_value_flags(list(argv)), prog=program(prog),
                            description=description, **kwargs)
    except SystemExit as exc:
        if exc.code in (0, None):
            raise
        raise UsageError(_one_line(captured.getvalue())) from None
    except BrokenPipeError:  # ``--help | head`` closed the pipe: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise SystemExit(0) from None
    sys.stderr.write(captured.getvalue())  # a parse that succeeded may still have warned
    return args


def program(prog: str) -> str:
    """``prog`` as the user typed the command: the console script's name in place of
    ``python -m MODULE`` (or ``SCRIPT.py``) when this process is the console script whose
    entry point lives in that module or package; ``prog`` itself otherwise.

    ``program("python -m planners solve")`` run as ``sdrl-planners`` is ``sdrl-planners
    solve``; run as ``python -m planners``, or in-process under another command, it is kept.
    """
    script = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    entry = _console_scripts().get(script)
    words = prog.split()
    head = 3 if words[:2] == ["python", "-m"] else 1
    module = words[head - 1].removesuffix(".py") if len(words) >= head else ""
    if entry is None or not module:
        return prog
    if not (entry == module or entry.startswith(module + ".") or entry.endswith("." + module)):
        return prog
    return " ".join([script, *words[head:]])


@functools.cache
def _console_scripts() -> dict[str, str]:
    """Console script name to the module of its entry point, from the installed metadata."""
    try:
        points = importlib.metadata.distribution(DISTRIBUTION).entry_points
    except importlib.metadata.PackageNotFoundError:  # the sources on sys.path, never installed
        return {}
    return {p.name: p.value.split(":")[0] for p in points if p.group == "console_scripts"}


def _join_value_flags(argv: list[str]) -> list[str]:
    out: list[str] = []
    values = iter(argv)
    for arg in values:
        out.append(f"{arg}={next(values, '')}" if arg in _VALUE_FLAGS else arg)
    return out


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_BOX = "╭╮╰╯│"


def _one_line(report: str) -> str:
    """The title and first paragraph of tyro's boxed error, without the indented help.

    tyro draws its errors as a box (UTF-8 or ASCII): a title, then sections split by
    rules. The first section says what is wrong and names the flag; lines indented by 8 or
    more are the flags' help texts, which the one-line contract leaves to ``--help``.
    """
    lines = _ANSI.sub("", report).strip("\n").splitlines()
    if not lines:
        return "invalid arguments (see --help)"
    title = lines[0].strip(_BOX + "─- ")
    body: list[str] = []
    for line in lines[1:]:
        content = line.rstrip().rstrip(_BOX).rstrip()[2:]
        if not content.strip(" ─-"):
            if body:
                break
            continue
        piece = content.strip()
        if len(content) - len(piece) >= 8:
            continue
        if body and piece[0] in ".,;:)":  # the box wrapped a line before its punctuation
            body[-1] += piece
        else:
            body.append(piece)
    text = " ".join(body)
    return text if text.lower().startswith(title.lower()) else f"{title}: {text}"
