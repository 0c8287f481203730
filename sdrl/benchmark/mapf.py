"""``--task mapf``: one-shot MAPF instances of the field played as RL episodes.

A MovingAI ``.map`` and ``.scen`` with ``--vehicles K`` give one instance (its first K
agents), run in the env as ``task="mapf"`` (:mod:`warehouse.mapf`): success when every
vehicle stands on its own goal, POGEMA's ``csr`` and ``isr``, ``sum_of_costs`` and
``makespan``. A planner (CBS, LaCAM, ... of :mod:`planners.registry`) solves the instance
once within ``--time-limit`` and its plan is replayed in the env (one episode: the plan is
deterministic); a policy, shielded or not, plays ``--episodes`` episodes whose sampling is
seeded by ``--seed + i``. Every method is scored by the env, and ``soc_ratio`` divides a
successful episode's sum of costs by the instance's lower bound (the sum of the agents'
shortest-path distances), so methods are compared on one scale.
"""

from __future__ import annotations

import json
import re
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planners.actions import paths_to_actions
from planners.errors import PlannerError
from planners.scen import MapfProblem, load_problem
from planners.solvers import solve
from sdrl.benchmark.methods import Method, check_shielded
from sdrl.benchmark.metrics import mean_ci
from sdrl.benchmark.report import markdown_table
from sdrl.benchmark.suites import observation_options
from sdrl.common.envs import check_obs_dim
from sdrl.errors import TrainConfigError
from warehouse.atomic import write_atomic
from warehouse.textgrid import load_movingai_map
from warehouse.vector import WarehouseVectorEnv

MAPF_KEYS = ("csr", "isr", "sum_of_costs", "makespan", "soc_ratio", "collisions",
             "time_per_step_ms")
"""The per-episode keys the MAPF table aggregates."""
STEPS_PER_CELL = 4
"""Default horizon: this times ``rows + cols`` of the map."""
_UNSAFE = re.compile(r"[^A-Za-z0-9_.+-]+")


@dataclass(frozen=True)
class MapfInstance:
    """The first ``vehicles`` agents of a scenario on its map."""

    map: Path
    scen: Path
    vehicles: int

    @property
    def name(self) -> str:
        return f"{self.scen.stem}-k{self.vehicles}"

    def problem(self) -> MapfProblem:
        """The instance as the planners take it.

        Raises:
            TrainConfigError: an unreadable file, or too few agents in the scenario.
        """
        try:
            return load_problem(self.map, self.scen, self.vehicles)
        except PlannerError as exc:
            raise TrainConfigError(str(exc)) from None

    def env(self, problem: MapfProblem, horizon: int | None,
            options: Mapping[str, Any]) -> WarehouseVectorEnv:
        """One env of the instance (starts and goals fixed, ``task="mapf"``)."""
        layout = load_movingai_map(self.map).replace_agents(problem.starts, problem.goals)
        rows, cols = layout.shape
        steps = horizon if horizon is not None else STEPS_PER_CELL * (rows + cols)
        settings = {"guidance": True, **options, "task": "mapf", "randomize": False,
                    "max_steps": steps}
        return WarehouseVectorEnv(1, layout=layout, **settings)


def lower_bound(envs: WarehouseVectorEnv) -> int:
    """The sum of every vehicle's shortest-path distance to its goal."""
    envs.reset(seed=0)  # the instance is fixed: any seed puts every vehicle on its start
    core = envs.core
    return int(np.diagonal(core.distances(slice(None))[0]).sum())


def play(envs: WarehouseVectorEnv, decide: Any, seed: int) -> dict[str, Any]:
    """One episode from reset (``decide``: observations to ``(1, K)`` actions); the env's
    end metrics and the decision milliseconds per step."""
    obs, _ = envs.reset(seed=seed)
    seconds, steps = 0.0, 0
    while True:
        began = time.perf_counter()
        actions = decide(obs)
        seconds += time.perf_counter() - began
        obs, _, terminated, truncated, info = envs.step(actions)
        steps += 1
        if terminated[0] or truncated[0]:
            metrics = {k: float(v[0]) for k, v in info["metrics"].items()}
            return {**metrics, "time_per_step_ms": 1e3 * seconds / steps}


def planner_episode(method: Method, instance: MapfInstance, problem: MapfProblem,
                    envs: WarehouseVectorEnv, time_limit: float) -> dict[str, Any]:
    """The planner's plan replayed in the env (waits once the plan ends)."""
    assert method.planner is not None
    result = solve(problem.grid, problem.starts, problem.goals, solver=method.planner,
                   time_limit=time_limit)
    if not result.paths:
        envs.reset(seed=0)
        return {"csr": 0.0, "isr": None, "sum_of_costs": None, "makespan": None,
                "collisions": None, "time_per_step_ms": None, "status": result.status.value,
                "planning_s": result.runtime_s}
    plan = paths_to_actions(result.paths)
    step = iter(plan)

    def decide(obs: np.ndarray) -> np.ndarray:
        return next(step, np.zeros(instance.vehicles, dtype=np.int64))[None]

    row = play(envs, decide, 0)
    steps = max(len(plan), 1)
    row["time_per_step_ms"] = 1e3 * result.runtime_s / steps
    return {**row, "status": result.status.value, "planning_s": result.runtime_s}


