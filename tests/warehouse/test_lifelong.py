"""Lifelong tasks: pickups and deliveries, the task stream, metrics, snapshots, drop zones."""

from __future__ import annotations

import itertools
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import warehouse  # noqa: F401  (registers the ids)
from planners.actions import paths_to_actions
from planners.scen import load_problem
from planners.solvers import solve
from warehouse import ConfigError
from warehouse.assignment import min_cost_matching
from warehouse.errors import LayoutError
from warehouse.lifelong import LifelongCore, ProceduralLifelongCore
from warehouse.loaders import load_layout
from warehouse.mapf import MapfCore
from warehouse.observe import observation_size
from warehouse.textgrid import load_movingai_map
from warehouse.writers import save_layout

DEPOT = textwrap.dedent("""\
    name: depot
    grid: |
      @@@.......$$
      @@@.##.##.$$
      @@@.##.##.$$
      @@@.......$$
    drop_zone:
      - {from: [0, 0], to: [0, 3]}
    """)
"""Starts in the west, cargo in the east, deliveries on the west edge."""


def depot(tmp_path, text: str = DEPOT):
    path = tmp_path / "depot.yaml"
    path.write_text(text)
    return path


def lifelong_env(path, num_envs: int = 1, **options):
    options = {"randomize": True, "n_vehicles": 3, "n_cargo": 3, "max_steps": 120,
               "guidance": True, **options}
    if num_envs == 1:
        return gym.make("warehouse/Lifelong-v0", layout=str(path), **options).unwrapped
    return gym.make_vec("warehouse/Lifelong-v0", num_envs=num_envs,
                        vectorization_mode="vector_entry_point", layout=str(path), **options)


def guided(core) -> np.ndarray:
    """Each vehicle's first shortest-path move to its target (ignoring the others)."""
    rows = np.take_along_axis(core.point_rows(), np.maximum(core.targets(), 0), axis=1)
    here = core.table[rows * core.cells_per_env + core.cell]
    around = core.table[(rows * core.cells_per_env + core.cell)[..., None] + core.moves[1:]]
    step = np.where((around < here[..., None]).any(-1), (around < here[..., None]).argmax(-1) + 1,
                    0)
    return np.where(core.targets() >= 0, step, 0)


def check_invariants(core) -> None:
    assert (core.task_count.sum(axis=1) == core.alive.sum(axis=1)).all()
    assert (core.left == core.alive.sum(axis=1)).all()
    for env in range(core.num_envs):
        carried = core.carry[env][core.carry[env] >= 0]
        assert len(set(carried.tolist())) == len(carried)
        assert not core.alive[env][carried].any()
        assert core.alive[env].sum() + len(carried) == core.n_cargo
        claimed = core.claim[env][core.claim[env] >= 0]
        assert len(set(claimed.tolist())) == len(claimed) and core.alive[env][claimed].all()


def test_a_lifelong_episode_picks_delivers_and_reissues_tasks(tmp_path):
    env = lifelong_env(depot(tmp_path))
    core = env.core
    assert isinstance(core, LifelongCore)
    env.reset(seed=3)
    drops = {tuple(c) for c in core.to_cells(core.drop_cell[0])}
    assert all(col == 0 for col, _ in drops)  # the drop zone, not the start zone
    while True:
        _, _, terminated, truncated, info = env.step(guided(core)[0])
        check_invariants(core)
        assert not terminated
        if truncated:
            break
    metrics = info["metrics"]
    delivered = metrics["deliveries"]
    assert delivered >= 2 and metrics["steps"] == 120
    assert metrics["throughput"] == pytest.approx(delivered / 120)
    assert metrics["throughput_per_vehicle"] == pytest.approx(delivered / 360)
    assert 0 < metrics["service_time"] < 120
    assert metrics["completion_rate"] == pytest.approx(delivered / core.issued[0])
    assert core.issued[0] == 3 + delivered


def test_pickup_and_delivery_pay_table_1_rewards(tmp_path):
    env = lifelong_env(depot(tmp_path), n_vehicles=1, n_cargo=1)
    core = env.core
    env.reset(seed=0)
    seen = {"pick": 0.0, "complete": 0.0}
    for _ in range(60):
        before = core.carry[0, 0]
        actions = guided(core)[0]
        _, _, _, terms = core.step(actions[None])
        if before < 0 <= core.carry[0, 0]:
            seen["pick"] += 1
            assert terms["pick"][0, 0] == 30
        if before >= 0 > core.carry[0, 0]:
            seen["complete"] += 1
            assert terms["complete"][0, 0] == 30
        assert terms["pick"].sum() + terms["complete"].sum() == 30 * (before != core.carry[0, 0])
    assert seen["pick"] >= 1 and seen["complete"] >= 1
    assert core.episode_metrics()["deliveries"][0] == seen["complete"]


