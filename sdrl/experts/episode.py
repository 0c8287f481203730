"""One expert episode: reset with a seed, plan the cargo tours, replay and verify in the env.

Lifelong envs have no tours to plan: their expert is a lifelong planner playing the episode
step by step (:mod:`sdrl.experts.lifelong_play`), and the replay of its recorded actions from
the same reset seed must reproduce its every observation and reward."""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planners.actions import paths_to_actions
from planners.continuous.fleet import plan_ompl_tours
from planners.grid.graph import GridMap
from planners.grid.tours import plan_cargo_tours
from sdrl.experts.lifelong_play import Rollout, episode_facts, lifelong_planners, roll_out
from sdrl.experts.spec import OMPL, ExpertSpec, Planner, planner_for_task
from warehouse.env import WarehouseEnv
from warehouse.errors import WarehouseError


@dataclass(frozen=True)
class Attempt:
    """A finished attempt: metadata, and the recorded arrays when it was kept.

    ``meta`` has ``kept``, ``reason`` (why not kept, else ``"ok"``), ``seed``, ``planner``,
    ``planning_time_s``, ``steps`` and the :attr:`PlannedEpisode.meta` keys (lifelong: the
    :class:`~sdrl.experts.lifelong_play.Rollout` meta keys, and once replayed the episode's
    ``deliveries``, ``throughput``, ``service_time`` and ``idle_fraction``). ``arrays`` has
    ``observations (T + 1, n, d)``, ``actions (T, n)``, ``rewards (T,)``,
    ``terminations (T,)``, ``truncations (T,)`` and ``vehicle_rewards (T, n)``.
    """

    index: int
    meta: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


def _env(spec: ExpertSpec, state: dict[str, Any]) -> WarehouseEnv:
    if state.get("spec") != spec.env:
        state["env"] = spec.env.make()
        state["spec"] = spec.env
    return state["env"]


@dataclass(frozen=True)
class PlannedEpisode:
    """A plan of the env's current instance.

    Attributes:
        actions: ``(T, n)`` joint env actions, None if the planner failed.
        meta: ``status``, ``solver``, ``makespan`` (the plan's last arrival, in env steps),
            ``sum_of_costs`` (lattice: the vehicles' arrival steps added up; continuous: the
            paths' metres), ``cost`` (the same), ``lower_bound`` (a proved bound on the sum
            of costs of any plan: lattice, over every cargo assignment), and on the lattice
            ``makespan_lower_bound`` (the same for the makespan: no policy collects all
            cargo in fewer steps).
        paths: per vehicle, the planned path as ``(P, 2)`` points in metres (empty on failure).
    """

    actions: np.ndarray | None
    meta: dict[str, Any]
    paths: tuple[np.ndarray, ...] = ()


def plan_episode(env: WarehouseEnv, planner: Planner, time_limit: float,
                 sampler: str = "bitstar", cache: dict[str, Any] | None = None) -> PlannedEpisode:
    """Plan the instance ``env`` was reset to, in the env's motion model.

    A lattice ``planner`` (:func:`~sdrl.experts.spec.lattice_planners`) plans the lattice
    tours (:func:`planners.grid.tours.plan_cargo_tours`); ``ompl`` plans with the sampling
    planners (``sampler``) for either model. ``cache`` (a per-process dict) keeps the lattice
    of a layout whose obstacles stay from one episode to the next. On a lifelong env
    (where ``auto`` means ``rhcr``) the lifelong planner plays the episode from the env's
    state (:func:`~sdrl.experts.lifelong_play.roll_out`), which is then restored.

    Raises:
        GenerationError: a planner of the other task (:func:`~sdrl.experts.spec.planner_for_task`).
    """
    planner = planner_for_task(planner, env.config.task)
    if planner in lifelong_planners():
        return _play_lifelong(env, planner, time_limit)
    layout = env.current_layout()
    if planner == OMPL:
        # Seeded by the instance, not the reset seed: one instance, one expert (a fixed
        # scenario's episodes then all show the learner the same demonstration).
        instance_seed = zlib.crc32(repr((layout.vehicles, layout.cargo)).encode())
        plan = plan_ompl_tours(layout, env.config, planner=sampler, time_limit=time_limit,
                               seed=instance_seed)
        meta = {"status": plan.status.value, "solver": f"ompl-{plan.planner}",
                "cost": plan.length, "sum_of_costs": plan.length,
                "makespan": len(plan.actions) if plan.status.solved else None,
                "lower_bound": plan.lower_bound, "makespan_lower_bound": None}
        if not plan.status.solved:
            return PlannedEpisode(None, meta)
        return PlannedEpisode(np.asarray(plan.actions), meta, plan.paths)
    result = plan_cargo_tours(layout, time_limit=time_limit, solver=planner,
                              grid=_grid(env, cache))
    assignment = result.assignment
    meta = {"status": result.status.value, "solver": result.solver,
            "cost": result.sum_of_costs, "sum_of_costs": result.sum_of_costs,
            "makespan": result.makespan, "lower_bound": result.lower_bound,
            "makespan_lower_bound": assignment.makespan_lower_bound if assignment else None}
    if not result.status.solved:
        return PlannedEpisode(None, meta)
    paths = tuple((np.asarray(p, dtype=np.float64) + 0.5) * layout.cell_size
                  for p in result.paths)
    return PlannedEpisode(paths_to_actions(result.paths), meta, paths)


