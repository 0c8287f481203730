"""Every command line answers ``--help`` with exit status 0 and a usage line naming it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BENCHMARKS = ("env", "worlds", "planners", "sampling", "experts", "train", "ablation")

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
