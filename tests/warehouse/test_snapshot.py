"""Engine snapshots: a fresh env restored from one continues exactly as the original."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from warehouse import StateError, WarehouseError
from warehouse.vector import WarehouseVectorEnv

KINDS = [
    ("dynamic", "lattice", "geodesic"),
    ("complex-fixed", "lattice", "geodesic"),
    ("dynamic", "continuous", "geodesic"),
    ("complex-fixed", "continuous", "geodesic"),
    ("dynamic", "continuous", "manhattan"),
]


def make(scenario: str, motion: str, distance: str = "geodesic") -> WarehouseVectorEnv:
    # Short episodes, so that autoresets happen before and after the snapshot.
    return WarehouseVectorEnv(
        num_envs=4,
        scenario=scenario,
        motion=motion,
        max_steps=15,
        rewards={"distance": distance, "shaping": "potential"},
    )


def rollout(env: WarehouseVectorEnv, actions: np.ndarray) -> list[Any]:
    return [env.step(a) for a in actions]


def assert_same(a: Any, b: Any, where: str = "") -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, tuple | list) or getattr(a, "dtype", None) == np.object_:  # final_obs
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    else:
        x, y = np.asarray(a), np.asarray(b)
        assert x.dtype == y.dtype and np.array_equal(x, y), where


@pytest.mark.parametrize(("scenario", "motion", "distance"), KINDS)
def test_a_fresh_env_restored_from_a_snapshot_replays_identically(scenario, motion, distance):
    env = make(scenario, motion, distance)
    env.reset(seed=7)
    rng = np.random.default_rng(0)
    shape = (env.num_envs, env.n_vehicles)
    ended = 0
    for action in rng.integers(0, 5, size=(40, *shape)):
        *_, terminated, truncated, _ = env.step(action)
        ended += int((terminated | truncated).sum())
    assert ended > 0, "no autoreset before the snapshot"
    now = env.core.observe()
    snapshot = env.snapshot()
    assert snapshot["num_envs"] == env.num_envs
    assert set(snapshot["arrays"]) == set(env.core.STATE_FIELDS)
    json.loads(snapshot["rngs"])

    actions = rng.integers(0, 5, size=(50, *shape))
    expected = rollout(env, actions)
    assert any(info.get("_metrics", np.zeros(1)).any() for *_, info in expected)

    fresh = make(scenario, motion, distance)
    assert fresh.restore(snapshot) is None
    assert_same(fresh.snapshot(), snapshot)
    assert_same(fresh.core.observe(), now)
    assert_same(rollout(fresh, actions), expected)
    # The snapshot holds copies: restoring it again into the stepped env replays once more.
    env.restore(snapshot)
    assert_same(rollout(env, actions), expected)


def _bad_num_envs(s: dict) -> None:
    s["num_envs"] = 3


def _missing_array(s: dict) -> None:
    del s["arrays"]["cell"]


def _wrong_shape(s: dict) -> None:
    s["arrays"]["near_idx"] = s["arrays"]["near_idx"][:, :, :1]


def _foreign_array(s: dict) -> None:
    s["arrays"]["pose"] = np.zeros((4, 1, 3))


def _bad_rngs(s: dict) -> None:
    s["rngs"] = json.dumps([{"bit_generator": "PCG64"}] * 4)


def _missing_rngs(s: dict) -> None:
    del s["rngs"]


@pytest.mark.parametrize(
    ("spoil", "field"),
    [
        (_bad_num_envs, "'num_envs'"),
        (_missing_array, "'cell'"),
        (_wrong_shape, "'near_idx'"),
        (_foreign_array, "'pose'"),
        (_bad_rngs, r"'rngs\[0\]'"),
        (_missing_rngs, "'rngs'"),
    ],
)
def test_a_snapshot_that_does_not_fit_names_the_field_and_changes_nothing(spoil, field):
    env = make("dynamic", "lattice")
    env.reset(seed=1)
    env.step(np.zeros((4, 1), dtype=np.int64))
    snapshot = env.snapshot()
    before = env.snapshot()
    snapshot["arrays"]["steps"] = snapshot["arrays"]["steps"] + 5
    spoil(snapshot)
    with pytest.raises(StateError, match=field) as caught:
        env.restore(snapshot)
    assert isinstance(caught.value, WarehouseError)
    assert_same(env.snapshot(), before)


def test_restore_casts_dtypes():
    env = make("simple-fixed", "continuous")
    env.reset(seed=2)
    snapshot = env.snapshot()
    snapshot["arrays"] = {k: v.astype(np.float32) for k, v in snapshot["arrays"].items()}
    snapshot["arrays"]["pose"] = env.core.pose  # float32 would round the poses
    fresh = make("simple-fixed", "continuous")
    fresh.restore(snapshot)
    for name in fresh.core.STATE_FIELDS:
        assert getattr(fresh.core, name).dtype == getattr(env.core, name).dtype, name
    assert_same(fresh.core.observe(), env.core.observe())
