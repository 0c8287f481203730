"""The sdrl commands never overwrite or delete what they did not write: ``sdrl.compare``'s
leftover run folders and ``summary.md``, ``sdrl.train --rrd``, a finished run whose
checkpoints were removed."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from sdrl.compare import CompareConfig, _store_run, run_config
from sdrl.compare import main as compare_main
from sdrl.errors import SdrlError
from sdrl.train import main as train_main
from sdrl.training.config import TrainConfig, to_dict

TINY = ["--algo", "ppo", "--scenario", "simple-fixed", "--num-envs", "4", "--ppo.num-steps",
        "64", "--total-steps", "256", "--eval.episodes", "1", "--eval.no-optimality-gap",
        "--torch-threads", "1"]
COMPARE = ["--scenario", "simple-fixed", "--algos", "ppo", "--seeds", "1", "--total-steps",
           "256", "--window", "5", "--no-show-progress", "--train-args",
           "--num-envs 4 --ppo.num-steps 64 --eval.episodes 1 --eval.no-optimality-gap"]


def compare_config(out: Path) -> CompareConfig:
    return CompareConfig(scenario="simple-fixed", algos=("ppo",), seeds=1, total_steps=256,
                         out=out, train_args="--num-envs 4 --ppo.num-steps 64 "
                         "--eval.episodes 1 --eval.no-optimality-gap")


def refused(code: int, capsys: pytest.CaptureFixture[str], *words: str) -> None:
    assert code == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and all(w in error for w in words), error


def test_compare_keeps_a_run_folder_it_did_not_write(tmp_path, capsys) -> None:
    mine = tmp_path / "runs" / "ppo-seed1" / "notes.txt"
    mine.parent.mkdir(parents=True)
    mine.write_text("my notes")
    refused(compare_main([*COMPARE, "--out", str(tmp_path)]), capsys, str(mine.parent),
            "move")
    assert mine.read_text() == "my notes"


def test_compare_keeps_another_runs_folder_in_a_runs_place(tmp_path, capsys) -> None:
    other = replace(run_config(compare_config(tmp_path), "ppo", 1), seed=2)
    folder = tmp_path / "runs" / "ppo-seed1"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps(to_dict(other)))
    refused(compare_main([*COMPARE, "--out", str(tmp_path)]), capsys, "seed 2")
    assert json.loads((folder / "config.json").read_text())["seed"] == 2


@pytest.mark.parametrize("name", ["summary.md", "compare.rrd", "figures/all.png"])
def test_compare_keeps_outputs_it_did_not_write(name, tmp_path, capsys) -> None:
    mine = tmp_path / name
    mine.parent.mkdir(exist_ok=True)
    mine.write_text("my own\n")
    refused(compare_main([*COMPARE, "--out", str(tmp_path)]), capsys, name)
    assert mine.read_text() == "my own\n"
    assert not (tmp_path / "runs").exists()  # refused before any training


@pytest.mark.slow
def test_compare_restarts_its_own_leftover_and_rewrites_its_own_summary(tmp_path) -> None:
    folder = tmp_path / "runs" / "ppo-seed1"
    folder.mkdir(parents=True)  # a run of this grid killed before its first checkpoint
    (folder / "config.json").write_text(json.dumps(to_dict(
        run_config(compare_config(tmp_path), "ppo", 1))))
    assert compare_main([*COMPARE, "--out", str(tmp_path)]) == 0
    assert (folder / "summary.json").is_file()
    (folder / "summary.json").unlink()  # train it again: the summary.md is compare's own
    assert compare_main([*COMPARE, "--out", str(tmp_path)]) == 0
    summary = tmp_path / "summary.md"
    assert "| ppo |" in summary.read_text()
    summary.write_text(summary.read_text() + "My notes on the table.\n")  # now the user's
    assert compare_main([*COMPARE, "--out", str(tmp_path)]) == 2
    assert summary.read_text().endswith("My notes on the table.\n")


def test_a_ray_result_never_replaces_a_foreign_folder(tmp_path) -> None:
    config = compare_config(tmp_path)
    folder = config.run_dir("ppo", 1)
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("my notes")
    result = {"code": 0, "log": "", "files": {"config.json": b"{}", "summary.json": b"{}"}}
    with pytest.raises(SdrlError, match="move"):
        _store_run(config, "ppo", 1, result)
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt"]
    assert sorted(p.name for p in folder.parent.iterdir()) == ["ppo-seed1"]  # no staging left
    (folder / "notes.txt").unlink()  # an empty folder holds nothing to lose
    assert _store_run(config, "ppo", 1, result) == 0
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "summary.json"]


def test_train_refuses_an_existing_rrd(tmp_path) -> None:
    rrd = tmp_path / "mine.rrd"
    rrd.write_bytes(b"someone's recording")
    done = subprocess.run([sys.executable, "-m", "sdrl.train", *TINY, "--out",
                           str(tmp_path / "run"), "--rrd", str(rrd)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert f"--rrd {rrd} exists" in done.stderr
    assert rrd.read_bytes() == b"someone's recording"
    assert not (tmp_path / "run" / "metrics.csv").exists()


@pytest.mark.parametrize("resume", [False, True])
def test_a_finished_run_without_checkpoints_is_not_replaced(tmp_path, capsys, resume) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text(json.dumps(to_dict(TrainConfig(
        algo="ppo", scenario="simple-fixed", total_steps=256, num_envs=4, out=out))))
    (out / "summary.json").write_text('{"completion_rate": 1.0}')
    flags = ["--out", str(out), "--resume"] if resume else [*TINY, "--out", str(out)]
    refused(train_main(flags), capsys, "finished run")
    assert (out / "summary.json").read_text() == '{"completion_rate": 1.0}'
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "summary.json"]
