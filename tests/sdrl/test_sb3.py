"""sdrl.deploy.sb3: the SB3 VecEnv adapter against the vector env it wraps and against SB3's own
DummyVecEnv + Monitor, a short SB3 PPO run, actor_from_sb3, and examples/sb3_ppo.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan

from sdrl.deploy.sb3 import WarehouseSB3VecEnv, actor_from_sb3
from sdrl.errors import SdrlError
from warehouse.spec import EnvSpec

REPO = Path(__file__).resolve().parents[2]
FLEET = EnvSpec("complex-fixed", options={"max_steps": 8})
"""Five vehicles; a short step limit, so that episodes end both by collision and by time."""


def test_spaces_and_reset() -> None:
    vec = WarehouseSB3VecEnv(FLEET.make_vec(3))
    assert vec.num_envs == 15
    assert vec.observation_space == gym.spaces.Box(-1.0, 1.0, (162,), np.float32)
    assert vec.action_space == gym.spaces.Discrete(5)
    obs = vec.reset()
    assert obs.shape == (15, 162) and obs.dtype == np.float32
    assert all(vec.observation_space.contains(row) for row in obs)
    assert vec.reset_infos == [{}] * 15


def test_steps_are_the_vector_envs_per_vehicle() -> None:
    """Obs, per-vehicle rewards (scaled), dones per env repeated, terminal observations and
    Monitor-style episode reports, step for step beside the wrapped engine's own output."""
    vec = WarehouseSB3VecEnv(FLEET.make_vec(3), reward_scale=0.1)
    raw = FLEET.make_vec(3)
    vec.seed(5)
    obs = vec.reset()
    raw_obs, _ = raw.reset(seed=[5, 10, 15])  # env i: the seed of its first vehicle, 5 + 5 i
    np.testing.assert_array_equal(obs, raw_obs.reshape(15, -1))
    rng = np.random.default_rng(0)
    returns = np.zeros((3, 5))
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(60):
        actions = rng.integers(0, 5, 15)
        obs, rewards, dones, infos = vec.step(actions)
        raw_obs, _, terminated, truncated, info = raw.step(actions.reshape(3, 5))
        np.testing.assert_array_equal(obs, raw_obs.reshape(15, -1))
        assert rewards.dtype == np.float32 and dones.dtype == bool and len(infos) == 15
        np.testing.assert_allclose(rewards, 0.1 * info["vehicle_rewards"].reshape(-1), rtol=1e-6)
        np.testing.assert_array_equal(dones, np.repeat(terminated | truncated, 5))
        returns += info["vehicle_rewards"]
        for k, report in enumerate(infos):
            i, v = divmod(k, 5)
            if not dones[k]:
                assert report == {}
                continue
            np.testing.assert_array_equal(report["terminal_observation"], info["final_obs"][i][v])
            assert report["TimeLimit.truncated"] == bool(truncated[i] and not terminated[i])
            assert report["episode"]["r"] == pytest.approx(returns[i, v])
            assert report["episode"]["l"] == info["metrics"]["steps"][i]
            assert report["metrics"]["completion_rate"] == info["metrics"]["completion_rate"][i]
            assert report["is_success"] == (info["metrics"]["completion_rate"][i] == 1.0)
            ends["truncated" if report["TimeLimit.truncated"] else "terminated"] += 1
        returns[terminated | truncated] = 0.0
    assert ends["terminated"] > 0 and ends["truncated"] > 0, ends


def test_seeding_matches_sb3s_dummy_vec_env_with_monitor() -> None:
    """One vehicle: the adapter is exactly SB3's DummyVecEnv of Monitor-wrapped gym envs."""
    spec = EnvSpec("dynamic", options={"max_steps": 20})
    vec = WarehouseSB3VecEnv(spec.make_vec(4))
    dummy = DummyVecEnv([lambda: Monitor(gym.make(spec.env_id, **spec.gym_make_kwargs()))] * 4)
    assert vec.seed(7) == dummy.seed(7) == [7, 8, 9, 10]
    np.testing.assert_array_equal(vec.reset(), dummy.reset().reshape(4, -1))
    rng = np.random.default_rng(1)
    finished = 0
    for _ in range(45):
        actions = rng.integers(0, 5, 4)
        obs, rewards, dones, infos = vec.step(actions)
        d_obs, d_rewards, d_dones, d_infos = dummy.step(actions)
        np.testing.assert_array_equal(obs, d_obs.reshape(4, -1))
        np.testing.assert_allclose(rewards, d_rewards, rtol=1e-6)
        np.testing.assert_array_equal(dones, d_dones)
        for ours, theirs in zip(infos, d_infos, strict=True):
            if "terminal_observation" in theirs:
                finished += 1
                np.testing.assert_array_equal(ours["terminal_observation"],
                                              theirs["terminal_observation"].reshape(-1))
                assert ours["TimeLimit.truncated"] == theirs["TimeLimit.truncated"]
                assert ours["episode"]["r"] == pytest.approx(theirs["episode"]["r"], abs=1e-5)
                assert ours["episode"]["l"] == theirs["episode"]["l"]
    assert finished >= 8  # two rounds of 20-step episodes in every env
    # Seeds apply to the next reset only, as in SB3's own VecEnvs: then the generators go on.
    vec.seed(7)
    first, following = vec.reset(), vec.reset()
    vec.seed(7)
    np.testing.assert_array_equal(vec.reset(), first)
    assert not np.array_equal(first, following)  # dynamic: positions drawn at every reset


