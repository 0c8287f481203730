"""Every command line answers ``--help`` with exit status 0 and a usage line naming it.

The subprocess tests run each entry point as a user does. :func:`help_in_process` gives the
same text without starting Python again (torch alone takes seconds to import); the docs test
(``tests/test_docs.py``) uses it for every command the README and ``docs/`` show.
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import importlib.util
import io
import os
import re
import subprocess
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BENCHMARKS = ("env", "worlds", "planners", "sampling", "experts", "train", "ablation", "shield",
              "lifelong", "distances", "fleet", "install-sizes")

COMMANDS = [
    (["-m", "warehouse"], "python -m warehouse"),
    (["-m", "warehouse", "generate"], "python -m warehouse generate"),
    (["-m", "planners"], "python -m planners"),
    (["-m", "planners", "solve"], "python -m planners solve"),
    (["-m", "planners", "sample"], "python -m planners sample"),
    (["tools/bench.py"], "python tools/bench.py"),
    *((["tools/bench.py", name], f"bench.py {name}") for name in BENCHMARKS),
    (["-m", "sdrl.train"], "python -m sdrl.train"),
    (["-m", "sdrl.evaluate"], "python -m sdrl.evaluate"),
    (["-m", "sdrl.compare"], "python -m sdrl.compare"),
    (["-m", "sdrl.replay"], "python -m sdrl.replay"),
    (["-m", "sdrl.export"], "python -m sdrl.export"),
    (["-m", "sdrl.benchmark"], "python -m sdrl.benchmark"),
    (["tools/gen_experts.py"], "gen_experts.py"),
]

# `python -m sdrl` is `python -m sdrl.train`; importing sdrl.__main__ would start a training run.
MODULE_ALIASES = {"sdrl": "sdrl.train"}


def _guarded(path: Path) -> bool:
    """Whether a script runs its work only under ``if __name__ == "__main__":``."""
    allowed = (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.ClassDef, ast.Assign,
               ast.AnnAssign, ast.If, ast.Try)
    for node in ast.parse(path.read_text()).body:
        harmless = isinstance(node, ast.Expr) and (  # a docstring, or a sys.path entry
            isinstance(node.value, ast.Constant) or ast.unparse(node).startswith("sys.path."))
        if not (harmless or isinstance(node, allowed)):
            return False
    return True


def entry_point(program: str) -> Callable[[list[str]], object]:
    """The ``main(argv)`` behind ``python -m MODULE`` or ``python path/to/script.py``.

    ``program`` is a module name (``sdrl.train``, ``planners``) or a path relative to the
    repository (``tools/bench.py``, ``examples/sb3_ppo.py``). Raises ``LookupError`` saying
    why when there is no importable ``main``.
    """
    if program.endswith(".py"):
        path = REPO / program
        if not path.is_file():
            raise LookupError(f"no file {program}")
        name = f"_docs_{path.parent.name}_{path.stem}"
    else:
        module = MODULE_ALIASES.get(program, program)
        spec = importlib.util.find_spec(module)
        if spec is None or spec.origin is None:
            raise LookupError(f"no module {module}")
        if spec.submodule_search_locations is not None:  # a package: its __main__
            module = f"{module}.__main__"
            spec = importlib.util.find_spec(module)
            if spec is None or spec.origin is None:
                raise LookupError(f"package {program} has no __main__")
        path, name = Path(spec.origin), module
    if not _guarded(path):
        raise LookupError(f"{path.relative_to(REPO)} does work at import; give it a guarded main()")
    if name in sys.modules:
        loaded = sys.modules[name]
    elif program.endswith(".py"):
        sys.path.insert(0, str(REPO))  # scripts import the project as when run from the repo
        file_spec = importlib.util.spec_from_file_location(name, path)
        assert file_spec is not None and file_spec.loader is not None
        loaded = importlib.util.module_from_spec(file_spec)
        sys.modules[name] = loaded
        try:
            file_spec.loader.exec_module(loaded)
        except BaseException:
            del sys.modules[name]  # no half-imported script for the next caller
            raise
    else:
        loaded = importlib.import_module(name)
    main = getattr(loaded, "main", None)
    if main is None:
        raise LookupError(f"{path.relative_to(REPO)} has no main()")
    return main


@cache
def help_in_process(program: str, *subcommands: str) -> tuple[int, str]:
    """Exit status and stdout of ``program SUBCOMMAND... --help``, run in this process."""
    main = entry_point(program)
    out, err = io.StringIO(), io.StringIO()
    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "200"  # rich/argparse wrap at the terminal width; keep flags whole
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([*subcommands, "--help"])
            except SystemExit as stop:
                code = stop.code
    finally:
        if columns is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = columns
    status = 0 if code is None else code if isinstance(code, int) else 1
    return status, out.getvalue() + err.getvalue()


@pytest.mark.parametrize(("command", "name"), COMMANDS, ids=[name for _, name in COMMANDS])
def test_help_exits_0_and_names_the_command(command, name):
    out = subprocess.run([sys.executable, *command, "--help"], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert f"usage: {name}" in out.stdout


def test_bench_lists_every_benchmark_on_one_line():
    out = subprocess.run([sys.executable, "tools/bench.py", "--help"], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    listed = [line.split()[0] for line in out.stdout.splitlines() if line.startswith("  ")]
    assert listed == list(BENCHMARKS)


@pytest.mark.parametrize("args", [[], ["frobnicate"]])
def test_bench_without_a_known_benchmark_is_one_line_and_exit_2(args):
    out = subprocess.run([sys.executable, "tools/bench.py", *args], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1 and "error" in out.stderr


def test_help_in_process_matches_the_subprocess():
    status, text = help_in_process("planners", "solve")
    out = subprocess.run([sys.executable, "-m", "planners", "solve", "--help"], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert status == 0 and "usage: python -m planners solve" in text
    flags = re.compile(r"--[a-z][\w.-]*")
    assert set(flags.findall(text)) == set(flags.findall(out.stdout))
