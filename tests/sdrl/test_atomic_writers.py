"""Every file the project writes goes through :mod:`warehouse.atomic`: one temporary name per
writer (two threads never share one), nothing left behind by a failed write (issue 24, 7)."""

from __future__ import annotations

import re
import threading
from pathlib import Path

import pytest
import torch

from sdrl.nn.networks import Actor
from sdrl.training.checkpoint import Checkpoint, RunProgress, load_checkpoint, save_checkpoint
from sdrl.training.config import TrainConfig
from warehouse.atomic import write_atomic

REPO = Path(__file__).resolve().parents[2]


def test_no_writer_renames_files_of_its_own():
    found = [f"{path.relative_to(REPO)}:{number}"
             for package in ("warehouse", "planners", "sdrl")
             for path in sorted((REPO / package).rglob("*.py"))
             if path != REPO / "warehouse" / "atomic.py"
             for number, line in enumerate(path.read_text().splitlines(), 1)
             if re.search(r"os\.replace\(|def write_atomic\b", line)]
    assert not found, "write through warehouse.atomic instead:\n" + "\n".join(found)


def test_two_threads_writing_one_summary_both_succeed_with_one_whole_content(tmp_path):
    path = tmp_path / "summary.json"
    contents = ["[" + ",".join([str(k)] * 200_000) + "]" for k in (1, 2)]
    errors: list[OSError] = []

    def write(text: str, start: threading.Barrier) -> None:
        start.wait()
        try:
            write_atomic(path, text)
        except OSError as exc:
            errors.append(exc)

    for _ in range(20):
        start = threading.Barrier(2)
        threads = [threading.Thread(target=write, args=(text, start)) for text in contents]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert not errors
        assert path.read_text() in contents
        assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def small_checkpoint(learner: dict | None = None) -> Checkpoint:
    """An untrained PPO policy's checkpoint (no training needed to test its file)."""
    config = TrainConfig(algo="ppo")
    actor = Actor(8, (4,), torch.Generator().manual_seed(0))
    return Checkpoint(config=config, global_step=0, policy=actor.payload(),
                      progress=RunProgress(), learner=learner)


def test_a_checkpoint_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "latest.pt"
    save_checkpoint(small_checkpoint(), path)
    old = path.read_bytes()
    with pytest.raises(Exception, match="pickle"):  # torch.save cannot store a function
        save_checkpoint(small_checkpoint(learner={"algorithm": lambda: None}), path)
    assert path.read_bytes() == old
    assert [p.name for p in tmp_path.iterdir()] == ["latest.pt"]
    assert load_checkpoint(path).global_step == 0
