"""``--backend ray`` on a local Ray instance: the local results, worker and driver faults."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from sdrl.experts.backends import ordered, ray_session
from sdrl.experts.data import load_expert_transitions
from sdrl.experts.generate import Backend, generate, plan_batch
from sdrl.experts.spec import ExpertSpec
from warehouse.spec import EnvSpec

REPO = Path(__file__).resolve().parents[2]
GEN = [sys.executable, str(REPO / "tools" / "gen_experts.py")]
SPEC = ExpertSpec(env=EnvSpec("dynamic"), episodes=120)
ARGS = ["--scenario", "dynamic", "--episodes", "120", "--quiet"]
DATASET = Path("warehouse") / "dynamic-cbs-v0"


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    generate(SPEC, out, show_progress=False)
    return out / DATASET


def assert_same_dataset(a: Path, b: Path) -> None:
    left, right = load_expert_transitions(a), load_expert_transitions(b)
    assert np.array_equal(left.observations, right.observations)
    assert np.array_equal(left.actions, right.actions)
    assert np.array_equal(left.dones, right.dones)


def kill_a_running_task(title: str, timeout: float) -> bool:
    """SIGKILL the first Ray worker seen executing ``title`` (its process title)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in psutil.process_iter(["pid", "cmdline"]):
            if title in " ".join(proc.info["cmdline"] or []):
                os.kill(proc.info["pid"], signal.SIGKILL)
                return True
        time.sleep(0.02)
    return False


def listening_addresses() -> set[str]:
    """The addresses this process and its descendants (Ray's servers) listen on."""
    me = psutil.Process()
    pids = {me.pid} | {child.pid for child in me.children(recursive=True)}
    return {c.laddr.ip for c in psutil.net_connections("inet")
            if c.status == psutil.CONN_LISTEN and c.pid in pids}


def test_the_local_ray_instance_listens_on_loopback_only():
    with ray_session(None) as ray:
        spec = ExpertSpec(env=EnvSpec("simple-fixed"), episodes=1)
        [attempts] = list(ordered(ray, plan_batch, [(spec, [0])]))
        addresses = listening_addresses()
        node_ip = ray.util.get_node_ip_address()
        gcs = ray.get_runtime_context().gcs_address
        nodes = {node["NodeManagerAddress"] for node in ray.nodes()}
    assert attempts[0].meta["kept"]
    assert node_ip == "127.0.0.1" and gcs.startswith("127.0.0.1:") and nodes == {"127.0.0.1"}
    assert addresses and addresses <= {"127.0.0.1", "::ffff:127.0.0.1", "::1"}, addresses


def test_ray_backend_writes_the_local_dataset(tmp_path, reference):
    summary = generate(SPEC, tmp_path, show_progress=False, backend=Backend("ray", batch=16))
    assert summary.episodes_kept == 120
    assert_same_dataset(tmp_path / DATASET, reference)


def test_a_worker_killed_mid_task_is_retried_and_nothing_is_lost(tmp_path, reference):
    driver = subprocess.Popen([*GEN, *ARGS, "--backend", "ray", "--batch-size", "30",
                               "--out", str(tmp_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        assert kill_a_running_task("ray::plan_batch", timeout=120), "no task seen running"
        _, err = driver.communicate(timeout=300)
    finally:
        driver.kill()
    assert driver.returncode == 0, err[-2000:]
    assert_same_dataset(tmp_path / DATASET, reference)


@pytest.mark.slow
def test_an_interrupted_driver_resumes_from_what_was_written(tmp_path, reference):
    command = [*GEN, *ARGS, "--backend", "ray", "--batch-size", "4", "--out", str(tmp_path)]
    driver = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    partial = tmp_path / ".partial"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(partial.rglob("attempt-*.npz"))) < 20:
        time.sleep(0.05)
    driver.kill()
    driver.wait()
    written = len(list(partial.rglob("attempt-*.npz")))
    assert 20 <= written < 120 and not (tmp_path / DATASET).exists()
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert_same_dataset(tmp_path / DATASET, reference)
    assert not partial.joinpath("warehouse__dynamic-cbs-v0").exists()


def test_without_ray_the_backend_says_how_to_install_it(tmp_path):
    argv = ["gen_experts.py", *ARGS, "--backend", "ray", "--out", str(tmp_path)]
    hide_ray = ("import runpy, sys; sys.modules['ray'] = None; "
                f"sys.argv = {argv}; "
                f"runpy.run_path({str(REPO / 'tools' / 'gen_experts.py')!r}, run_name='__main__')")
    result = subprocess.run([sys.executable, "-c", hide_ray], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2
    assert "pip install 'sdrl-warehouse[ray]'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_compare_on_ray_writes_the_local_summary_and_run_layout(tmp_path):
    flags = ["--scenario", "simple-fixed", "--algos", "ppo", "--seeds", "2", "--total-steps",
             "512", "--train-args", "--num-envs 4 --eval.episodes 2 --eval.no-optimality-gap"]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for backend in ("local", "ray"):
        result = subprocess.run([sys.executable, "-m", "sdrl.compare", *flags, "--backend",
                                 backend, "--out", str(tmp_path / backend)],
                                capture_output=True, text=True, timeout=300, env=env)
        assert result.returncode == 0, result.stderr[-2000:]
    local, ray = tmp_path / "local", tmp_path / "ray"
    assert (ray / "summary.md").read_text() == (local / "summary.md").read_text()
    for run in ("ppo-seed1", "ppo-seed2"):
        names = sorted(str(p.relative_to(ray / "runs" / run))
                       for p in (ray / "runs" / run).rglob("*"))
        assert names == sorted(str(p.relative_to(local / "runs" / run))
                               for p in (local / "runs" / run).rglob("*"))
        for records in (ray, local):  # paths relative to the results folder, wherever it ran
            assert json.loads((records / "runs" / run / "config.json").read_text())[
                "out"] == f"runs/{run}"
            assert json.loads((records / "runs" / run / "summary.json").read_text())[
                "run"] == f"runs/{run}"
    assert not list((ray / "runs").glob(".*incoming"))
    # A driver run again (after an interruption, or to extend the grid) reuses what it wrote.
    shutil.rmtree(ray / "runs" / "ppo-seed2")
    kept = (ray / "runs" / "ppo-seed1" / "summary.json").stat().st_mtime_ns
    again = subprocess.run([sys.executable, "-m", "sdrl.compare", *flags, "--backend", "ray",
                            "--out", str(ray)], capture_output=True, text=True, timeout=300,
                           env=env)
    assert again.returncode == 0, again.stderr[-2000:]
    assert (ray / "runs" / "ppo-seed1" / "summary.json").stat().st_mtime_ns == kept
    assert (ray / "summary.md").read_text() == (local / "summary.md").read_text()