def _play_lifelong(env: WarehouseEnv, planner: Planner, time_limit: float) -> PlannedEpisode:
    """The lifelong planner's episode from the env's state, the env put back afterwards."""
    snapshot = env.core.snapshot()
    rollout = roll_out(env, planner, time_limit)
    env.core.restore(snapshot)
    meta = {**_no_bounds(), **rollout.meta}
    if not rollout.solved:
        return PlannedEpisode(None, meta)
    cell_size = env.layout.cell_size
    paths = tuple((rollout.positions[:, i].astype(np.float64) + 0.5) * cell_size
                  for i in range(rollout.positions.shape[1]))
    return PlannedEpisode(rollout.actions, meta, paths)


def _no_bounds() -> dict[str, Any]:
    """The tour planners' cost and bound keys, which a lifelong episode has none of."""
    return dict.fromkeys(("cost", "sum_of_costs", "makespan", "lower_bound",
                          "makespan_lower_bound"))


def _grid(env: WarehouseEnv, cache: dict[str, Any] | None) -> GridMap:
    """The lattice of the env's layout, rebuilt only when the layout object changes (every
    episode of a procedural env, never for a fixed layout)."""
    layout = env.layout
    if cache is not None and cache.get("grid_layout") is layout:
        return cache["grid"]
    grid = GridMap.from_layout(layout)
    if cache is not None:
        cache.update(grid_layout=layout, grid=grid)
    return grid


def plan_and_replay(
    spec: ExpertSpec, index: int, seed: int, state: dict[str, Any], record: bool = True,
    observe: Callable[[dict[str, Any]], None] | None = None,
) -> Attempt:
    """Plan the episode reset with ``seed`` and keep it if its replay is a clean success.

    A collect episode is kept if its replay collects all cargo with zero collisions. A
    lifelong episode (``spec.lifelong``) is played by the lifelong planner first; it is kept
    if the planner kept to its time, the replay from a fresh reset with ``seed`` reproduces
    the played episode exactly (every observation and reward), it has zero collisions over
    the whole horizon and at least one task was delivered.

    Args:
        spec: the generation settings (scenario/layout, planner, time limit).
        index: the attempt's index, stored with it.
        seed: the env reset seed.
        state: a per-process cache (holds the env between attempts).
        record: store observations and the other arrays (False: only verify).
        observe: called with the ``info`` of every replayed step (e.g. to measure the
            episode as a policy's is measured, :mod:`sdrl.benchmark`).
    """
    env = _env(spec, state)
    obs, _ = env.reset(seed=seed)
    meta: dict[str, Any] = {"kept": False, "seed": seed, "planner": spec.planner, "steps": 0}
    rollout: Rollout | None = None
    began = time.perf_counter()
    if spec.lifelong:
        rollout = roll_out(env, spec.planner, spec.time_limit)
        planned = PlannedEpisode(rollout.actions if rollout.solved else None,
                                 {**_no_bounds(), **rollout.meta})
        meta.update(planned.meta)  # its planning time: the planner's own seconds
    else:
        planned = plan_episode(env, spec.planner, spec.time_limit, spec.sampler, state)
        meta.update(planned.meta, planning_time_s=time.perf_counter() - began)
    if planned.actions is None:
        return Attempt(index, {**meta, "reason": f"planner {meta['status']}"})
    if rollout is not None:
        obs, _ = env.reset(seed=seed)  # the replay starts from the seed alone
    replay = _replay(env, obs, planned.actions, record, observe, rollout)
    episode = replay.metrics
    if replay.differs is not None:
        return Attempt(index, {**meta, "reason": f"replay: differs from the played episode at "
                                                 f"step {replay.differs}"})
    if episode is None:
        return Attempt(index, {**meta, "reason": "replay: plan ended before the episode"})
    meta["steps"] = int(episode["steps"])
    if rollout is not None:
        meta.update(episode_facts(episode))
    if episode["collisions"] > 0:
        return Attempt(index, {**meta, "reason": "replay: collision"})
    if rollout is not None and episode["deliveries"] < 1:
        return Attempt(index, {**meta, "reason": "replay: no delivery"})
    if rollout is None and episode["completion_rate"] < 1.0:
        why = f"step limit {meta['steps']} reached" if replay.truncated else "cargo left"
        return Attempt(index, {**meta, "reason": f"replay: {why}"})
    meta.update(kept=True, reason="ok", episode_return=float(episode["return"]))
    if not record:
        return Attempt(index, meta)
    return Attempt(index, meta, replay.arrays(planned.actions, env.n_vehicles))


