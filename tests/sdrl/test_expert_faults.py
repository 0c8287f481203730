"""Expert data under faults and forgery: locks that cannot block, a cache that never waits
without limit, forged attempts, overwrites with no gap, bounded sizes, reference scores and
a planted entry point."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import h5py
import minari
import numpy as np
import pytest

from sdrl.errors import DataError, GenerationError
from sdrl.experts.cache import ensure_expert_dataset
from sdrl.experts.data import load_expert_transitions
from sdrl.experts.episode import Attempt, plan_and_replay
from sdrl.experts.generate import Backend, generate, max_workers
from sdrl.experts.minari_io import minari_root, write_dataset
from sdrl.experts.partial import PartialRun
from sdrl.experts.scores import RANDOM_EPISODES, RANDOM_SEED, ReferenceScores
from sdrl.experts.spec import MAX_EPISODES, ExpertSpec
from sdrl.gen_experts import main as gen_main
from warehouse.actions import NUM_ACTIONS
from warehouse.spec import EnvSpec

SIMPLE = ExpertSpec(env=EnvSpec("simple-fixed"), episodes=2)
LOCK = Path(".partial") / "warehouse__simple-fixed-cbs-v0.lock"
CACHE_KEY = SIMPLE.cache_key()


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A DATA_DIR holding the SIMPLE dataset, generated without faults."""
    out = tmp_path_factory.mktemp("clean")
    generate(SIMPLE, out, show_progress=False)
    return out


def same_dataset(a: Path, b: Path) -> bool:
    left, right = (load_expert_transitions(d / SIMPLE.dataset_id) for d in (a, b))
    return bool(np.array_equal(left.observations, right.observations)
                and np.array_equal(left.actions, right.actions))


@pytest.mark.parametrize("content", ["", "live"], ids=["empty", "live-unrelated-pid"])
def test_a_lock_file_nobody_holds_does_not_block(tmp_path, clean, content):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / LOCK).parent.mkdir()
        (tmp_path / LOCK).write_text(content and json.dumps(
            {"pid": sleeper.pid, "host": socket.gethostname()}))
        generate(SIMPLE, tmp_path, show_progress=False)
    finally:
        sleeper.kill()
        sleeper.wait()
    assert same_dataset(tmp_path, clean)


