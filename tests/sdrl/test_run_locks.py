"""One writer per run directory: two trainers, a ``--resume`` of a running run, an evaluation
into it and two comparisons on one ``--out`` are refused in one line (real subprocesses)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sdrl.common.locks import FolderLock
from sdrl.compare import COMPARE_LOCK
from sdrl.evaluate import main as evaluate_main

FLAGS = ["--algo", "ppo", "--scenario", "simple-fixed", "--num-envs", "4",
         "--ppo.num-steps", "64", "--eval.episodes", "2", "--eval.no-optimality-gap",
         "--torch-threads", "1"]
BUSY = "is using this folder"


def trainer(*args: str) -> subprocess.Popen:
    # no progress bar: a long run's bar would fill the pipe nobody reads while it trains
    return subprocess.Popen([sys.executable, "-m", "sdrl.train", *FLAGS, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "TQDM_DISABLE": "1"})


def wait_for(path: Path, process: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert path.exists(), f"{path} never appeared"


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr[-2000:]
    return lines[0]


@pytest.mark.slow
def test_two_trainers_on_one_out_one_runs_and_the_other_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "run"
    first, second = (trainer("--total-steps", "2048", "--out", str(out)) for _ in range(2))
    results = [(p, *p.communicate(timeout=300)) for p in (first, second)]
    codes = sorted(p.returncode for p, _, _ in results)
    assert codes == [0, 2], [err[-2000:] for _, _, err in results]
    refused = one_line(next(err for p, _, err in results if p.returncode == 2))
    # Usually the lock refuses it; on a loaded machine the second may start after the first
    # finished, and then the finished run refuses it: either way one run wrote the folder.
    assert BUSY in refused or "already holds a run" in refused, refused
    with (out / "metrics.csv").open() as handle:
        rows = list(csv.reader(handle))
    steps = [int(row[0]) for row in rows[1:]]
    assert rows[0][0] == "global_step" and steps == sorted(steps), "two writers' rows mixed"
    assert json.loads((out / "summary.json").read_text())["global_step"] >= 2048


@pytest.mark.slow
def test_resume_of_a_running_run_is_refused_and_a_killed_run_resumes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    running = trainer("--total-steps", "200000", "--checkpoint-every", "512", "--out", str(out))
    try:
        wait_for(out / "checkpoints" / "latest.pt", running)
        resumed = subprocess.run([sys.executable, "-m", "sdrl.train", "--out", str(out),
                                  "--resume"], capture_output=True, text=True, timeout=120)
        assert resumed.returncode == 2 and BUSY in one_line(resumed.stderr)
        assert f"pid {running.pid}" in resumed.stderr
        # an evaluation writing its summary into the running run is refused as well
        assert evaluate_main([str(out / "checkpoints" / "latest.pt"), "--eval.episodes", "1",
                              "--summary", str(out / "summary.json")]) == 2
        assert not (out / "summary.json").exists()
    finally:
        os.kill(running.pid, signal.SIGKILL)  # kill -9 releases the lock with the process
        running.communicate()
    # the resume takes the lock the killed trainer held (its budget is long: stop it then)
    resumed = trainer("--out", str(out), "--resume")
    lock = FolderLock(out / ".lock", "a trainer")  # read its holder note, never taken
    deadline = time.monotonic() + 120
    while lock.holder().get("pid") != resumed.pid and resumed.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    resumed.send_signal(signal.SIGINT)
    _, err = resumed.communicate(timeout=120)
    assert BUSY not in err and "interrupted" in err, err[-2000:]


COMPARE = ["--scenario", "simple-fixed", "--algos", "ppo", "--seeds", "1", "--total-steps",
           "200000", "--no-show-progress", "--train-args",
           "--num-envs 4 --ppo.num-steps 64 --eval.episodes 1 --eval.no-optimality-gap"]


@pytest.mark.slow
def test_a_second_compare_on_one_out_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "compare"
    command = [sys.executable, "-m", "sdrl.compare", *COMPARE, "--out", str(out)]
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)  # its own group: the trainer goes with it
    try:
        # its trainer runs under it: the run's own lock is not the driver's
        wait_for(out / "runs" / "ppo-seed1" / ".lock.holder", first)
        second = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and BUSY in one_line(second.stderr)
        assert COMPARE_LOCK in second.stderr  # the driver's lock, not its trainer's
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
