"""The sdrl commands survive abuse: damaged checkpoints and datasets, two generators on one
folder, foreign directories, busy ports, bad numbers; each a one-line error (exit 2) that
leaves the user's files as they were."""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import minari
import numpy as np
import pytest
import torch

from sdrl.compare import main as compare_main
from sdrl.errors import DataError, PartialLocked, TrainConfigError
from sdrl.evaluate import main as evaluate_main
from sdrl.experts.data import load_expert_transitions, resolve_dataset
from sdrl.experts.episode import plan_and_replay
from sdrl.experts.generate import generate
from sdrl.experts.minari_io import minari_root
from sdrl.experts.partial import PartialRun
from sdrl.experts.spec import ExpertSpec, safe_name
from sdrl.gen_experts import main as gen_main
from sdrl.replay import main as replay_main
from sdrl.reporting.webview import check_ports
from sdrl.train import main as train_main
from sdrl.training.checkpoint import state_digest
from warehouse.spec import EnvSpec

LAYOUT = Path(__file__).resolve().parents[2] / "warehouse" / "layouts" / "simple-fixed.yaml"
SIMPLE = ExpertSpec(env=EnvSpec("simple-fixed"), episodes=2)
FLEET = ExpertSpec(env=EnvSpec("dynamic", options={"n_vehicles": 3, "n_cargo": 3,
                                                   "randomize": True}), episodes=2)


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.fixture
def run(trained_run: Path, tmp_path: Path) -> Path:
    """A copy of the shared finished run, free to damage."""
    return Path(shutil.copytree(trained_run, tmp_path / "run"))


def rewrite(path: Path, change: Callable[[dict], object]) -> None:
    """Load a checkpoint, change it, save it with a matching digest (damage the digest
    would not catch, so the other checks must)."""
    state = torch.load(path, weights_only=True)
    state.pop("digest")
    change(state)
    torch.save({**state, "digest": state_digest(state)}, path)


def set_first_agent_weight(state: dict) -> None:
    agent = state["learner"]["algorithm"]["ppo"]["agent"]
    agent[next(iter(agent))] = torch.zeros(3, 3)


@pytest.mark.parametrize(("damage", "message"), [
    (lambda ckpt: shutil.copy(ckpt.with_name("best.pt"), ckpt), "no learner or env state"),
    (lambda ckpt: torch.save({"format": 2}, ckpt), "no config, global_step, policy, progress"),
    (lambda ckpt: torch.save({"format": 1}, ckpt), "not an sdrl checkpoint"),
    (lambda ckpt: rewrite(ckpt, set_first_agent_weight), "does not fit this ppo run"),
    (lambda ckpt: rewrite(ckpt, lambda s: s["config"].update(seed=9)), "belongs to another run"),
], ids=["best.pt", "format-only", "old-format", "wrong-shape", "another-run"])
def test_resume_checks_the_checkpoint_before_it_touches_the_csvs(run, damage, message, capsys):
    before = {name: (run / name).read_bytes() for name in ("metrics.csv", "losses.csv")}
    damage(run / "checkpoints" / "latest.pt")
    assert train_main(["--out", str(run), "--resume"]) == 2
    assert message in one_line_error(capsys)
    assert {name: (run / name).read_bytes() for name in before} == before