def test_the_cache_does_not_wait_on_an_empty_lock(tmp_path):
    lock = tmp_path / CACHE_KEY / LOCK
    lock.parent.mkdir(parents=True)
    lock.write_text("")  # what a kill between create and write left
    code = ("import sys; from pathlib import Path; from warehouse.spec import EnvSpec; "
            "from sdrl.experts.cache import ensure_expert_dataset; "
            "print(ensure_expert_dataset(EnvSpec('simple-fixed'), episodes=2, "
            f"cache_dir=Path({str(tmp_path)!r}), show_progress=False))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert Path(result.stdout.strip(), "summary.json").is_file()


def test_the_cache_waits_for_a_live_generator_a_bounded_time(tmp_path, capsys):
    lock = tmp_path / CACHE_KEY / LOCK
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; "
         "from sdrl.common.locks import FolderLock; "
         f"held = FolderLock(Path({str(lock)!r}), 'another generator'); held.acquire(); "
         "print('held', flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        began = time.monotonic()
        with pytest.raises(GenerationError, match=f"gave up after waiting .*pid {holder.pid}"):
            ensure_expert_dataset(EnvSpec("simple-fixed"), episodes=2, cache_dir=tmp_path,
                                  show_progress=False, wait_s=2.0)
        assert time.monotonic() - began < 10
    finally:
        holder.kill()
        holder.wait()
    assert "waiting (0 of at most 2 s, 0 attempts written so far)" in capsys.readouterr().err
    ensure_expert_dataset(EnvSpec("simple-fixed"), episodes=2, cache_dir=tmp_path,
                          show_progress=False)  # the holder is gone: its lock with it


def nan_observation(attempt: Attempt) -> None:
    attempt.arrays["observations"][1, 0, 0] = np.nan


def other_reward(attempt: Attempt) -> None:
    attempt.arrays["rewards"][0] += 1.0


def other_seed(attempt: Attempt) -> None:
    attempt.meta["seed"] += 1


@pytest.mark.parametrize("forge", [nan_observation, other_reward, other_seed])
def test_a_forged_attempt_file_is_verified_and_redone(tmp_path, clean, forge, capsys):
    with PartialRun(tmp_path, SIMPLE, overwrite=False) as partial:
        for index in (0, 1):
            attempt = plan_and_replay(SIMPLE, index, SIMPLE.attempt_seed(index), {})
            if index == 0:
                forge(attempt)  # then saved with a valid CRC, as a forger would
            partial.save(attempt)
        path = partial.path(0)
    generate(SIMPLE, tmp_path, show_progress=False)
    assert f"{path} fails verification" in capsys.readouterr().err
    assert same_dataset(tmp_path, clean)


def test_an_overwrite_never_leaves_a_moment_without_the_dataset(tmp_path, clean):
    out = Path(shutil.copytree(clean, tmp_path / "out"))
    target = out / SIMPLE.dataset_id
    stop = tmp_path / "stop"
    poller = subprocess.Popen(
        [sys.executable, "-c", "import os, sys; target, stop = sys.argv[1:]; "
         "seen = missing = 0\n"
         "while not os.path.exists(stop):\n"
         "    seen += 1; missing += not os.path.exists(target)\n"
         "print(seen, missing)", str(target / "data" / "metadata.json"), str(stop)],
        stdout=subprocess.PIPE, text=True)
    episodes = [plan_and_replay(SIMPLE, i, SIMPLE.attempt_seed(i), {}) for i in (0, 1)]
    try:
        for round_ in range(8):
            write_dataset(SIMPLE, episodes, target, metadata={"round": round_}, summary={},
                          scores=ReferenceScores(expert=1.0, random=0.0))
    finally:
        stop.write_text("")
        seen, missing = map(int, poller.communicate(timeout=30)[0].split())
    assert seen > 1000 and missing == 0
    with minari_root(out):
        assert minari.load_dataset(SIMPLE.dataset_id).storage.metadata["round"] == 7
    assert same_dataset(out, clean)
    assert not [p.name for p in (out / ".partial").iterdir() if p.name.startswith("build-")]


@pytest.mark.parametrize(("make", "message"), [
    (lambda: ExpertSpec(env=EnvSpec("simple-fixed"), episodes=MAX_EPISODES + 1),
     "--episodes must be in 1..300,000"),
    (lambda: ExpertSpec(env=EnvSpec("simple-fixed"), episodes=2, seed=2**64 // 10**6 + 1),
     "--seed must be in 0..18446744073709 so that every attempt's env reset seed"),
    (lambda: ExpertSpec(env=EnvSpec("simple-fixed"), time_limit=1e7),
     r"--time-limit must be a number in \[0, 1e\+06\]"),
    (lambda: Backend(workers=max_workers() + 1), "--workers must be in 1.."),
    (lambda: Backend("ray", batch=10**6), "--batch-size must be in 1..10,000"),
], ids=["episodes", "seed", "time-limit", "workers", "batch-size"])
def test_sizes_are_bounded_before_any_work(make, message):
    with pytest.raises(GenerationError, match=message):
        make()


def test_the_largest_seed_still_writes_a_dataset_and_one_more_is_one_line(tmp_path, capsys):
    largest = (2**64 - 1 - 22) // 10**6  # one episode: 23 attempts
    args = ["--scenario", "simple-fixed", "--episodes", "1", "--quiet", "--out", str(tmp_path)]
    assert gen_main([*args, "--seed", str(largest + 1)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--seed must be in 0..{largest} " in err
    assert gen_main([*args, "--seed", str(largest)]) == 0


@pytest.mark.parametrize(("key", "value"), [("total_episodes", 10**13), ("total_steps", 10**15),
                                            ("total_episodes", "2"), ("total_episodes", 3)])
def test_a_forged_dataset_count_is_refused_not_allocated(tmp_path, clean, key, value):
    out = Path(shutil.copytree(clean, tmp_path / "out"))
    meta_path = out / SIMPLE.dataset_id / "data" / "metadata.json"
    meta = json.loads(meta_path.read_text())
    meta[key] = value
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(DataError, match="claims .* holds 2 episodes"):
        load_expert_transitions(out / SIMPLE.dataset_id)


def random_mean_return(spec: ExpertSpec, seeds: list[int]) -> float:
    """The documented random reference: RANDOM_EPISODES episodes on the dataset's seeds."""
    env = spec.env.make()
    rng = np.random.default_rng(RANDOM_SEED)
    returns = []
    for k in range(RANDOM_EPISODES):
        env.reset(seed=seeds[k % len(seeds)])
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(
                rng.integers(0, NUM_ACTIONS, size=env.n_vehicles))
            total, done = total + reward, terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def test_normalized_scores_are_one_for_the_planner_and_zero_for_random(tmp_path):
    spec = ExpertSpec(env=EnvSpec("dynamic"), episodes=3)
    generate(spec, tmp_path, show_progress=False)
    with minari_root(tmp_path):
        data = minari.load_dataset(spec.dataset_id)
        episodes = list(data.iterate_episodes())
        seeds = [int(m["seed"]) for m in data.storage.get_episode_metadata(range(3))]
        planner = float(np.mean([e.rewards.sum() for e in episodes]))
        random = random_mean_return(spec, seeds)
        assert random < planner
        np.testing.assert_allclose(
            minari.get_normalized_score(data, np.array([planner, random])), [1.0, 0.0],
            atol=1e-9)
        assert data.storage.metadata["num_episodes_average_score"] == RANDOM_EPISODES


def test_a_planted_entry_point_is_never_run_by_the_loader(tmp_path, clean):
    out = Path(shutil.copytree(clean, tmp_path / "out"))
    meta_path = out / SIMPLE.dataset_id / "data" / "metadata.json"
    meta = json.loads(meta_path.read_text())
    planted = tmp_path / "planted-entry-point-ran"
    for key in ("env_spec", "eval_env_spec"):
        env_spec = json.loads(meta[key])
        env_spec.update(entry_point="builtins:open", kwargs={"file": str(planted), "mode": "w"})
        meta[key] = json.dumps(env_spec)
    meta_path.write_text(json.dumps(meta))
    experts = load_expert_transitions(out / SIMPLE.dataset_id)
    assert len(experts) > 0 and experts.env == SIMPLE.env
    assert not planted.exists()
    with h5py.File(out / SIMPLE.dataset_id / "data" / "main_data.hdf5") as file:
        assert len(file) == 2  # the data itself was read, only the entry point ignored
    assert os.listdir(tmp_path) == ["out"]


def test_only_attempts_this_run_wrote_unchanged_skip_the_second_replay(tmp_path):
    attempt = plan_and_replay(SIMPLE, 0, SIMPLE.attempt_seed(0), {})
    with PartialRun(tmp_path, SIMPLE, overwrite=False) as partial:
        partial.save(attempt)
        assert partial.replayed_here(0)
        data = partial.path(0).read_bytes()
        partial.path(0).write_bytes(data + b"\0")  # changed after this run wrote it
        assert not partial.replayed_here(0)
        partial.path(0).write_bytes(data)
    with PartialRun(tmp_path, SIMPLE, overwrite=False) as later:  # a resumed run
        assert later.finished().keys() == {0} and not later.replayed_here(0)
