"""``COMMAND --help | head -1``: a reader that closes the pipe early ends the command quietly
with exit status 0, not a ``BrokenPipeError`` traceback."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize("command", [["sdrl.train"], ["planners", "solve"],
                                     ["warehouse", "generate", "racks"]])
def test_help_into_a_closed_pipe_is_quiet(command):
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first line: every write fails
    try:
        done = subprocess.run([sys.executable, "-m", *command, "--help"], stdout=write,
                              stderr=subprocess.PIPE, timeout=120)
    finally:
        os.close(write)
    assert (done.returncode, done.stderr) == (0, b"")
