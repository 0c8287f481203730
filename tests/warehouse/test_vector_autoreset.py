"""The vector env's three autoreset modes equal gymnasium's SyncVectorEnv over single envs,
and gymnasium's vector wrappers run on it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import vector as wrappers

import warehouse
from warehouse import ConfigError, ResetNeededError, worlds
from warehouse.env import WarehouseEnv
from warehouse.vector import WarehouseVectorEnv, final_observations

CASES = [(s, m) for s in warehouse.SCENARIOS for m in warehouse.MOTIONS
         if not (worlds.world(s).fresh_layouts and m == "continuous")]
MODES = list(AutoresetMode)


def options_of(scenario: str, motion: str) -> dict:
    options: dict = {"motion": motion, "max_steps": 12}
    if scenario in ("procedural", "lifelong"):
        options.update(min_size=16, max_size=20)
    return options


def pair(mode: AutoresetMode, count: int = 3, scenario: str = "complex-fixed",
         **options) -> tuple[WarehouseVectorEnv, SyncVectorEnv]:
    native = WarehouseVectorEnv(count, scenario=scenario, autoreset_mode=mode, **options)
    sync = SyncVectorEnv([lambda: WarehouseEnv(scenario=scenario, **options)] * count,
                         autoreset_mode=mode)
    return native, sync


def assert_same_tree(ours: dict, theirs: dict) -> None:
    assert set(ours) == set(theirs)
    for key, value in theirs.items():
        if isinstance(value, dict):
            assert_same_tree(ours[key], value)
        else:
            np.testing.assert_array_equal(ours[key], value, err_msg=key)


def assert_same_step(ours: tuple, theirs: tuple, mode: AutoresetMode) -> None:
    for mine, gyms in zip(ours[:4], theirs[:4], strict=True):
        np.testing.assert_array_equal(mine, gyms)
    info, expected = ours[4], theirs[4]
    if mode is AutoresetMode.SAME_STEP:  # ours has the metrics at the top level too
        expected = expected.get("final_info", {})
    assert ("_metrics" in info) == ("_metrics" in expected)
    if "_metrics" in expected:
        np.testing.assert_array_equal(info["_metrics"], expected["_metrics"])
        done = expected["_metrics"]
        for key, value in expected["metrics"].items():
            if key.startswith("_"):
                continue  # gymnasium's masks of each metric
            np.testing.assert_array_equal(info["metrics"][key][done], value[done], err_msg=key)
    info, expected = ours[4], theirs[4]
    if mode is AutoresetMode.SAME_STEP and "_final_obs" in expected:
        for key in ("_final_obs", "_final_info"):
            np.testing.assert_array_equal(info[key], expected[key])
        for i in np.flatnonzero(expected["_final_obs"]):
            np.testing.assert_array_equal(info["final_obs"][i], expected["final_obs"][i])
        assert_same_tree(info["final_info"], expected["final_info"])
    else:
        assert "final_obs" not in info and "final_info" not in info


def play(native: gym.vector.VectorEnv, sync: gym.vector.VectorEnv, mode: AutoresetMode,
         steps: int, seed: int = 5) -> int:
    """Step both with the same actions; DISABLED resets the ended envs by ``reset_mask``.
    Returns how many episodes ended."""
    for ours, theirs in zip(native.reset(seed=seed), sync.reset(seed=seed), strict=True):
        if isinstance(ours, np.ndarray):
            np.testing.assert_array_equal(ours, theirs)
    rng = np.random.default_rng(seed)
    ended = 0
    for _ in range(steps):
        actions = rng.integers(0, 5, size=native.action_space.shape)
        ours, theirs = native.step(actions), sync.step(actions)
        assert_same_step(ours, theirs, mode)
        done = theirs[2] | theirs[3]
        ended += int(done.sum())
        if mode is AutoresetMode.DISABLED and done.any():
            again = native.reset(options={"reset_mask": done})[0]
            np.testing.assert_array_equal(again, sync.reset(options={"reset_mask": done})[0])
    return ended


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(("scenario", "motion"), CASES)
def test_every_mode_equals_gymnasiums_sync_vector_env(scenario, motion, mode):
    native, sync = pair(mode, scenario=scenario, **options_of(scenario, motion))
    assert native.metadata["autoreset_mode"] is mode is sync.metadata["autoreset_mode"]
    assert play(native, sync, mode, steps=40) >= 6


def test_next_step_resets_instead_of_stepping():
    native, _ = pair(AutoresetMode.NEXT_STEP, count=2, scenario="simple-fixed", max_steps=3)
    native.reset(seed=0)
    wait = np.zeros((2, 1), dtype=np.int64)
    for _ in range(3):
        last, _, _, truncated, info = native.step(wait)
    assert truncated.all() and info["_metrics"].all() and "final_obs" not in info
    obs, reward, terminated, truncated, info = native.step(np.full((2, 1), 2))  # ignored
    assert not (terminated.any() or truncated.any()) and np.array_equal(reward, [0.0, 0.0])
    assert np.array_equal(obs, native.reset(seed=0)[0]) and "_metrics" not in info
    assert np.array_equal(info["vehicle_rewards"], np.zeros((2, 1)))


def test_disabled_mode_needs_the_reset_mask():
    native, _ = pair(AutoresetMode.DISABLED, count=2, scenario="simple-fixed", max_steps=2)
    native.reset(seed=0)
    for _ in range(2):
        native.step(np.zeros((2, 1), dtype=np.int64))
    with pytest.raises(ResetNeededError, match="reset_mask"):
        native.step(np.zeros((2, 1), dtype=np.int64))
    native.reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(ResetNeededError, match="env 1"):
        native.step(np.zeros((2, 1), dtype=np.int64))


def test_mode_names_and_make_vec():
    for name in ("NextStep", "NEXT_STEP", "next_step", AutoresetMode.NEXT_STEP):
        assert WarehouseVectorEnv(2, autoreset_mode=name).autoreset_mode is AutoresetMode.NEXT_STEP
    assert WarehouseVectorEnv(2).metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    with pytest.raises(ConfigError, match="autoreset_mode must be one of NEXT_STEP"):
        WarehouseVectorEnv(2, autoreset_mode="sometimes")
    for mode in MODES:
        envs = gym.make_vec("warehouse/SimpleFixed-v0", num_envs=2, autoreset_mode=mode.value,
                            vectorization_mode="vector_entry_point")
        assert envs.metadata["autoreset_mode"] is mode
        assert envs.unwrapped.autoreset_mode is mode


def test_reset_options_are_checked():
    envs = WarehouseVectorEnv(3, scenario="dynamic")
    known = "'reset_masks'; WarehouseVectorEnv's reset takes: reset_mask$"
    with pytest.raises(ConfigError, match=known):
        envs.reset(options={"reset_masks": np.array([True, False, False])})
    for bad in (np.array([1, 0, 0]), np.array([True, False]), np.zeros(3, dtype=bool)):
        with pytest.raises(ConfigError, match=r"reset_mask'\] must be a \(3,\) bool array"):
            envs.reset(options={"reset_mask": bad})


def test_final_observations_is_dense():
    native, _ = pair(AutoresetMode.SAME_STEP, count=2, scenario="simple-fixed", max_steps=2)
    native.reset(seed=0)
    native.step(np.zeros((2, 1), dtype=np.int64))
    obs, *_, info = native.step(np.zeros((2, 1), dtype=np.int64))
    dense = final_observations(info, obs)
    assert dense.shape == obs.shape and np.array_equal(dense[1], info["final_obs"][1])


def flat(env):
    return wrappers.FlattenObservation(env)


def reshaped(env):
    shape = env.single_observation_space.shape
    return wrappers.ReshapeObservation(env, (shape[0] * shape[1],))


def rescaled(env):
    return wrappers.RescaleObservation(env, 0.0, 1.0)


def dtyped(env):
    return wrappers.DtypeObservation(env, np.float64)


def transformed_obs(env):
    return wrappers.TransformObservation(env, lambda obs: obs * 2.0, env.observation_space)


def transformed_action(env):
    return wrappers.TransformAction(env, lambda act: 4 - act, env.action_space)


def transformed_reward(env):
    return wrappers.TransformReward(env, lambda reward: reward * 3.0)


def clipped(env):
    return wrappers.ClipReward(env, -0.05, 1.0)


def vectorized_reward(env):
    return wrappers.VectorizeTransformReward(env, gym.wrappers.TransformReward,
                                             func=lambda reward: reward + 1.0)


def vectorized_action(env):
    return wrappers.VectorizeTransformAction(env, gym.wrappers.TransformAction,
                                             func=lambda act: 4 - act,
                                             action_space=env.single_action_space)


def statistics(env):
    return wrappers.RecordEpisodeStatistics(env)


def as_list(env):
    return wrappers.DictInfoToList(env)


SAME_STEP_WRAPPERS = [transformed_action, transformed_reward, clipped, vectorized_reward,
                      vectorized_action, statistics, as_list, wrappers.NormalizeReward]
OBSERVATION_WRAPPERS = [flat, reshaped, rescaled, dtyped, transformed_obs,
                        wrappers.NormalizeObservation]
"""Every wrapper of ``gymnasium.wrappers.vector`` for Box observations and MultiDiscrete
actions; the image (Grayscale, Resize), Dict (Filter) and Box-action (Clip, Rescale) ones do
not apply, the video and array-conversion ones need moviepy, pygame or array-api-compat,
which the project does not install. The observation wrappers refuse SAME_STEP."""


def wrapped_pair(wrapper, mode: AutoresetMode) -> tuple[gym.vector.VectorEnv, ...]:
    native, sync = pair(mode, count=3, scenario="complex-fixed", max_steps=8)
    return wrapper(native), wrapper(sync)


def roll(env: gym.vector.VectorEnv, steps: int) -> list[tuple]:
    out = [env.reset(seed=3)]
    rng = np.random.default_rng(3)
    for _ in range(steps):
        out.append(env.step(rng.integers(0, 5, size=(3, 5))))
    return out


def assert_same_rolls(ours: list[tuple], theirs: list[tuple]) -> None:
    for mine, gyms in zip(ours, theirs, strict=True):
        for a, b in zip(mine[:-1], gyms[:-1], strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)
        info, expected = mine[-1], gyms[-1]
        if isinstance(expected, list):  # DictInfoToList
            assert len(info) == len(expected)
            for env_info, env_expected in zip(info, expected, strict=True):
                assert set(env_expected) <= set(env_info)
        else:
            for key in ("episode", "final_obs"):
                assert (key in info) == (key in expected)
            if "episode" in expected:
                np.testing.assert_allclose(info["episode"]["r"], expected["episode"]["r"])
                np.testing.assert_array_equal(info["episode"]["l"], expected["episode"]["l"])
            for i in np.flatnonzero(expected.get("_final_obs", ())):
                np.testing.assert_allclose(info["final_obs"][i], expected["final_obs"][i])


@pytest.mark.parametrize("wrapper", SAME_STEP_WRAPPERS + OBSERVATION_WRAPPERS,
                         ids=lambda w: w.__name__)
def test_gymnasium_vector_wrappers_in_next_step_mode(wrapper):
    ours, theirs = wrapped_pair(wrapper, AutoresetMode.NEXT_STEP)
    assert_same_rolls(roll(ours, 30), roll(theirs, 30))


@pytest.mark.parametrize("wrapper", SAME_STEP_WRAPPERS, ids=lambda w: w.__name__)
def test_gymnasium_vector_wrappers_in_same_step_mode(wrapper):
    ours, theirs = wrapped_pair(wrapper, AutoresetMode.SAME_STEP)
    assert_same_rolls(roll(ours, 30), roll(theirs, 30))


@pytest.mark.parametrize("wrapper", OBSERVATION_WRAPPERS, ids=lambda w: w.__name__)
def test_observation_wrappers_refuse_same_step_as_on_sync_vector_env(wrapper):
    for env in pair(AutoresetMode.SAME_STEP, count=2):
        with pytest.raises(ValueError, match="NEXT_STEP"):
            wrapper(env)


def test_observation_wrappers_over_make_vec_in_next_step_mode():
    envs = gym.make_vec("warehouse/Dynamic-v0", num_envs=2, autoreset_mode="NextStep",
                        vectorization_mode="vector_entry_point")
    envs = wrappers.DtypeObservation(wrappers.NormalizeObservation(
        wrappers.FlattenObservation(envs)), np.float64)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, envs.unwrapped.single_observation_space.shape[1])

