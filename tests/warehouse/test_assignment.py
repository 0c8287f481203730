"""Cargo assignment (``EnvConfig.assignment``): greedy matchings, tour plans, the targets the
observation, the guidance and the ``closer`` shaping follow."""

from __future__ import annotations

import numpy as np
import pytest

from warehouse import ConfigError, EnvSpec, Layout, ResetNeededError
from warehouse.assignment import greedy_matching, plan_arrays
from warehouse.config import EnvConfig
from warehouse.core import WarehouseCore
from warehouse.distances import FAR
from warehouse.observe import observation_size
from warehouse.rewards import RewardConfig
from warehouse.vector import WarehouseVectorEnv

EAST, WEST = 2, 4


def reference_greedy(dist: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """One env's greedy matching, pair by pair in (distance, vehicle, cargo) order."""
    n, k = dist.shape
    target = np.full(n, -1)
    taken: set[int] = set()
    for _, v, c in sorted((dist[v, c], v, c) for v in range(n) for c in range(k)
                          if allowed[v, c]):
        if target[v] < 0 and c not in taken:
            target[v] = c
            taken.add(c)
    return target


def reference_targets(core: WarehouseCore) -> tuple[np.ndarray, np.ndarray]:
    """Every env's greedy targets (leftover vehicles: nearest alive, ties by index) and each
    vehicle's expected observed cargo list (target, then the nearest other alive ones)."""
    dist = np.where(core.alive[:, None, :], core.distances(slice(None)), FAR)
    b, n, k = dist.shape
    targets = np.empty((b, n), dtype=np.int64)
    lists = np.full((b, n, core.nearest_count), -1)
    for e in range(b):
        targets[e] = reference_greedy(dist[e], np.broadcast_to(core.alive[e], (n, k)))
        for v in range(n):
            order = np.lexsort((np.arange(k), dist[e, v]))  # by distance, then index
            if targets[e, v] < 0:
                targets[e, v] = order[0]
            rest = [c for c in order if core.alive[e, c] and c != targets[e, v]]
            chosen = [targets[e, v], *rest][: core.nearest_count]
            lists[e, v, : len(chosen)] = chosen
    return targets, lists


def room(vehicles: list[tuple[int, int]], cargo: list[tuple[int, int]],
         size: int = 8) -> Layout:
    """An open ``size`` x ``size`` room with vehicles and cargo at the given cells."""
    def centre(cells: list[tuple[int, int]]) -> tuple[tuple[float, float], ...]:
        return tuple((c + 0.5, r + 0.5) for c, r in cells)

    return Layout(name="room", size=(float(size), float(size)), vehicles=centre(vehicles),
                  cargo=centre(cargo))


def vector_at(core: WarehouseCore) -> int:
    """Where the observed cargo vectors start (4 values per cargo, target first)."""
    return 3 * (2 * core.config.obs_radius + 1) ** 2


def guidance_at(core: WarehouseCore) -> int:
    """Where the guidance flags start (north, east, south, west per cargo, target first)."""
    return observation_size(core.config.obs_radius, core.config.nearest_cargo)


def core_of(layout: Layout, num_envs: int = 1, **options) -> WarehouseCore:
    core = WarehouseCore(layout, EnvConfig(**options), num_envs)
    core.reset(np.arange(num_envs))
    return core


@pytest.mark.parametrize("dtype", [np.int64, np.float64])
def test_greedy_matching_is_the_pair_by_pair_greedy(dtype):
    rng = np.random.default_rng(0)
    for _ in range(200):
        b, n, k = rng.integers(1, 6, size=3)
        dist = rng.integers(0, 4, size=(b, n, k)).astype(dtype)  # many ties
        if dtype is np.float64:
            dist += rng.choice([0.0, 0.5], size=dist.shape)
        allowed = rng.random((b, n, k)) < 0.8
        got = greedy_matching(dist, allowed)
        for e in range(b):
            np.testing.assert_array_equal(got[e], reference_greedy(dist[e], allowed[e]))


@pytest.mark.parametrize(("n_vehicles", "n_cargo"), [(4, 9), (6, 3)])
def test_greedy_targets_on_procedural_worlds_match_the_reference(n_vehicles, n_cargo):
    env = WarehouseVectorEnv(num_envs=5, scenario="procedural", n_vehicles=n_vehicles,
                             n_cargo=n_cargo, nearest_cargo=4, assignment="greedy",
                             min_size=12, max_size=16, max_steps=40)
    env.reset(seed=3)
    core = env.core
    assert len({tuple(key) for key in core.layout_keys}) == core.num_envs
    rng = np.random.default_rng(1)
    for _ in range(60):
        targets, lists = reference_targets(core)
        np.testing.assert_array_equal(core.targets(), targets)
        np.testing.assert_array_equal(core.near_idx[..., 0], targets)
        present = core.near_dist < FAR
        np.testing.assert_array_equal(np.where(present, core.near_idx, -1), lists)
        dist = core.distances(slice(None))
        np.testing.assert_array_equal(
            np.where(present, core.near_dist, FAR),
            np.where(present, np.take_along_axis(dist, core.near_idx, axis=2), FAR))
        for e in range(core.num_envs):
            if core.left[e] >= n_vehicles:
                assert len(set(targets[e])) == n_vehicles  # one vehicle per cargo
        env.step(rng.integers(0, 5, size=(core.num_envs, n_vehicles)))


def test_nearest_stays_the_nearest_and_snapshots_keep_their_fields():
    env = WarehouseVectorEnv(num_envs=3, scenario="complex-fixed", max_steps=30)
    assert env.config.assignment == "nearest"
    env.reset(seed=0)
    core = env.core
    rng = np.random.default_rng(2)
    for _ in range(40):
        dist = np.where(core.alive[:, None, :], core.distances(slice(None)), FAR)
        order = np.lexsort((np.broadcast_to(np.arange(core.n_cargo), dist.shape), dist))
        np.testing.assert_array_equal(core.near_idx, order[..., : core.nearest_count])
        env.step(rng.integers(0, 5, size=(3, core.n_vehicles)))
    assert not {"owner", "rank"} & set(env.snapshot()["arrays"])


def test_one_vehicle_greedy_is_nearest_with_paper_shaping():
    rollouts = []
    for assignment in ("nearest", "greedy"):
        env = WarehouseVectorEnv(num_envs=4, scenario="dynamic", max_steps=25,
                                 assignment=assignment, guidance=True)
        obs, _ = env.reset(seed=5)
        actions = np.random.default_rng(5).integers(0, 5, size=(60, 4, 1))
        rollouts.append([(obs,), *(env.step(a)[:4] for a in actions)])
    for got, want in zip(*rollouts, strict=True):
        for x, y in zip(got, want, strict=True):
            np.testing.assert_array_equal(x, y)


def test_slot_zero_and_the_guidance_point_at_the_greedy_target():
    # v1 takes c0 (distance 1); v0 is left with c1, though c0 is as near to it (index 0)
    core = core_of(room([(2, 2), (5, 2)], [(4, 2), (0, 2)]), assignment="greedy",
                   guidance=True)
    np.testing.assert_array_equal(core.targets(), [[1, 0]])
    np.testing.assert_array_equal(core.target_cells(), [[[0, 2], [4, 2]]])
    obs = core.observe()
    np.testing.assert_allclose(obs[0, 0, vector_at(core) : vector_at(core) + 2], [-2 / 8, 0.0])
    np.testing.assert_array_equal(obs[0, 0, guidance_at(core) : guidance_at(core) + 4],
                                  [0, 0, 0, 1])  # west


@pytest.mark.parametrize(
    ("shaping", "move", "greedy_pays", "nearest_pays"),
    [("paper", WEST, 0.6, 0.0), ("paper", EAST, 0.0, 0.6),
     ("potential", WEST, 0.6 * (2 - 0.99 * 1), 0.6 * (2 - 0.99 * 1)),
     ("potential", EAST, 0.6 * (2 - 0.99 * 3), 0.6 * (2 - 0.99 * 1))],
)
def test_the_shaping_follows_the_assigned_target(shaping, move, greedy_pays, nearest_pays):
    # v0's target is c1 (west, distance 2); its nearest is c0 (east, distance 2, index 0)
    layout = room([(2, 2), (5, 2)], [(4, 2), (0, 2)])
    rewards = RewardConfig(shaping=shaping)
    for assignment, pays in (("greedy", greedy_pays), ("nearest", nearest_pays)):
        core = core_of(layout, assignment=assignment, rewards=rewards)
        _, _, _, terms = core.step(np.array([[move, 0]]))
        assert terms["closer"][0, 0] == pytest.approx(pays), assignment


def test_a_target_taken_by_another_vehicle_pays_no_jump():
    # greedy: v1 -> c0 (distance 1, c1 equally near but higher), v0 -> c1 (distance 2)
    layout = room([(6, 0), (3, 0)], [(2, 0), (4, 0)])
    core = core_of(layout, assignment="greedy", rewards=RewardConfig(shaping="potential"))
    np.testing.assert_array_equal(core.targets(), [[1, 0]])
    _, _, _, terms = core.step(np.array([[0, EAST]]))  # v1 picks v0's target c1
    assert terms["pick"][0, 1] > 0
    assert terms["closer"][0, 0] == pytest.approx(0.6 * (2 - 0.99 * 2))
    np.testing.assert_array_equal(core.targets(), [[0, 0]])  # v0 falls back to nearest c0
    _, _, _, terms = core.step(np.array([[0, 0]]))
    assert terms["closer"][0, 0] == pytest.approx(0.6 * (4 - 0.99 * 4))


def drive(core: WarehouseCore, vehicle: int, until: int) -> None:
    """Step env 0's ``vehicle`` along the guidance to its target until cargo ``until`` is
    picked (the other vehicles and envs wait), checking the target on the way."""
    start = guidance_at(core)
    for _ in range(30):
        assert core.targets()[0, vehicle] == until
        flags = core.observe()[0, vehicle, start : start + 4]
        actions = np.zeros((core.num_envs, core.n_vehicles), dtype=np.int64)
        actions[0, vehicle] = 1 + int(np.flatnonzero(flags)[0])
        core.step(actions)
        if not core.alive[0, until]:
            return
    raise AssertionError(f"vehicle {vehicle} never reached cargo {until}")


def test_tours_follow_the_plan_and_advance_as_cargo_is_picked():
    layout = room([(0, 0), (7, 7), (7, 0)], [(0, 2), (4, 1), (6, 6), (6, 1)])
    core = core_of(layout, num_envs=2, assignment="tours", guidance=True)
    greedy = [[0, 2, 3], [0, 2, 3]]
    np.testing.assert_array_equal(core.targets(), greedy)  # no plan yet: greedy
    owner, rank = plan_arrays([(1, 0), (), (3,)], core.n_cargo)
    np.testing.assert_array_equal(owner, [0, 0, -1, 2])
    np.testing.assert_array_equal(rank, [1, 0, 0, 0])
    core.set_tours(np.array([0]), owner[None], rank[None])
    np.testing.assert_array_equal(core.targets(), [[1, 2, 3], [0, 2, 3]])
    drive(core, vehicle=0, until=1)
    np.testing.assert_array_equal(core.targets(), [[0, 2, 3], [0, 2, 3]])  # its next rank
    drive(core, vehicle=0, until=0)
    # v0's tour is done: v1 (no tour) and v0 share the cargo no tour holds, greedily (v1
    # gets c2); v0 is left over and takes its nearest, c3
    np.testing.assert_array_equal(core.targets(), [[3, 2, 3], [0, 2, 3]])
    core.reset(np.array([0]))
    np.testing.assert_array_equal(core.targets(), greedy)  # the reset dropped the plan


def test_a_tours_snapshot_replays_identically():
    def make() -> WarehouseVectorEnv:
        return WarehouseVectorEnv(num_envs=3, scenario="procedural", n_vehicles=3, n_cargo=6,
                                  assignment="tours", min_size=12, max_size=14, max_steps=25,
                                  rewards={"shaping": "potential"})

    env = make()
    env.reset(seed=11)
    rng = np.random.default_rng(4)
    owner = rng.integers(-1, 3, size=(2, 6))
    env.core.set_tours(np.array([0, 2]), owner, rng.permutation(6)[None].repeat(2, axis=0))
    for action in rng.integers(0, 5, size=(5, 3, 3)):
        env.step(action)
    snapshot = env.snapshot()
    assert {"owner", "rank"} <= set(env.core.STATE_FIELDS) <= set(snapshot["arrays"])
    np.testing.assert_array_equal(snapshot["arrays"]["owner"][[0, 2]], owner)

    def rollout(env: WarehouseVectorEnv, actions: np.ndarray) -> list:
        return [(*env.step(a)[:4], env.core.targets()) for a in actions]

    actions = rng.integers(0, 5, size=(40, 3, 3))
    expected = rollout(env, actions)
    fresh = make()
    fresh.restore(snapshot)
    for got, want in zip(rollout(fresh, actions), expected, strict=True):
        for x, y in zip(got, want, strict=True):
            np.testing.assert_array_equal(x, y)


def test_set_tours_checks_its_arguments():
    layout = room([(0, 0), (7, 7)], [(0, 2), (4, 1), (6, 6)])
    with pytest.raises(ConfigError, match="assignment='tours'"):
        core_of(layout, assignment="greedy").set_tours(np.array([0]), np.zeros((1, 3), int),
                                                       np.zeros((1, 3), int))
    core = core_of(layout, assignment="tours")
    with pytest.raises(ConfigError, match="owner must be integers of shape"):
        core.set_tours(np.array([0]), np.zeros((1, 2), int), np.zeros((1, 3), int))
    with pytest.raises(ConfigError, match=r"owner values must be in \[-1, 1\]"):
        core.set_tours(np.array([0]), np.full((1, 3), 2), np.zeros((1, 3), int))
    with pytest.raises(ConfigError, match="envs must be"):
        core.set_tours(np.array([1]), np.zeros((1, 3), int), np.zeros((1, 3), int))
    with pytest.raises(ConfigError, match="listed once"):
        plan_arrays([(0, 1), (1,)], 3)
    ended = WarehouseCore(layout, EnvConfig(assignment="tours"), 1)
    with pytest.raises(ResetNeededError, match="env 0"):
        ended.set_tours(np.array([0]), np.zeros((1, 3), int), np.zeros((1, 3), int))


def test_a_bad_assignment_names_the_field_and_the_values():
    with pytest.raises(ConfigError, match="assignment must be one of nearest, greedy, tours"):
        EnvConfig(assignment="auction")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="assignment"):
        WarehouseVectorEnv(num_envs=1, scenario="dynamic", assignment="closest")


def test_the_option_flows_through_env_specs_and_gym_make():
    import gymnasium as gym

    spec = EnvSpec(scenario="procedural", options={"assignment": "greedy"})
    assert EnvSpec.from_dict(spec.to_dict()) == spec
    assert spec.make_vec(num_envs=2).config.assignment == "greedy"
    env = gym.make(spec.env_id, **spec.gym_make_kwargs())
    assert env.unwrapped.config.assignment == "greedy"
    vec = gym.make_vec("warehouse/Dynamic-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       assignment="tours")
    assert vec.unwrapped.config.assignment == "tours"


def test_continuous_motion_assigns_too():
    env = WarehouseVectorEnv(num_envs=2, scenario="complex-fixed", motion="continuous",
                             assignment="greedy")
    env.reset(seed=0)
    for action in np.random.default_rng(0).integers(0, 5, size=(10, 2, env.n_vehicles)):
        targets, _ = reference_targets(env.core)
        np.testing.assert_array_equal(env.core.targets(), targets)
        assert all(len(set(row)) == env.n_vehicles for row in targets)
        env.step(action)
