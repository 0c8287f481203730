"""Ctrl-C while an ``sdrl`` command starts (its imports load torch for seconds, then it
parses its flags): one ``PROG: interrupted`` line on stderr and exit status 130, as
:func:`sdrl.common.commands.run_cli` gives later, instead of a traceback.

The ``sdrl`` package calls :func:`quiet_start` before anything else: ``python -m sdrl.X``
imports it before the module ``X`` itself, and this module imports nothing heavy, so the
handler is in place within the interpreter's first tenth of a second.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from types import FrameType


class _QuietExit:
    """A SIGINT handler that says ``PROG: interrupted`` and ends the process with status 130
    at once: nothing has been written yet, so nothing needs undoing, and an exception raised
    here could be swallowed by a library's ``except BaseException`` in the middle of its
    import."""

    def __init__(self, prog: str):
        self.prog = prog

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        print(f"{self.prog}: interrupted", file=sys.stderr, flush=True)
        os._exit(130)


def _main_module() -> str | None:
    """The module ``python -m`` runs, also while its package is still being imported (then
    ``sys.argv[0]`` is ``-m`` and the name is found in the interpreter's own arguments);
    None for a script, ``-c`` or an interactive session."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if spec is not None:
        return str(spec.name).removesuffix(".__main__")
    if sys.argv[:1] != ["-m"]:
        return None
    words = sys.orig_argv[1:]
    for k, word in enumerate(words):  # the interpreter's options come first, -m among them
        if word == "-m" and k + 1 < len(words):
            return words[k + 1].removesuffix(".__main__")
        if word.startswith("-m"):
            return word[2:].removesuffix(".__main__")
    return None


def _program() -> str | None:
    """The name an ``sdrl`` command goes by (``sdrl-train``, ``python -m sdrl.train``), or
    None when the program is not one."""
    script = Path(sys.argv[0]).name if sys.argv else ""
    if script.startswith("sdrl-"):  # a console script of the package
        return script
    name = _main_module()
    return f"python -m {name}" if name is not None and name.startswith("sdrl.") else None


def quiet_start() -> None:
    """Install the quiet Ctrl-C of start-up when the program is an ``sdrl`` command (a
    module imported by another program, a test say, leaves SIGINT alone, and so does a
    program started with SIGINT ignored)."""
    program = _program()
    if program is not None and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _QuietExit(program))


def hand_back() -> None:
    """Ctrl-C raises :class:`KeyboardInterrupt` again, for a command whose own handling of
    it is now in place."""
    if isinstance(signal.getsignal(signal.SIGINT), _QuietExit):
        signal.signal(signal.SIGINT, signal.default_int_handler)