def test_damaged_or_nan_checkpoints_do_not_evaluate(run, capsys):
    best = run / "checkpoints" / "best.pt"
    flags = ["--eval.episodes", "1", "--eval.no-optimality-gap"]
    data = bytearray(best.read_bytes())
    data[len(data) // 16] ^= 0x01  # inside the first weight matrix: torch.load takes it
    flipped = best.with_name("flipped.pt")
    flipped.write_bytes(data)
    assert evaluate_main([str(flipped), *flags]) == 2
    assert "SHA-256 digest" in one_line_error(capsys)
    rewrite(best, lambda s: s["policy"]["state"]["net.0.weight"].fill_(float("nan")))
    assert evaluate_main([str(best), *flags]) == 2
    assert "non-finite policy weights (net.0.weight)" in one_line_error(capsys)
    rewrite(best, lambda s: s["policy"]["state"].update({"net.0.weight": torch.zeros(2, 2)}))
    assert evaluate_main([str(best), *flags]) == 2
    assert "the policy does not fit its network" in one_line_error(capsys)


def test_a_fresh_run_refuses_a_directory_of_other_files(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    for name in ("config.json", "metrics.csv", "summary.json"):
        (mine / name).write_text('{"my": "own"}')
    assert train_main(["--algo", "ppo", "--scenario", "simple-fixed", "--out", str(mine)]) == 2
    assert "not an sdrl run (no config.json of ours)" in one_line_error(capsys)
    assert all((mine / n).read_text() == '{"my": "own"}' for n in ("config.json", "metrics.csv"))
    assert sorted(p.name for p in mine.iterdir()) == ["config.json", "metrics.csv",
                                                     "summary.json"]


def test_a_live_lock_stops_a_second_generator_and_a_dead_ones_is_taken_over(tmp_path, capsys):
    lock = tmp_path / ".partial" / "warehouse__simple-fixed-cbs-v0.lock"
    hold = ("import sys, time; from sdrl.common.locks import FolderLock; "
            "lock = FolderLock(sys.argv[1], 'another generator'); lock.acquire(); "
            "print('held', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", hold, str(lock)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        holder_name = re.escape(f"pid {holder.pid} on {socket.gethostname()}")
        with pytest.raises(PartialLocked, match=holder_name):
            generate(SIMPLE, tmp_path, show_progress=False)
        assert gen_main(["--scenario", "simple-fixed", "--episodes", "2", "--out",
                         str(tmp_path), "--quiet"]) == 2
        assert f"another generator (pid {holder.pid}" in one_line_error(capsys)
    finally:
        holder.kill()  # kill -9: the kernel drops its lock, its note stays behind
        holder.wait()
    generate(SIMPLE, tmp_path, show_progress=False)
    assert f"took over the lock {lock} left by pid {holder.pid}" in capsys.readouterr().err
    assert (tmp_path / SIMPLE.dataset_id / "summary.json").is_file()


def test_a_damaged_attempt_file_is_planned_again(tmp_path, capsys):
    generate(SIMPLE, tmp_path / "clean", show_progress=False)
    out = tmp_path / "damaged"
    with PartialRun(out, SIMPLE, overwrite=False) as partial:
        for index in (0, 1):
            partial.save(plan_and_replay(SIMPLE, index, SIMPLE.attempt_seed(index), {}))
        (partial.root / "attempt-0000002.npz.left-by-a-kill.tmp").write_bytes(b"PK")
        path = partial.path(0)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # a bad CRC: the file made every rerun fail before
    path.write_bytes(data)
    generate(SIMPLE, out, show_progress=False)
    assert f"{path} is damaged" in capsys.readouterr().err
    clean, redone = (load_expert_transitions(d / SIMPLE.dataset_id)
                     for d in (tmp_path / "clean", out))
    np.testing.assert_array_equal(clean.observations, redone.observations)
    np.testing.assert_array_equal(clean.actions, redone.actions)


@pytest.fixture(scope="module")
def fleet_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A Minari dataset of two 3-vehicle episodes."""
    out = tmp_path_factory.mktemp("fleet")
    generate(FLEET, out, show_progress=False)
    return out


@pytest.mark.parametrize(("key", "value", "message"), [
    ("observations", np.nan, "observations are not all finite"),
    ("actions", 7, "actions must be integers in 0..4, found [7]"),
    ("actions", 99, "found [99]"),
])
def test_corrupted_datasets_are_refused(fleet_data, tmp_path, key, value, message, capsys):
    bad = Path(shutil.copytree(fleet_data, tmp_path / "bad")) / FLEET.dataset_id
    with h5py.File(bad / "data" / "main_data.hdf5", "r+") as file:
        file[f"episode_1/{key}"][1, 2] = value
    with pytest.raises(DataError, match="episode 1 of"):
        load_expert_transitions(bad)
    out = tmp_path / "run"
    assert train_main(["--algo", "bc", "--scenario", "dynamic", "--experts", str(bad),
                       "--out", str(out)]) == 2
    assert message in one_line_error(capsys)
    assert not out.exists()


def test_per_vehicle_rewards_round_trip_through_minari(fleet_data):
    with minari_root(fleet_data):
        episodes = list(minari.load_dataset(FLEET.dataset_id).iterate_episodes())
    experts = load_expert_transitions(fleet_data / FLEET.dataset_id)
    rows = []
    for episode in episodes:
        steps, n = episode.actions.shape
        per_vehicle = episode.infos["vehicle_rewards"]
        assert n == 3 and episode.observations.shape[:2] == (steps + 1, 3)
        assert per_vehicle.shape == (steps + 1, 3) and not per_vehicle[0].any()
        np.testing.assert_allclose(per_vehicle[1:].mean(axis=1), episode.rewards)
        rows.append(per_vehicle[1:].reshape(-1))
    assert experts.rewards is not None
    np.testing.assert_allclose(experts.rewards, np.concatenate(rows))


def test_experts_are_found_by_dataset_id(fleet_data, tmp_path, monkeypatch):
    monkeypatch.setenv("SDRL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(fleet_data))
    assert resolve_dataset(FLEET.dataset_id) == fleet_data / FLEET.dataset_id
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "none"))
    cached = tmp_path / "cache" / "experts" / "0123abcd" / FLEET.dataset_id
    shutil.copytree(fleet_data / FLEET.dataset_id, cached)
    assert resolve_dataset(FLEET.dataset_id) == cached
    with pytest.raises(DataError, match="under .*none .*MINARI_DATASETS_PATH.* or .*cache"):
        resolve_dataset("warehouse/nothing-cbs-v0")


def test_a_layout_name_minari_refuses_gets_a_safe_dataset_id(tmp_path):
    layout = tmp_path / "my hall ä.v2.yaml"
    shutil.copy(LAYOUT, layout)
    assert safe_name("simple-fixed") == "simple-fixed"
    assert safe_name(layout.stem).startswith("my-hall-a-v2-")
    assert safe_name("hall 2") != safe_name("hall-2")
    assert gen_main(["--layout", str(layout), "--episodes", "1", "--out", str(tmp_path / "d"),
                     "--quiet"]) == 0
    (dataset,) = (tmp_path / "d" / "warehouse").iterdir()
    assert dataset.name.startswith("my-hall-a-v2-") and len(load_expert_transitions(dataset))


@pytest.mark.parametrize(("ports", "message"), [
    ((-1, 9876), "--web-port must be in 1..65535, got -1"),
    ((9090, 70000), "--grpc-port must be in 1..65535, got 70000"),
    ((9100, 9100), "must differ"),
])
def test_bad_viewer_ports_are_refused(ports, message):
    with pytest.raises(TrainConfigError, match=message):
        check_ports(*ports)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_replay_web_refuses_a_busy_port_and_its_server_dies_with_it(trained_run, tmp_path,
                                                                    capsys):
    best = str(trained_run / "checkpoints" / "best.pt")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert replay_main([best, "--episodes", "1", "--rrd", str(tmp_path / "a.rrd"), "--web",
                            "--web-port", str(port), "--grpc-port", str(_free_port())]) == 2
        assert f"127.0.0.1:{port} is taken" in one_line_error(capsys)
    assert not (tmp_path / "a.rrd").exists()  # refused before the recording

    web, grpc = _free_port(), _free_port()
    cli = subprocess.Popen(
        [sys.executable, "-m", "sdrl.replay", best, "--episodes", "1", "--rrd",
         str(tmp_path / "b.rrd"), "--web", "--web-port", str(web), "--grpc-port", str(grpc)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert cli.stdout is not None
    assert any(line.startswith("serving at ") for line in cli.stdout)
    os.kill(cli.pid, signal.SIGKILL)  # no chance to stop its server
    cli.wait()
    deadline = time.monotonic() + 10
    while True:
        try:
            check_ports(web, grpc)
            break
        except TrainConfigError:
            assert time.monotonic() < deadline, "the viewer server outlived its replay"
            time.sleep(0.1)


@pytest.mark.parametrize(("command", "args", "message"), [
    (gen_main, ["--seed", "-1", "--out", "{tmp}"], "--seed must be in 0.."),
    (train_main, ["--seed", "-1"], "--seed must be >= 0"),
    (train_main, ["--ppo.learning-rate", "-1"], "--ppo.learning-rate must be > 0"),
    (train_main, ["--algo", "sac", "--sac.q-lr", "nan"], "--sac.q-lr must be a finite number"),
    (train_main, ["--gail.learning-rate", "0"], "--gail.learning-rate must be > 0"),
    (train_main, ["--eval.seed", "-5"], "--eval.seed must be >= 0"),
    (train_main, ["--algo", "ppo", "--rrd", "{tmp}", "--out", "{tmp}/run"], "is a directory"),
    (evaluate_main, ["{best}", "--eval.seed", "-1"], "--eval.seed must be >= 0"),
    (evaluate_main, ["{best}", "--summary", "{tmp}"], "--summary {tmp} is a directory"),
    (replay_main, ["{best}", "--seed", "-1", "--rrd", "{tmp}/x.rrd"], "--seed must be >= 0"),
    (replay_main, ["{best}", "--rrd", "{tmp}"], "--rrd {tmp} is a directory"),
    (compare_main, ["--train-args", '--seed "1', "--out", "{tmp}"], "balance its quotes"),
])
def test_bad_numbers_and_paths_are_one_line_errors(command, args, message, trained_run,
                                                   tmp_path, capsys):
    values = {"tmp": str(tmp_path), "best": str(trained_run / "checkpoints" / "best.pt")}
    assert command([a.format(**values) for a in args]) == 2
    assert message.format(**values) in one_line_error(capsys)


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without a GPU")
def test_a_missing_gpu_is_a_one_line_error(tmp_path, capsys):
    assert train_main(["--device", "cuda", "--out", str(tmp_path / "run")]) == 2
    assert "--device cuda is not usable here" in one_line_error(capsys)
    assert not (tmp_path / "run").exists()
