"""One expert episode: reset with a seed, plan the cargo tours, replay and verify in the env."""

from __future__ import annotations

import time
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planners.actions import paths_to_actions
from planners.continuous.fleet import plan_ompl_tours
from planners.grid.tours import plan_cargo_tours
from sdrl.experts.spec import ExpertSpec, Planner
from warehouse.env import WarehouseEnv


@dataclass(frozen=True)
class Attempt:
    """A finished attempt: metadata, and the recorded arrays when it was kept.

    ``meta`` has ``kept``, ``reason`` (why not kept, else ``"ok"``), ``seed``, ``planner``,
    ``status``, ``cost``, ``lower_bound``, ``planning_time_s`` and ``steps``. ``arrays`` has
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
        meta: ``status``, ``solver``, ``cost`` and ``lower_bound``.
        paths: per vehicle, the planned path as ``(P, 2)`` points in metres (empty on failure).
    """

    actions: np.ndarray | None
    meta: dict[str, Any]
    paths: tuple[np.ndarray, ...] = ()


def plan_episode(env: WarehouseEnv, planner: Planner, time_limit: float,
                 sampler: str = "bitstar") -> PlannedEpisode:
    """Plan the instance ``env`` was reset to, in the env's motion model.

    ``planner`` ``cbs`` or ``prioritized`` plan lattice tours; ``ompl`` plans with the
    sampling planners (``sampler``) for either model.
    """
    layout = env.current_layout()
    if planner == "ompl":
        # Seeded by the instance, not the reset seed: one instance, one expert (a fixed
        # scenario's episodes then all show the learner the same demonstration).
        instance_seed = zlib.crc32(repr((layout.vehicles, layout.cargo)).encode())
        plan = plan_ompl_tours(layout, env.config, planner=sampler, time_limit=time_limit,
                               seed=instance_seed)
        meta = {"status": plan.status.value, "solver": f"ompl-{plan.planner}",
                "cost": plan.length, "lower_bound": plan.lower_bound}
        if not plan.status.solved:
            return PlannedEpisode(None, meta)
        return PlannedEpisode(np.asarray(plan.actions), meta, plan.paths)
    result = plan_cargo_tours(layout, time_limit=time_limit, solver=planner)
    meta = {"status": result.status.value, "solver": result.solver,
            "cost": result.sum_of_costs, "lower_bound": result.lower_bound}
    if not result.status.solved:
        return PlannedEpisode(None, meta)
    paths = tuple((np.asarray(p, dtype=np.float64) + 0.5) * layout.cell_size
                  for p in result.paths)
    return PlannedEpisode(paths_to_actions(result.paths), meta, paths)


def plan_and_replay(
    spec: ExpertSpec, index: int, seed: int, state: dict[str, Any], record: bool = True
) -> Attempt:
    """Plan the episode reset with ``seed`` and keep it if its replay is a clean success.

    Args:
        spec: the generation settings (scenario/layout, planner, time limit).
        index: the attempt's index, stored with it.
        seed: the env reset seed.
        state: a per-process cache (holds the env between attempts).
        record: store observations and the other arrays (False: only verify).
    """
    env = _env(spec, state)
    obs, _ = env.reset(seed=seed)
    meta: dict[str, Any] = {"kept": False, "seed": seed, "planner": spec.planner, "steps": 0}
    began = time.perf_counter()
    planned = plan_episode(env, spec.planner, spec.time_limit, spec.sampler)
    meta.update(planned.meta, planning_time_s=time.perf_counter() - began)
    if planned.actions is None:
        return Attempt(index, {**meta, "reason": f"planner {meta['status']}"})
    actions = planned.actions
    observations, rewards, vehicle_rewards, terminations, truncations = [obs], [], [], [], []
    info: dict[str, Any] = {}
    for joint in actions:
        obs, reward, terminated, truncated, info = env.step(joint)
        if record:
            observations.append(obs)
            rewards.append(reward)
            vehicle_rewards.append(info["vehicle_rewards"])
            terminations.append(terminated)
            truncations.append(truncated)
        if terminated or truncated:
            break
    episode = info.get("episode")
    if episode is None:
        return Attempt(index, {**meta, "reason": "replay: plan ended before the episode"})
    meta["steps"] = int(episode["steps"])
    if episode["collisions"] > 0:
        return Attempt(index, {**meta, "reason": "replay: collision"})
    if episode["completion_rate"] < 1.0:
        return Attempt(index, {**meta, "reason": "replay: cargo left"})
    meta.update(kept=True, reason="ok", episode_return=float(episode["return"]))
    if not record:
        return Attempt(index, meta)
    n = env.n_vehicles
    arrays: dict[str, np.ndarray] = {
        "observations": np.asarray(observations, dtype=np.float32),
        "actions": np.asarray(actions[: len(rewards)], dtype=np.int64).reshape(-1, n),
        "rewards": np.asarray(rewards, dtype=np.float64),
        "vehicle_rewards": np.asarray(vehicle_rewards, dtype=np.float64).reshape(-1, n),
        "terminations": np.asarray(terminations, dtype=bool),
        "truncations": np.asarray(truncations, dtype=bool),
    }
    return Attempt(index, meta, arrays)
