"""Hypothesis invariants of the engine under arbitrary joint actions."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from warehouse.core import WarehouseCore
from warehouse.geometry import FREE
from warehouse.rewards import REWARD_TERMS
from warehouse.scenarios import EnvConfig, get_scenario

SCENARIO = get_scenario("complex-fixed")
CONFIG = EnvConfig(reset_on_collision=False, max_steps=10_000)
CROWDED = EnvConfig(randomize=True, reset_on_collision=False, max_steps=10_000)

joint_actions = st.lists(
    st.lists(st.integers(0, 4), min_size=5, max_size=5), min_size=1, max_size=60
)


def check_state(core: WarehouseCore) -> None:
    positions = core.positions()
    blocked = core.static.reshape(-1, core.padded_cols)
    for env in range(core.num_envs):
        cells = {tuple(p) for p in positions[env]}
        assert len(cells) == core.n_vehicles, "two vehicles share a cell"
        for col, row in positions[env]:
            assert 0 <= col < core.cols and 0 <= row < core.rows
            assert blocked[row + core.pad, col + core.pad] == FREE, "vehicle inside an obstacle"
        on_grid = (core.cargo_grid[env] >= 0).sum()
        assert on_grid == core.alive[env].sum() == core.cargo_left()[env], "cargo not conserved"


@settings(max_examples=40, deadline=None)
@given(joint_actions, st.integers(0, 2**16))
def test_invariants_hold_for_any_joint_actions(actions, seed):
    for config in (CONFIG, CROWDED):
        core = WarehouseCore(SCENARIO.layout, config, num_envs=2)
        for env in range(2):
            core.seed(env, seed + env)
        core.reset(np.arange(2))
        picked_before = np.zeros(2, dtype=int)
        for joint in actions:
            batch = np.array([joint, joint[::-1]])
            rewards, terminated, _, terms = core.step(batch)
            assert np.allclose(sum(terms[t] for t in REWARD_TERMS), rewards)
            picked = core.n_cargo - core.cargo_left()
            assert (picked >= picked_before).all()
            assert np.array_equal(picked - picked_before, (terms["pick"] > 0).sum(axis=1))
            picked_before = picked
            check_state(core)
            if terminated.any():
                break