def test_the_task_stream_depends_on_the_seed_only(tmp_path):
    path = depot(tmp_path)
    streams = []
    for policy in ("guided", "random"):
        env = lifelong_env(path)
        core = env.core
        env.reset(seed=11)
        issued = [tuple(core.queue_pick[0, :8]), tuple(core.queue_drop[0, :8])]
        rng = np.random.default_rng(0)
        for _ in range(80):
            actions = guided(core)[0] if policy == "guided" else rng.integers(0, 5, 3)
            env.step(actions)
        streams.append(issued)
        if policy == "guided":  # the tasks issued after deliveries are the queue's, in order
            consumed = int(core.queue_next[0])
            assert consumed == core.issued[0] - 3 > 0
    assert streams[0] == streams[1]
    env = lifelong_env(path)
    env.reset(seed=12)
    assert tuple(env.core.queue_pick[0, :8]) != streams[0][0]


def test_snapshot_resumes_a_lifelong_episode_exactly(tmp_path):
    path = depot(tmp_path)
    env = lifelong_env(path, num_envs=2)
    env.reset(seed=5)
    core = env.unwrapped.core
    rng = np.random.default_rng(1)
    for _ in range(30):
        env.step(guided(core))
    snapshot = core.snapshot()
    plan = [np.where(rng.random((2, 3)) < 0.2, rng.integers(0, 5, (2, 3)), 0) for _ in range(60)]
    first = []
    for noise in plan:
        obs, reward, *_ = env.step(np.where(noise > 0, noise, guided(core)))
        first.append((obs.copy(), reward.copy()))
    fresh = lifelong_env(path, num_envs=2)
    fresh.reset(seed=99)
    other = fresh.unwrapped.core
    other.restore(snapshot)
    for (obs, reward), noise in zip(first, plan, strict=True):
        again, again_reward, *_ = fresh.step(np.where(noise > 0, noise, guided(other)))
        assert np.array_equal(again, obs) and np.array_equal(again_reward, reward)


def test_procedural_lifelong_worlds_step_resume_and_match_the_collect_observation():
    options = {"n_vehicles": 4, "n_cargo": 4, "min_size": 16, "max_size": 20}
    env = gym.make_vec("warehouse/Lifelong-v0", num_envs=3,
                       vectorization_mode="vector_entry_point", **options)
    obs, _ = env.reset(seed=2)
    core = env.unwrapped.core
    assert isinstance(core, ProceduralLifelongCore)
    procedural = gym.make("warehouse/Procedural-v0", **options)
    assert obs.shape[-1] == procedural.observation_space.shape[-1] == observation_size(3, 3, True)
    for _ in range(40):
        env.step(guided(core))
        check_invariants(core)
    snapshot = core.snapshot()
    actions = [guided(core)]
    after, *_ = env.step(actions[0])
    fresh = gym.make_vec("warehouse/Lifelong-v0", num_envs=3,
                         vectorization_mode="vector_entry_point", **options)
    fresh.reset(seed=0)
    fresh.unwrapped.core.restore(snapshot)
    again, *_ = fresh.step(actions[0])
    assert np.array_equal(after, again)


def test_observed_target_is_the_drop_while_carrying(tmp_path):
    env = lifelong_env(depot(tmp_path), n_vehicles=1, n_cargo=2)
    core = env.core
    env.reset(seed=4)
    for _ in range(60):
        env.step(guided(core)[0])
        if core.carry[0, 0] >= 0:
            break
    assert core.carry[0, 0] >= 0
    slot = core.carry[0, 0]
    assert core.targets()[0, 0] == core.n_cargo + slot
    target = core.target_cells()[0, 0]
    assert tuple(target) == tuple(core.to_cells(core.drop_cell[0, slot]))


def test_drop_zone_loads_saves_and_is_checked(tmp_path):
    layout = load_layout(depot(tmp_path))
    assert layout.drop_zone == ((0, 0), (0, 1), (0, 2), (0, 3))
    again = load_layout(save_layout(layout, tmp_path / "again.yaml"))
    assert again.drop_zone == layout.drop_zone and again == layout
    blocked = DEPOT.replace("{from: [0, 0], to: [0, 3]}", "[4, 1]")
    with pytest.raises(LayoutError, match="drop_zone"):
        load_layout(depot(tmp_path, blocked))


def test_lifelong_refuses_options_it_cannot_honour(tmp_path):
    path = depot(tmp_path)
    with pytest.raises(ConfigError, match="geodesic"):
        lifelong_env(path, guidance=False, rewards={"distance": "manhattan"})
    with pytest.raises(ConfigError, match="task must be one of"):
        lifelong_env(path, task="forever")
    env = lifelong_env(path)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="assigned by the world"):
        env.core.set_tours(np.array([0]), np.zeros((1, 3), np.int64), np.zeros((1, 3), np.int64))


# ---------------------------------------------------------------- one-shot MAPF tasks
MAPS = Path(__file__).resolve().parents[3] / "shared" / "data" / "mapf-benchmark"


def mapf_env(agents: int, scen: str = "empty-8-8-random-1.scen", **options):
    problem = load_problem(MAPS / "empty-8-8.map", MAPS / scen, agents)
    layout = load_movingai_map(MAPS / "empty-8-8.map")
    layout = layout.replace_agents(problem.starts, problem.goals)
    env = gym.make("warehouse/Custom-v0", layout=layout, task="mapf", guidance=True,
                   max_steps=64, **options).unwrapped
    return env, problem