def benchmark_mapf(method: Method, instance: MapfInstance, *, episodes: int, seed: int,
                   time_limit: float, horizon: int | None) -> dict[str, Any]:
    """Score ``method`` on ``instance``: the result object (``--json``).

    Raises:
        SdrlError: a shielded episode that collided (a bug of the shield).
    """
    problem = instance.problem()
    options: dict[str, Any] = {}
    if method.policy is not None:
        options = observation_options(method.policy.env)
        options.pop("assignment", None)
    envs = instance.env(problem, horizon, options)
    if method.policy is not None:
        check_obs_dim(envs, method.policy.obs_dim, "the checkpoint's policy")
    bound = lower_bound(envs)
    rows = []
    if method.planner is not None:
        rows.append({"seed": 0, **planner_episode(method, instance, problem, envs, time_limit)})
    else:
        for i in range(episodes):
            decide, _ = method.decide(seed + i, envs)
            rows.append({"seed": seed + i, **play(envs, decide, seed + i)})
    for row in rows:
        if row.get("collisions") is not None:
            row["collisions_per_vehicle"] = row["collisions"] / instance.vehicles
    check_shielded(method.shield, f"MAPF instance {instance.name}", rows)
    for row in rows:
        soc = row.get("sum_of_costs")
        row["soc_ratio"] = (soc / bound if soc is not None and not np.isnan(soc) and bound
                            else None)
        for key in ("sum_of_costs", "makespan"):
            if row.get(key) is not None and np.isnan(row[key]):
                row[key] = None
    return {
        "task": "mapf", "method": method.name, "kind": method.kind,
        "map": str(instance.map), "scen": str(instance.scen), "vehicles": instance.vehicles,
        "instance": instance.name, "lower_bound": bound, "episodes": len(rows),
        "info": method.info, "instances": rows,
        **{key: mean_ci([r.get(key) for r in rows]) for key in MAPF_KEYS},
    }


def _cell(value: Mapping[str, Any]) -> str:
    if value["mean"] is None:
        return "-"
    low, high = value["ci95"]
    return f"{value['mean']:.3g}" if low == high else (
        f"{value['mean']:.3g} [{low:.3g}, {high:.3g}]")


def format_mapf_table(result: Mapping[str, Any]) -> str:
    """The result as a markdown table (mean [95% bootstrap interval over episodes])."""
    note = (f"{result['instance']} on {Path(result['map']).name}: {result['vehicles']} "
            f"vehicles, lower bound {result['lower_bound']} (sum of distances); mean [95% "
            "bootstrap interval over episodes]; sum of costs and makespan over successful "
            "episodes")
    header = ["method", "episodes", *MAPF_KEYS]
    row = [result["method"], str(result["episodes"]), *(_cell(result[k]) for k in MAPF_KEYS)]
    return note + "\n\n" + markdown_table(header, [row])


def write_mapf_out(out_dir: Path, result: Mapping[str, Any]) -> Path:
    """Save ``result`` as ``results/<method>-<instance>.json`` and rewrite
    ``mapf-<instance>.md``: the table of every method saved there for the instance."""
    stem = _UNSAFE.sub("-", f"{result['method']}-{result['instance']}").strip("-")
    (out_dir / "results").mkdir(parents=True, exist_ok=True)
    write_atomic(out_dir / "results" / f"{stem}.json", json.dumps(result, indent=1))
    tables = []
    for path in sorted((out_dir / "results").glob("*.json")):
        try:
            saved = json.loads(path.read_text(encoding="utf-8"))
            if not (isinstance(saved, dict) and saved.get("task") == "mapf"
                    and saved.get("instance") == result["instance"]
                    and saved.get("map") == result["map"]):
                continue  # another task's result, or another instance's
            tables.append(format_mapf_table(saved))
        except (OSError, ValueError, KeyError, TypeError) as error:  # ValueError: bad JSON
            print(f"warning: {path} is not a MAPF result ({error}); left out of "
                  "the table", file=sys.stderr)
    rows = [t.split("\n")[-1] for t in tables]
    table = "\n".join([*tables[0].split("\n")[:-1], *rows])
    path = out_dir / f"mapf-{result['instance']}.md"
    write_atomic(path, table + "\n")
    return path
