"""sdrl.load_policy / Policy.act on a checkpoint trained for a few steps, its ONNX export
(``python -m sdrl.export``) checked against ONNX Runtime, and examples/policy_inference.py."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnxruntime
import pytest
import torch

import sdrl
from sdrl.common.envs import EPISODE_KEYS
from sdrl.errors import CheckpointError, SdrlError
from sdrl.export import INPUT_NAME, OUTPUT_NAME, main
from sdrl.training.config import EvalConfig
from sdrl.training.evaluation import evaluate_policy
from warehouse.spec import EnvSpec

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def checkpoint(trained_run: Path) -> Path:
    return trained_run / "checkpoints" / "best.pt"


@pytest.fixture(scope="module")
def policy(checkpoint: Path) -> sdrl.Policy:
    return sdrl.load_policy(checkpoint)


@pytest.fixture(scope="module")
def fleet_obs() -> np.ndarray:
    """``(3, 5, obs_dim)`` observations of complex-fixed (five vehicles, the same obs_dim)."""
    obs, _ = EnvSpec("complex-fixed").make_vec(3).reset(seed=0)
    return obs


def test_policy_knows_its_run(policy: sdrl.Policy) -> None:
    assert policy.env == EnvSpec("simple-fixed")
    assert policy.obs_dim == policy.env.make().observation_space.shape[-1] == 162


@pytest.mark.parametrize("index", [(0, 0), (0,), ()], ids=["vehicle", "env", "batch"])
def test_act_keeps_the_leading_shape(policy: sdrl.Policy, fleet_obs: np.ndarray,
                                     index: tuple[int, ...]) -> None:
    obs = fleet_obs[index]
    actions = policy.act(obs)
    assert actions.shape == obs.shape[:-1] and actions.dtype == np.int64
    assert ((actions >= 0) & (actions < 5)).all()
    assert policy.logits(obs).shape == (*obs.shape[:-1], 5)


def test_a_batch_acts_as_its_vehicles_one_by_one(policy: sdrl.Policy,
                                                 fleet_obs: np.ndarray) -> None:
    batched = policy.act(fleet_obs)
    alone = np.array([[policy.act(vehicle) for vehicle in env] for env in fleet_obs])
    np.testing.assert_array_equal(batched, alone)
    np.testing.assert_array_equal(policy.act(fleet_obs.astype(np.float64)), batched)


def test_greedy_is_deterministic_and_the_argmax(policy: sdrl.Policy) -> None:
    obs = np.random.default_rng(0).uniform(-1, 1, (256, 1, policy.obs_dim)).astype(np.float32)
    first = policy.act(obs)
    np.testing.assert_array_equal(first, policy.act(obs, greedy=True))
    np.testing.assert_array_equal(first, policy.logits(obs).argmax(-1))


def test_sampling_follows_the_generator(policy: sdrl.Policy) -> None:
    obs = np.zeros((512, policy.obs_dim), dtype=np.float32)  # untrained-ish: near uniform

    def sample(seed: int) -> np.ndarray:
        return policy.act(obs, greedy=False, generator=torch.Generator().manual_seed(seed))

    np.testing.assert_array_equal(sample(3), sample(3))
    assert (sample(3) != sample(4)).any()
    assert len(np.unique(sample(3))) > 1
    with pytest.raises(SdrlError, match="generator"):
        policy.act(obs, greedy=False)


def test_sampled_rollout_reproduces_sdrl_evaluate(policy: sdrl.Policy) -> None:
    config = EvalConfig(episodes=3, seed=11, optimality_gap=False)
    envs = policy.env.make_vec(config.episodes)
    obs, _ = envs.reset(seed=config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    episodes: dict[int, dict[str, float]] = {}
    while len(episodes) < config.episodes:
        obs, _, _, _, info = envs.step(policy.act(obs, greedy=False, generator=generator))
        for i in np.flatnonzero(info.get("_metrics", [])):
            episodes.setdefault(int(i), {k: float(info["metrics"][k][i]) for k in EPISODE_KEYS})
    summary = evaluate_policy(policy.actor, policy.env, config, show_progress=False)
    for key in ("completion_rate", "return", "steps"):
        assert np.mean([e[key] for e in episodes.values()]) == pytest.approx(summary[key])


def test_a_wrong_observation_size_names_both_sizes(policy: sdrl.Policy) -> None:
    with pytest.raises(CheckpointError, match=r"size 162 .* got size 10 \(shape \(4, 10\)\)"):
        policy.act(np.zeros((4, 10), dtype=np.float32))
    with pytest.raises(SdrlError, match=r"\(B, n, obs_dim\); got shape \(1, 1, 1, 162\)"):
        policy.act(np.zeros((1, 1, 1, 162), dtype=np.float32))


def test_a_missing_checkpoint_is_a_checkpoint_error(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no checkpoint"):
        sdrl.load_policy(tmp_path / "none.pt")


# -- ONNX ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def onnx_file(checkpoint: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The checkpoint exported by ``python -m sdrl.export`` over an older file."""
    path = tmp_path_factory.mktemp("onnx") / "policy.onnx"
    path.write_text("an older model")
    assert main([str(checkpoint), "--onnx", str(path)]) == 0
    return path


def test_export_replaces_the_file_atomically(onnx_file: Path) -> None:
    assert onnx_file.read_bytes()[:32] != b"an older model"
    assert [p.name for p in onnx_file.parent.iterdir()] == ["policy.onnx"]


def test_onnx_runtime_agrees_with_torch(policy: sdrl.Policy, onnx_file: Path) -> None:
    session = onnxruntime.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    assert [(i.name, i.shape[1]) for i in session.get_inputs()] == [(INPUT_NAME, 162)]
    assert [(o.name, o.shape[1]) for o in session.get_outputs()] == [(OUTPUT_NAME, 5)]
    rng = np.random.default_rng(1)
    for batch in (1, 7, 300):  # a dynamic batch axis
        obs = rng.uniform(-1, 1, (batch, policy.obs_dim)).astype(np.float32)
        (logits,) = session.run(None, {INPUT_NAME: obs})
        assert logits.shape == (batch, 5)
        np.testing.assert_allclose(logits, policy.logits(obs), atol=1e-5)
        np.testing.assert_array_equal(logits.argmax(-1), policy.act(obs))
    meta = session.get_modelmeta().custom_metadata_map
    assert meta["sdrl.obs_dim"] == "162"
    assert EnvSpec.from_dict(json.loads(meta["sdrl.env"])) == policy.env
    assert meta["sdrl.actions"] == "wait,north,east,south,west"


def test_export_cli(checkpoint: Path, tmp_path: Path,
                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "none.pt"), "--onnx", str(tmp_path / "x.onnx")]) == 2
    assert "python -m sdrl.export: error: no checkpoint" in capsys.readouterr().err
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    assert "usage: python -m sdrl.export" in capsys.readouterr().out


# -- examples/policy_inference.py ----------------------------------------------------------


def test_policy_inference_example(checkpoint: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(REPO / "examples" / "policy_inference.py"), str(checkpoint),
         "--episodes", "2"],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    printed = dict(line.split(": ", 1) for line in done.stdout.splitlines() if ": " in line)
    assert printed["policy"] == "obs_dim 162, trained on simple-fixed"
    assert 0.0 <= float(printed["completion_rate"]) <= 1.0
    assert 1.0 <= float(printed["steps"]) <= 100.0  # simple-fixed's step limit
    assert float(printed["collisions"]) >= 0.0
    assert float(printed["onnx greedy agreement"]) == 1.0
    assert float(printed["onnx max logit difference"]) < 1e-5