def test_a_cbs_plan_replays_as_a_successful_mapf_episode_at_its_own_cost():
    env, problem = mapf_env(6)
    assert isinstance(env.core, MapfCore)
    plan = solve(problem.grid, problem.starts, problem.goals, solver="cbs", time_limit=30)
    env.reset(seed=0)
    actions = paths_to_actions(plan.paths)
    for joint in actions:
        _, _, terminated, truncated, info = env.step(joint)
        if terminated:
            break
    metrics = info["metrics"]
    assert terminated and not truncated and metrics["steps"] == len(actions)
    assert metrics["csr"] == 1.0 and metrics["isr"] == 1.0 and metrics["collisions"] == 0
    assert metrics["sum_of_costs"] == plan.sum_of_costs
    assert metrics["makespan"] == plan.makespan


def test_a_waiting_fleet_fails_mapf_with_its_individual_success_counted():
    env, problem = mapf_env(5)
    env.reset(seed=0)
    on_goal = (problem.starts == problem.goals).all(axis=1).mean()
    for _ in range(64):
        _, _, terminated, truncated, info = env.step(np.zeros(5, dtype=np.int64))
    assert truncated and not terminated
    metrics = info["metrics"]
    assert metrics["csr"] == 0.0 and metrics["isr"] == pytest.approx(on_goal)
    assert np.isnan(metrics["sum_of_costs"])
    assert env.core.targets()[0].tolist() == list(range(5))  # each its own goal


def test_mapf_refuses_goal_counts_other_than_the_fleet(tmp_path):
    with pytest.raises(ConfigError, match="n_cargo must equal n_vehicles"):
        gym.make("warehouse/Custom-v0", layout=depot(tmp_path), task="mapf", randomize=True,
                 n_vehicles=3, n_cargo=2)
    with pytest.raises(ConfigError, match="generated worlds have none"):
        gym.make("warehouse/Procedural-v0", task="mapf", n_vehicles=2, n_cargo=2)


def test_tasks_arriving_at_a_rate_wait_for_a_free_slot(tmp_path):
    path = depot(tmp_path)
    env = lifelong_env(path, task_rate=0.02, max_steps=300)
    core = env.core
    env.reset(seed=2)
    vacant_seen = False
    for _ in range(299):
        env.step(guided(core)[0])
        carried = (core.carry[0] >= 0).sum()
        held = core.alive[0].sum() + carried
        assert held <= 3 and core.left[0] == core.alive[0].sum()
        vacant_seen |= held < 3
        arrived = int((core.queue_time[0] <= core.steps[0]).sum())
        assert core.issued[0] - 3 <= arrived  # only tasks that have arrived are issued
    assert vacant_seen  # 0.02 tasks per step cannot keep three slots full
    snapshot = core.snapshot()
    assert "queue_time" in snapshot["arrays"]
    _, _, _, truncated, info = env.step(guided(core)[0])
    assert truncated and info["metrics"]["deliveries"] >= 1
    busy = lifelong_env(path, task_rate=1e3)
    busy.reset(seed=2)
    for _ in range(60):  # a stream faster than the fleet keeps every slot full
        busy.step(guided(busy.core)[0])
        assert busy.core.alive[0].sum() + (busy.core.carry[0] >= 0).sum() == 3
    with pytest.raises(ConfigError, match="task_rate sets lifelong task arrivals"):
        gym.make("warehouse/Custom-v0", layout=str(path), task_rate=0.5)


def test_min_cost_matching_is_optimal_against_brute_force():
    rng = np.random.default_rng(0)
    for _ in range(200):
        rows, cols = (int(x) for x in rng.integers(1, 6, 2))
        cost = rng.integers(0, 20, (rows, cols)).astype(float)
        match = min_cost_matching(cost)
        k = min(rows, cols)
        assert (match >= 0).sum() == k and len(set(match[match >= 0].tolist())) == k
        best = min(sum(cost[i, j] for i, j in zip(r, c, strict=True))
                   for r in itertools.combinations(range(rows), k)
                   for c in itertools.permutations(range(cols), k))
        assert sum(cost[i, match[i]] for i in range(rows) if match[i] >= 0) == best


def test_optimal_task_assignment_claims_no_more_distance_than_greedy(tmp_path):
    totals = {}
    for rule in ("greedy", "optimal"):
        env = lifelong_env(depot(tmp_path), task_assignment=rule, n_vehicles=4, n_cargo=6)
        env.reset(seed=9)
        core = env.core
        dist = core._pickup_distances(slice(None))[0]
        claims = core.claim[0]
        assert (claims >= 0).all() and len(set(claims.tolist())) == 4
        totals[rule] = int(dist[np.arange(4), claims].sum())
        for _ in range(40):
            env.step(guided(core)[0])
            check_invariants(core)
    assert totals["optimal"] <= totals["greedy"]
    with pytest.raises(ConfigError, match="task_assignment must be one of"):
        lifelong_env(depot(tmp_path), task_assignment="best")