def test_vec_env_methods() -> None:
    vec = WarehouseSB3VecEnv(FLEET.make_vec(2))
    assert vec.get_attr("n_vehicles") == [5] * 10 and vec.get_attr("num_envs", [0, 3]) == [2, 2]
    assert vec.has_attr("render_mode") and not vec.has_attr("no_such_attribute")
    assert vec.env_is_wrapped(Monitor) == [True] * 10
    assert vec.env_is_wrapped(gym.Wrapper, 1) == [False]
    assert vec.env_method("render", indices=[0, 1]) == [None, None]
    vec.set_attr("reward_note", "x")
    assert vec.get_attr("reward_note", 4) == ["x"]
    with pytest.raises(SdrlError, match="shared by every vehicle"):
        vec.set_attr("reward_note", "y", indices=[0])
    with pytest.raises(SdrlError, match="no reset options"):
        vec.set_options({"reset_mask": [True, False]})
    vec.reset()
    checked = VecCheckNan(vec, raise_exception=True)
    for _ in range(20):
        checked.step(np.zeros(10, dtype=np.int64))
    drawn = WarehouseSB3VecEnv(FLEET.make_vec(2, render_mode="rgb_array"))
    drawn.reset()
    images = drawn.get_images()
    assert len(images) == 10 and images[0] is not None and images[0].ndim == 3
    assert drawn.render().shape[2] == 3


def test_sb3_ppo_learns_from_the_adapter() -> None:
    torch.set_num_threads(1)
    vec = WarehouseSB3VecEnv(EnvSpec("simple-fixed").make_vec(4), reward_scale=0.1)
    model = PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps == 512
    losses = {k: v for k, v in model.logger.name_to_value.items() if k.startswith("train/")}
    for key in ("policy_gradient_loss", "value_loss", "entropy_loss", "approx_kl"):
        assert np.isfinite(losses[f"train/{key}"]), losses
    reports = list(model.ep_info_buffer)  # episodes end at every collision: many in 512 steps
    assert len(reports) >= 5 and all(np.isfinite(r["r"]) and r["l"] >= 1 for r in reports)

    actor = actor_from_sb3(model)
    obs = torch.rand(64, 162) * 2 - 1
    with torch.no_grad():
        ours = torch.log_softmax(actor(obs), -1)
        theirs = model.policy.get_distribution(obs).distribution.logits  # normalised
    torch.testing.assert_close(ours, theirs, atol=1e-5, rtol=0)


def test_actor_from_sb3_names_what_does_not_fit() -> None:
    vec = WarehouseSB3VecEnv(EnvSpec("simple-fixed").make_vec(1))
    relu = PPO("MlpPolicy", vec, policy_kwargs={"activation_fn": torch.nn.ReLU}, device="cpu")
    with pytest.raises(SdrlError, match="Tanh"):
        actor_from_sb3(relu)
    with pytest.raises(SdrlError, match="actor-critic"):
        actor_from_sb3(DQN("MlpPolicy", vec, device="cpu"))


def test_sb3_ppo_example(tmp_path: Path) -> None:
    onnx = tmp_path / "sb3.onnx"
    done = subprocess.run(
        [sys.executable, str(REPO / "examples" / "sb3_ppo.py"), "--total-steps", "1024",
         "--num-envs", "4", "--eval-episodes", "2", "--onnx", str(onnx)],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("SB3 PPO: 1024 timesteps; last ")
    assert "evaluation: 2 episodes from seed 100000" in lines
    table = {line[:24].strip(): line[24:].strip() for line in lines if line.startswith("  ")}
    assert 0.0 <= float(table["completion rate"]) <= 1.0
    assert 1.0 <= float(table["steps"]) <= 100.0
    assert float(table["collisions / episode"]) >= 0.0
    assert np.isfinite(float(table["return"]))
    assert onnx.stat().st_size > 1000 and f"exported {onnx}" in lines