ARRAY_KEYS = ("observations", "actions", "rewards", "vehicle_rewards", "terminations",
              "truncations")
"""The recorded arrays of a kept :class:`Attempt`."""


def verify_attempt(spec: ExpertSpec, attempt: Attempt, state: dict[str, Any]) -> str | None:
    """Why a kept attempt read back from disk must not go into a dataset, or None.

    Whatever wrote it, its seed must be its index's, its arrays exactly the known keys with
    finite values, and a fresh replay of its actions from that seed must record the same
    arrays bit for bit and pass the keep rule of :func:`plan_and_replay` with the same
    step count (lifelong: the same deliveries and throughput).
    """
    meta, arrays = attempt.meta, attempt.arrays
    if meta.get("kept") is not True or meta.get("seed") != spec.attempt_seed(attempt.index):
        return f"its metadata is not a kept attempt of seed {spec.attempt_seed(attempt.index)}"
    if sorted(arrays) != sorted(ARRAY_KEYS):
        return f"it holds arrays {sorted(arrays)}, not {sorted(ARRAY_KEYS)}"
    if any(a.dtype.kind not in "biuf" or not np.isfinite(a).all() for a in arrays.values()):
        return "it holds values that are not finite numbers"
    actions = arrays["actions"]
    env = _env(spec, state)
    obs, _ = env.reset(seed=int(meta["seed"]))
    if actions.ndim != 2 or actions.shape[1:] != (env.n_vehicles,) or len(actions) == 0:
        return f"its actions {actions.shape} are not (T, {env.n_vehicles}) with T >= 1"
    try:
        replay = _replay(env, obs, actions, True, None, None)
    except WarehouseError as exc:
        return f"its actions do not step the env ({exc})"
    recorded = replay.arrays(actions, env.n_vehicles)
    for key in ARRAY_KEYS:
        if recorded[key].shape != arrays[key].shape or not np.array_equal(recorded[key],
                                                                           arrays[key]):
            return f"its {key} differ from a replay of its actions"
    episode = replay.metrics
    if episode is None or int(episode["steps"]) != meta.get("steps"):
        return "its replay does not end the episode where it says"
    if episode["collisions"] > 0:
        return "its replay collides"
    if spec.lifelong:
        facts = episode_facts(episode)
        if episode["deliveries"] < 1 or any(meta.get(k) != v for k, v in facts.items()):
            return "its replay does not deliver what it says"
    elif episode["completion_rate"] < 1.0:
        return "its replay leaves cargo"
    return None


@dataclass
class _Replay:
    """What a replay recorded: the arrays of :class:`Attempt`, the last step's metrics and
    truncation, and the first step (if any) at which it left the played episode."""

    observations: list[np.ndarray]
    rewards: list[float] = field(default_factory=list)
    vehicle_rewards: list[np.ndarray] = field(default_factory=list)
    terminations: list[bool] = field(default_factory=list)
    truncations: list[bool] = field(default_factory=list)
    metrics: dict[str, Any] | None = None
    truncated: bool = False
    differs: int | None = None

    def arrays(self, actions: np.ndarray, n: int) -> dict[str, np.ndarray]:
        return {
            "observations": np.asarray(self.observations, dtype=np.float32),
            "actions": np.asarray(actions[: len(self.rewards)], dtype=np.int64).reshape(-1, n),
            "rewards": np.asarray(self.rewards, dtype=np.float64),
            "vehicle_rewards": np.asarray(self.vehicle_rewards, dtype=np.float64).reshape(-1, n),
            "terminations": np.asarray(self.terminations, dtype=bool),
            "truncations": np.asarray(self.truncations, dtype=bool),
        }


def _replay(env: WarehouseEnv, obs: np.ndarray, actions: np.ndarray, record: bool,
            observe: Callable[[dict[str, Any]], None] | None,
            played: Rollout | None) -> _Replay:
    """Step ``actions`` from ``obs`` until the episode ends, comparing each step with the
    ``played`` episode (lifelong) and stopping at the first step that differs."""
    replay = _Replay([obs])
    if played is not None and not np.array_equal(obs, played.observations[0]):
        replay.differs = 0
        return replay
    info: dict[str, Any] = {}
    for t, joint in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(joint)
        replay.truncated = truncated
        if observe is not None:
            observe(info)
        if played is not None and (reward != played.rewards[t]
                                   or not np.array_equal(obs, played.observations[t + 1])):
            replay.differs = t + 1
            return replay
        if record:
            replay.observations.append(obs)
            replay.rewards.append(reward)
            replay.vehicle_rewards.append(info["vehicle_rewards"])
            replay.terminations.append(terminated)
            replay.truncations.append(truncated)
        if terminated or truncated:
            break
    replay.metrics = info.get("metrics")
    return replay
