"""Lifelong expert episodes: a rolling-horizon planner drives the env step by step.

A lifelong episode (:mod:`warehouse.lifelong`) has no plan to compute up front: a task
appears whenever one is delivered. So the expert is closed-loop: at every step the lifelong
planner (:mod:`planners.lifelong`; ``rhcr``, Rolling-Horizon Collision Resolution, Li et al.
2021, by default, or ``pibt``, Okumura et al. 2022) is called on the env's current state —
the vehicles' cells, each vehicle's target under the world's own assignment (the point its
observation shows first, :meth:`~warehouse.lifelong.LifelongTasks.targets`) and the engine's
distance fields to those targets — and the joint action it returns is stepped in the env and
recorded. The planner is built afresh for every episode with seed 0 (RHCR with its default
window 10 and period 5, and its own per-replan time limit of 1 s), so an episode is a
function of the env's reset seed alone.

:func:`roll_out` plays such an episode from the env's current state to its step limit (or a
collision that ends it). The planning seconds of the whole episode are capped by the
generator's ``time_limit``; a rollout that runs past it, or in which a replan was stopped by
the planner's own time limit (the waiting vehicles it leaves would make the recorded actions
depend on the machine's speed), is a ``timeout``. :mod:`sdrl.experts.episode` keeps a rollout
only if it is not a timeout, the reset with its seed and a replay of its actions reproduce
every observation and reward exactly, it has zero collisions over the whole horizon, and at
least one task was delivered.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from planners.lifelong import LIFELONG_PLANNERS, LifelongPlanner, make_lifelong_planner
from planners.result import PlanStatus
from planners.shield.frame import Frame, GoalDistances
from warehouse.core import WarehouseCore
from warehouse.env import WarehouseEnv
from warehouse.geometry import FREE

DEFAULT_LIFELONG_PLANNER = "rhcr"
"""The expert planner of lifelong worlds."""
PLANNER_SEED = 0
"""Seed of the planner's tie-breaks, reset every episode (the env's seed decides the rest)."""
LIFELONG_METRICS = ("deliveries", "throughput", "service_time", "idle_fraction")
"""Episode metrics of the rollout kept in an attempt's metadata."""


def lifelong_planners() -> tuple[str, ...]:
    """The planners lifelong experts can be made with (``planners.lifelong``'s table)."""
    return tuple(LIFELONG_PLANNERS)


def planner_config(name: str) -> dict[str, Any]:
    """The settings planner ``name`` runs with for experts (its config's defaults but the
    seed, which is :data:`PLANNER_SEED`), as a JSON-able dict."""
    return asdict(LIFELONG_PLANNERS[name].config(seed=PLANNER_SEED))


def make_planner(name: str) -> LifelongPlanner:
    """A fresh planner ``name`` with :func:`planner_config`."""
    return make_lifelong_planner(name, **planner_config(name))


@dataclass(frozen=True)
class Rollout:
    """A lifelong episode played by a planner.

    Attributes:
        actions: ``(T, n)`` int64 joint actions stepped.
        observations: ``(T + 1, n, d)`` float32, the reset's and every step's.
        rewards: ``(T,)`` the env's rewards (the mean over vehicles).
        vehicle_rewards: ``(T, n)`` each vehicle's reward.
        terminations: ``(T,)`` bool.
        truncations: ``(T,)`` bool.
        positions: ``(T + 1, n, 2)`` ``(col, row)`` cells of the vehicles.
        metrics: the env's episode metrics (None: the rollout stopped before the episode
            ended, a timeout).
        meta: ``status`` (``solved`` or ``timeout``), ``solver`` (the planner's name),
            ``planning_time_s`` (seconds spent in the planner), ``planner_config`` and
            ``planner_stats`` (the planner's counters, e.g. RHCR's replans and timeouts).
    """

    actions: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    vehicle_rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    positions: np.ndarray
    metrics: dict[str, Any] | None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        """Whether the rollout is usable: it reached the episode's end within its time."""
        return self.meta["status"] == PlanStatus.SOLVED.value


def step_goals(core: WarehouseCore, env: int, frame: Frame) -> tuple[np.ndarray, GoalDistances]:
    """The planner's goals of env ``env`` now: ``(n,)`` flat target cells (-1: none) and the
    distance fields to them (:meth:`~warehouse.lifelong.LifelongTasks.targets`)."""
    targets = core.targets()[env]
    aim = np.maximum(targets, 0)
    cells = core.point_cells()[env][aim]  # type: ignore[attr-defined]
    goals = np.where(targets >= 0, cells, -1)
    rows = core.point_rows()[env][aim]
    return goals, GoalDistances(core.table, rows, core.cells_per_env)


def _timed_out(stats: dict[str, float]) -> bool:
    """Whether a replan of the planner was stopped by its own time limit."""
    return stats.get("timeouts", 0.0) > 0


def roll_out(env: WarehouseEnv, planner: str, time_limit: float) -> Rollout:
    """Play the lifelong episode ``env`` stands at (just reset) with ``planner`` until it
    ends, spending at most ``time_limit`` planning seconds (see the module doc)."""
    core = env.core
    controller = make_planner(planner)
    controller.reset(core.n_vehicles)
    frame = Frame.from_padded(core.static_of(0) == FREE, core.padded_cols)
    observations, positions = [core.observe()[0]], [core.positions()[0]]
    actions, rewards, vehicle_rewards, terminations, truncations = [], [], [], [], []
    metrics: dict[str, Any] | None = None
    spent = 0.0
    while metrics is None and spent <= time_limit and not _timed_out(controller.stats):
        goals, distances = step_goals(core, 0, frame)
        began = time.perf_counter()
        joint = controller(frame, core.cell[0], goals, distances)
        spent += time.perf_counter() - began
        obs, reward, terminated, truncated, info = env.step(joint)
        actions.append(joint)
        observations.append(obs)
        positions.append(core.positions()[0])
        rewards.append(reward)
        vehicle_rewards.append(info["vehicle_rewards"])
        terminations.append(terminated)
        truncations.append(truncated)
        if terminated or truncated:
            metrics = info["metrics"]
    stats = {k: float(v) for k, v in controller.stats.items()}
    finished = metrics is not None and spent <= time_limit and not _timed_out(stats)
    status = PlanStatus.SOLVED if finished else PlanStatus.TIMEOUT
    n = core.n_vehicles
    return Rollout(
        actions=np.asarray(actions, dtype=np.int64).reshape(-1, n),
        observations=np.asarray(observations, dtype=np.float32),
        rewards=np.asarray(rewards, dtype=np.float64),
        vehicle_rewards=np.asarray(vehicle_rewards, dtype=np.float64).reshape(-1, n),
        terminations=np.asarray(terminations, dtype=bool),
        truncations=np.asarray(truncations, dtype=bool),
        positions=np.asarray(positions, dtype=np.int64),
        metrics=metrics,
        meta={"status": status.value, "solver": planner, "planning_time_s": spent,
              "planner_config": planner_config(planner), "planner_stats": stats},
    )


def episode_facts(metrics: dict[str, Any]) -> dict[str, Any]:
    """The lifelong metrics of :data:`LIFELONG_METRICS` as JSON-able numbers (NaN: None)."""
    facts = {}
    for key in LIFELONG_METRICS:
        value = float(metrics[key])
        facts[key] = value if np.isfinite(value) else None
    facts["deliveries"] = int(metrics["deliveries"])
    return facts
