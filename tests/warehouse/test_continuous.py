"""The continuous motion model: vectorized checks against FCL, semantics, invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from warehouse.actions import BACKWARD, FORWARD, NOOP, TURN_LEFT, TURN_RIGHT
from warehouse.collide import BoxArrays, moving_discs_closest, outside_world, segment_box_distance
from warehouse.continuous import ContinuousCore
from warehouse.env import WarehouseEnv
from warehouse.errors import ConfigError
from warehouse.geometry import FREE, OBSTACLE, WALL, CollisionWorld
from warehouse.layout import Box, Layout
from warehouse.rewards import REWARD_TERMS
from warehouse.scenarios import EnvConfig, builtin_layout

ROOM = Layout(
    name="room",
    size=(6.0, 4.0),
    obstacles=(Box(center=(3.0, 1.0), size=(1.0, 1.0)),),
    vehicles=((0.5, 0.5), (0.5, 2.5)),
    cargo=((2.5, 2.5), (5.5, 3.5)),
)
MARGIN = 1e-6


@pytest.mark.parametrize("name", ["dynamic", "simple-fixed", "complex-fixed"])
def test_swept_disc_checks_agree_with_fcl(name):
    layout = builtin_layout(name)
    world = CollisionWorld(layout)
    boxes = BoxArrays(layout.obstacles)
    rng = np.random.default_rng(7)
    width, height = layout.size
    start = rng.uniform([-0.5, -0.5], [width + 0.5, height + 0.5], size=(400, 2))
    end = start + rng.normal(scale=0.8, size=(400, 2))
    clearance = segment_box_distance(start, end, boxes).min(axis=1)
    r = layout.vehicle_radius
    hits_obstacle = clearance < r
    hits_wall = ~hits_obstacle & (outside_world(start, layout.size, r)
                                  | outside_world(end, layout.size, r))
    checked = 0
    for i in range(len(start)):
        if abs(clearance[i] - r) < MARGIN:
            continue
        expected = OBSTACLE if hits_obstacle[i] else WALL if hits_wall[i] else FREE
        assert world.segment(tuple(start[i]), tuple(end[i])) == expected, (start[i], end[i])
        checked += 1
    assert checked > 390 and hits_obstacle.sum() > 20 and (~hits_obstacle).sum() > 20


def test_moving_discs_closest_matches_dense_time_sampling():
    rng = np.random.default_rng(3)
    start = rng.uniform(0, 4, size=(50, 3, 2))
    end = start + rng.normal(scale=1.0, size=(50, 3, 2))
    closest = moving_discs_closest(start, end)
    t = np.linspace(0, 1, 2001)[:, None, None, None]
    path = start[None] + t * (end - start)[None]
    sampled = np.linalg.norm(path[:, :, :, None] - path[:, :, None, :], axis=-1).min(axis=0)
    assert np.allclose(closest, sampled, atol=2e-3)
    assert (closest <= sampled + 1e-12).all()


def core(layout=ROOM, **options) -> ContinuousCore:
    config = EnvConfig(motion="continuous", **options)
    engine = ContinuousCore(layout, config, num_envs=1)
    engine.reset(np.zeros(1, dtype=np.int64))
    return engine


def test_drive_turn_and_wall_semantics():
    engine = core()
    assert engine.poses()[0, 0].tolist() == [0.5, 0.5, 0.0]
    engine.step(np.array([[FORWARD, NOOP]]))
    assert engine.poses()[0, 0] == pytest.approx([1.0, 0.5, 0.0])
    engine.step(np.array([[TURN_LEFT, NOOP]]))  # east -> north-east on a north-up map
    assert engine.poses()[0, 0, 2] == pytest.approx(-math.pi / 4)
    engine.step(np.array([[TURN_LEFT, NOOP]]))
    rewards, _, _, terms = engine.step(np.array([[FORWARD, NOOP]]))  # north into the wall
    assert engine.poses()[0, 0] == pytest.approx([1.0, 0.5, -math.pi / 2])
    assert terms["wall"][0, 0] == -15.0 and rewards[0, 0] == pytest.approx(-15.1)
    engine.step(np.array([[BACKWARD, TURN_RIGHT]]))
    assert engine.poses()[0, 0] == pytest.approx([1.0, 1.0, -math.pi / 2])
    assert engine.poses()[0, 1, 2] == pytest.approx(math.pi / 4)


def test_obstacle_hit_on_the_swept_segment_and_pick_with_shaping():
    engine = core(linear_step=1.0)
    engine.step(np.array([[FORWARD, NOOP]]))  # (1.5, 0.5)
    _, _, _, terms = engine.step(np.array([[FORWARD, NOOP]]))  # into the box at x in [2.5, 3.5]
    assert terms["obstacle"][0, 0] == -15.0
    assert engine.poses()[0, 0, :2] == pytest.approx([1.5, 0.5])
    engine.pose[0, 1] = [1.0, 2.0, 0.0]  # vehicle 1 passes 0.5 m from cargo 0 at (2.5, 2.5)
    engine.cell[0, 1] = engine.cells_of(engine.pose[0, 1, :2])
    engine.step(np.array([[NOOP, FORWARD]]))
    engine.step(np.array([[NOOP, FORWARD]]))
    assert engine.cargo_left()[0] == 2
    engine.pose[0, 1] = [1.0, 2.3, 0.0]  # 0.2 m off: driving past it picks it
    engine.step(np.array([[NOOP, FORWARD]]))
    assert engine.cargo_left()[0] == 2
    _, _, _, terms = engine.step(np.array([[NOOP, FORWARD]]))
    assert engine.cargo_left()[0] == 1 and terms["pick"][0, 1] == 30.0
    assert engine.poses()[0, 1, :2] == pytest.approx([3.0, 2.3])


def test_vehicles_passing_through_each_other_collide_and_stay():
    layout = Layout(name="lane", size=(6.0, 1.0), vehicles=((1.5, 0.5), (3.5, 0.5)),
                    cargo=((5.5, 0.5),))
    engine = core(layout, linear_step=1.0)
    engine.pose[0, 1, 2] = math.pi  # facing each other, 2 m apart
    _, _, _, terms = engine.step(np.array([[FORWARD, FORWARD]]))  # both would end at 2.5
    assert (terms["agent"][0] == -30.0).all()
    assert engine.poses()[0, :, 0] == pytest.approx([1.5, 3.5])
    _, _, _, terms = engine.step(np.array([[FORWARD, NOOP]]))  # 1 m apart: no collision
    assert engine.poses()[0, :, 0] == pytest.approx([2.5, 3.5]) and terms["agent"].sum() == 0
    _, _, _, terms = engine.step(np.array([[FORWARD, NOOP]]))  # into the waiting vehicle
    assert (terms["agent"][0] == -30.0).all()
    assert engine.poses()[0, :, 0] == pytest.approx([2.5, 3.5])


def test_pick_radius_must_leave_one_cargo_per_vehicle():
    with pytest.raises(ConfigError, match="pick_radius"):
        core(pick_radius=0.6)
    with pytest.raises(ConfigError, match="motion"):
        EnvConfig(motion="hover")


def test_same_seed_same_trajectory_on_dynamic():
    def run(seed):
        env = WarehouseEnv(scenario="dynamic", motion="continuous")
        env.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = [env.step(rng.integers(0, 5, size=1))[4]["positions"] for _ in range(80)]
        return np.array(out)

    assert np.array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


joint_actions = st.lists(st.lists(st.integers(0, 4), min_size=5, max_size=5), min_size=1,
                         max_size=50)


@settings(max_examples=30, deadline=None)
@given(joint_actions, st.integers(0, 2**16))
def test_invariants_hold_for_any_joint_actions(actions, seed):
    layout = builtin_layout("complex-fixed")
    world = CollisionWorld(layout)
    config = EnvConfig(motion="continuous", reset_on_collision=False, max_steps=10_000,
                       randomize=True, linear_step=0.7)
    engine = ContinuousCore(layout, config, num_envs=2)
    for env in range(2):
        engine.seed(env, seed + env)
    engine.reset(np.arange(2))
    picked_before = np.zeros(2, dtype=int)
    for joint in actions:
        rewards, terminated, _, terms = engine.step(np.array([joint, joint[::-1]]))
        assert np.allclose(sum(terms[t] for t in REWARD_TERMS), rewards)
        picked = engine.n_cargo - engine.cargo_left()
        assert (picked >= picked_before).all()
        assert np.array_equal(picked - picked_before, terms["pick"].sum(axis=1) / 30)
        picked_before = picked
        xy = engine.positions()
        for env in range(2):
            for x, y in xy[env]:
                assert world.footprint(x, y) == FREE, "vehicle touching an obstacle or wall"
            gaps = np.linalg.norm(xy[env][:, None] - xy[env][None], axis=-1)
            assert (gaps[~np.eye(5, dtype=bool)] >= 2 * layout.vehicle_radius).all()
        assert np.array_equal(engine.cell, engine.cells_of(xy))
        if terminated.any():
            break
