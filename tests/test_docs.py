"""Every command the README and ``docs/*.md`` show exists, and so does every flag it uses.

Commands are read from fenced code blocks (shell blocks and unlabelled ones; ``python``,
``yaml`` and other languages are code, not commands) and from inline code spans that start
with a command. A command is ``python -m MODULE``, ``python path/to/script.py``, a bare
``tools/…py`` / ``examples/…py`` / ``perf/…py`` script or a console script
(``sdrl-train``, …); leading words that the command's ``--help`` lists as subcommands
(``python -m planners solve``, ``python tools/bench.py env``) are part of it. Every
``--flag`` after it must appear in the help of the command or of one of its parent
commands. ``--help`` runs in this process, once per command (see
``tests/test_cli_help.py``), so the test takes seconds, not a Python start per command.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import tomllib
from dataclasses import dataclass
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "_cli_help", Path(__file__).with_name("test_cli_help.py"))
assert _spec is not None and _spec.loader is not None
_cli_help = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_cli_help)
REPO: Path = _cli_help.REPO
help_in_process = _cli_help.help_in_process

DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

# pyproject's console scripts, as the modules whose main() they run.
_PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
CONSOLE_SCRIPTS = {
    name: target.split(":")[0] for name, target in _PYPROJECT["project"]["scripts"].items()}
PROJECT_MODULES = ("sdrl", "planners", "warehouse", "perf", "tools", "examples")
SHELL_BLOCKS = {"", "bash", "sh", "shell", "console", "text"}

_SCRIPT = r"(?:\./)?(?:tools|examples|perf)/[\w-]+\.py"
_START = re.compile(
    rf"(?:(?<![\w./-])python3?\s+-m\s+(?P<module>[\w.]+)"
    rf"|(?<![\w./-])(?:python3?\s+)?(?P<script>{_SCRIPT})"
    rf"|(?<![\w./-])(?P<console>{'|'.join(map(re.escape, CONSOLE_SCRIPTS))})(?![\w-]))")
_FENCE = re.compile(r"^\s*(```+|~~~+)\s*([\w+-]*)")
_INLINE = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
_WORD = re.compile(r"[a-z][a-z0-9_-]*")


@dataclass(frozen=True)
class Shown:
    """One command as a page shows it."""

    where: str  # file:line
    text: str  # the command from its program to the end of the line or span

    def __str__(self) -> str:
        return f"{self.where}: `{self.text}`"


def _commands_in(text: str, where: str) -> list[Shown]:
    """The commands in one line of a shell block or one inline span."""
    found = []
    starts = list(_START.finditer(text))
    for i, match in enumerate(starts):
        end = starts[i + 1].start() if i + 1 < len(starts) else len(text)
        command = text[match.start():end]
        command = re.split(r"\s#", command, maxsplit=1)[0]  # a shell comment
        found.append(Shown(where, command.strip()))
    return found


def shown_commands(path: Path) -> list[Shown]:
    """Every command in one Markdown file of the repository."""
    return commands_in_markdown(path.read_text(), path.relative_to(REPO).as_posix())


def commands_in_markdown(markdown: str, name: str) -> list[Shown]:
    """Every command in a Markdown text, continuation lines joined; ``name`` names the file."""
    lines = markdown.splitlines()
    found: list[Shown] = []
    fence: str | None = None
    shell = False
    i = 0
    while i < len(lines):
        line, number = lines[i], i + 1
        opening = _FENCE.match(line)
        if opening and (fence is None or opening.group(1).startswith(fence)):
            if fence is None:
                fence, shell = opening.group(1)[:3], opening.group(2).lower() in SHELL_BLOCKS
            else:
                fence = None
            i += 1
            continue
        if fence is not None:
            while shell and line.rstrip().endswith("\\") and i + 1 < len(lines):
                i += 1
                line = line.rstrip()[:-1].rstrip() + " " + lines[i].strip()
            if shell:
                found += _commands_in(line.removeprefix("$ "), f"{name}:{number}")
        else:
            for span in _INLINE.finditer(line):
                if _START.match(span.group(1)):
                    found += _commands_in(span.group(1), f"{name}:{number}")
        i += 1
    return found


def _program(match: re.Match[str]) -> str:
    if match.group("module"):
        return match.group("module")
    if match.group("script"):
        return match.group("script").removeprefix("./")
    return CONSOLE_SCRIPTS[match.group("console")]


def _words(command: str) -> list[str]:
    try:
        return shlex.split(command)
    except ValueError:  # an unbalanced quote in prose: words are enough for flags
        return command.split()


def problems(shown: Shown) -> list[str]:
    """What is wrong with one shown command: a missing program, subcommand or flag."""
    match = _START.match(shown.text)
    assert match is not None
    program = _program(match)
    if program.split(".")[0] not in PROJECT_MODULES and "/" not in program:
        return []  # python -m pytest, pip, ...: not ours to check
    words = _words(shown.text[match.end():])
    try:
        status, text = help_in_process(program)
    except LookupError as missing:
        return [f"{shown}: {missing}"]
    except Exception as broken:  # noqa: BLE001 - an import that fails is a finding, not a crash
        return [f"{shown}: `{program} --help` raised {type(broken).__name__}: {broken}"]
    if status != 0:
        return [f"{shown}: `{program} --help` exits {status}"]
    helps, path = [text], []
    for word in words:  # leading words the help lists as subcommands
        if not _WORD.fullmatch(word) or not re.search(rf"(?<![\w-]){re.escape(word)}(?![\w-])",
                                                       helps[-1]):
            break
        try:
            status, text = help_in_process(program, *path, word)
        except Exception as broken:  # noqa: BLE001
            return [f"{shown}: `{program} {word} --help` raised {type(broken).__name__}: {broken}"]
        if status != 0:
            break
        path.append(word)
        helps.append(text)
    name = " ".join([program, *path])
    for flag, value in zip(words, words[1:], strict=False):
        if flag == "--algo":  # the trainer's flags are the chosen learner's
            status, text = help_in_process(program, *path, "--algo", value)
            if status == 0:
                helps = [*helps[1:], text]  # not the default learner's
                name = f"{name} --algo {value}"
    out = []
    for word in words:
        if word == "--":
            break
        flag = word.split("=", 1)[0]
        if not re.fullmatch(r"--[a-z][\w.-]*", flag) or flag == "--help":
            continue
        if not any(re.search(rf"(?<![\w.-]){re.escape(flag)}(?![\w.-])", h) for h in helps):
            out.append(f"{shown}: {flag} is not in `{name} --help`")
    return out


def test_the_pages_show_commands():
    counts = {path.name: len(shown_commands(path)) for path in DOCS}
    assert counts["README.md"] >= 6, counts
    assert sum(counts.values()) >= 60, counts


def test_every_shown_command_and_flag_exists():
    found = [problem for path in DOCS for shown in shown_commands(path)
             for problem in problems(shown)]
    assert not found, "commands in the docs that their --help does not know:\n" + "\n".join(found)


def test_a_learners_flags_are_checked_against_its_own_help():
    ok = Shown("x.md:1", "python -m sdrl.train --algo sac --sac.q-lr 1e-3")
    assert problems(ok) == []
    wrong = Shown("x.md:2", "python -m sdrl.train --algo ppo --eta 0.5")
    (problem,) = problems(wrong)
    assert "--eta is not in `sdrl.train --algo ppo --help`" in problem


def test_a_wrong_flag_is_reported_with_file_line_and_command():
    shown = Shown("README.md:7", "python -m planners solve --map M.map --frobnicate 3")
    assert problems(shown) == [
        "README.md:7: `python -m planners solve --map M.map --frobnicate 3`: "
        "--frobnicate is not in `planners solve --help`"]
    assert problems(Shown("docs/x.md:1", "python -m sdrl.nowhere --seed 1")) == [
        "docs/x.md:1: `python -m sdrl.nowhere --seed 1`: no module sdrl.nowhere"]


def test_commands_are_read_from_blocks_continuations_and_spans():
    page = ("run `python -m planners solve --agents 2` or `--seed`\n"
            "```bash\npython tools/bench.py planners --scens 1 \\\n    --time-limit 10"
            "   # quick\n```\n```python\nsubprocess.run('python -m x --y')\n```\n")
    found = commands_in_markdown(page, "page.md")
    assert [str(shown) for shown in found] == [
        "page.md:1: `python -m planners solve --agents 2`",
        "page.md:3: `python tools/bench.py planners --scens 1 --time-limit 10`"]


HEADLINES = {"paper-headline": REPO / "docs" / "results" / "paper-headline.md",
             "generalisation-headline": REPO / "docs" / "results" / "generalisation-headline.md"}
"""README blocks and the generated files they copy (``examples/reproduce_paper.py
--republish`` and ``examples/generalisation.py --headline`` write them)."""


def readme_block(readme: str, name: str) -> str:
    """The text between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``."""
    begin, end = f"<!-- {name}:begin -->\n", f"<!-- {name}:end -->"
    assert begin in readme and end in readme, f"README.md lacks the {name} markers"
    return readme[readme.index(begin) + len(begin):readme.index(end)]


def test_the_readme_headlines_are_the_generated_ones():
    readme = (REPO / "README.md").read_text()
    for name, path in HEADLINES.items():
        assert readme_block(readme, name).strip() == path.read_text().strip(), (
            f"README.md's {name} block differs from {path.relative_to(REPO)}: paste the "
            "regenerated file between its markers")
