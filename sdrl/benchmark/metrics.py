"""Benchmark metrics: one row per instance, measured from the env's own step infos, and
their means with 95% bootstrap intervals; and the shape a saved result must have to be drawn
(:func:`result_problem`).

A policy's episode and a planner's replayed plan are measured by the same
:class:`EpisodeTally` from the same ``info`` dicts, so the metrics agree by construction:

* ``success``: all cargo collected before the step limit (``completion_rate == 1``).
* ``completion_rate``: cargo collected / cargo of the instance.
* ``collisions_per_vehicle``: the env's ``collisions`` (one per vehicle that collided in a
  step) over the fleet size.
* ``steps``: the episode's length (the makespan of a success; the step limit otherwise).
* ``sum_of_costs``: of a success, the sum over vehicles of the step of the vehicle's last
  pick-up (0 for a vehicle that picked none), which for a replayed plan is the plan's sum of
  arrival times; of a failure, ``vehicles * steps`` (every vehicle charged the whole
  episode, the MAPF convention for unfinished agents).
* ``time_per_step_ms``: decision time per env step (the runner's, see :mod:`.run`).
* ``cost_ratio``: ``sum_of_costs`` over the reference planner's on the same instance, where
  both succeeded (:func:`join_reference`).
* ``makespan_ratio``: ``steps`` over the reference planner's, where both succeeded.

A planner that returns no plan, or a plan that stops before the episode ends, leaves its
vehicles standing: the episode counts to the step limit with what was collected so far.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

AGGREGATES = ("success_rate", "completion_rate", "collisions_per_vehicle", "steps",
              "sum_of_costs", "time_per_step_ms", "cost_ratio", "makespan_ratio")
"""The aggregated keys of a result, each ``{"mean", "ci95", "n"}``."""
ROW_KEY = {"success_rate": "success"}
"""The instance column behind an aggregate, where its name differs."""
BOOTSTRAP_RESAMPLES = 2000
COLLISION_TERMS = ("obstacle", "wall", "agent")


class EpisodeTally:
    """The first episode of each of ``num_envs`` envs, followed through the step infos.

    Args:
        num_envs: envs B of the (vector) env whose infos are observed.
        n_vehicles: vehicles per env.
        step_limits: ``(B,)`` step limit of each env's episode.
    """

    def __init__(self, num_envs: int, n_vehicles: int, step_limits: npt.ArrayLike):
        self.n = n_vehicles
        self.limits = np.asarray(step_limits, dtype=np.int64).reshape(num_envs)
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.last_pick = np.zeros((num_envs, n_vehicles), dtype=np.int64)
        self.picked = np.zeros(num_envs, dtype=np.int64)
        self.cargo_left = np.zeros(num_envs, dtype=np.int64)
        self.collisions = np.zeros(num_envs, dtype=np.int64)
        self.seconds = np.zeros(num_envs)
        self.metrics: list[dict[str, float] | None] = [None] * num_envs

    @property
    def live(self) -> np.ndarray:
        """``(B,)`` whether env ``i`` is still in its first episode."""
        return np.array([m is None for m in self.metrics])

    @property
    def done(self) -> bool:
        """Every env's first episode has ended."""
        return all(m is not None for m in self.metrics)

    def observe(self, info: Mapping[str, Any], seconds: float = 0.0) -> list[int]:
        """Take one vector step's ``info`` (env axis first); ``seconds`` of decision time are
        charged to each live env. Returns the envs whose first episode ended here."""
        live = self.live
        self.steps[live] += 1
        self.seconds[live] += seconds
        terms = info["reward_terms"]
        picks = (np.asarray(terms["pick"]) > 0) & live[:, None]
        self.last_pick = np.where(picks, self.steps[:, None], self.last_pick)
        self.picked += picks.sum(axis=1)
        self.cargo_left = np.where(live, np.asarray(info["cargo_left"]), self.cargo_left)
        hit = np.zeros_like(picks)
        for kind in COLLISION_TERMS:
            hit |= np.asarray(terms[kind]) < 0
        self.collisions += (hit & live[:, None]).sum(axis=1)
        ended = []
        if "_metrics" in info:
            for i in np.flatnonzero(np.asarray(info["_metrics"]) & live):
                self.metrics[i] = {k: float(v[i]) for k, v in info["metrics"].items()}
                ended.append(int(i))
        return ended

    def observe_single(self, info: Mapping[str, Any], seconds: float = 0.0) -> list[int]:
        """:meth:`observe` for a single env's ``info`` (B = 1)."""
        batched: dict[str, Any] = {
            "reward_terms": {k: np.asarray(v)[None] for k, v in info["reward_terms"].items()},
            "cargo_left": np.asarray([info["cargo_left"]]),
        }
        if "metrics" in info:
            batched["metrics"] = {k: np.asarray([v]) for k, v in info["metrics"].items()}
            batched["_metrics"] = np.array([True])
        return self.observe(batched, seconds)

    def row(self, i: int) -> dict[str, Any]:
        """The metrics of env ``i``'s first episode (see the module doc); an episode that
        did not end (no plan, or a plan that stopped early) runs to its step limit."""
        metrics = self.metrics[i]
        if metrics is not None:
            completion, steps = metrics["completion_rate"], int(metrics["steps"])
            collisions = metrics["collisions"]
        else:
            total = self.picked[i] + self.cargo_left[i]
            completion = float(self.picked[i] / total) if total else 0.0
            steps, collisions = int(self.limits[i]), float(self.collisions[i])
        success = bool(completion >= 1.0)
        cost = int(self.last_pick[i].sum()) if success else self.n * steps
        played = max(int(self.steps[i]), 1)
        return {"success": success, "completion_rate": float(completion),
                "collisions_per_vehicle": float(collisions) / self.n, "steps": steps,
                "sum_of_costs": cost, "time_per_step_ms": 1000.0 * self.seconds[i] / played}


def join_reference(row: dict[str, Any], reference: Mapping[str, Any] | None) -> dict[str, Any]:
    """``row`` with the reference planner's outcome and the ``cost_ratio`` (None unless both
    succeeded; 1.0 when the method is the reference itself, ``reference is row``)."""
    if reference is None:
        return {**row, "reference_success": None, "reference_sum_of_costs": None,
                "reference_steps": None, "cost_ratio": None, "makespan_ratio": None}
    ratio = makespan = None
    if row["success"] and reference["success"] and reference["sum_of_costs"] > 0:
        ratio = row["sum_of_costs"] / reference["sum_of_costs"]
        makespan = row["steps"] / max(reference["steps"], 1)
    return {**row, "reference_success": reference["success"],
            "reference_sum_of_costs": reference["sum_of_costs"],
            "reference_steps": reference["steps"], "cost_ratio": ratio,
            "makespan_ratio": makespan}


def mean_ci(values: Sequence[float | None], seed: int = 0) -> dict[str, Any]:
    """``{"mean", "ci95": [lo, hi], "n"}`` of ``values`` (None entries left out); the
    interval is the percentile bootstrap of the mean (2000 resamples, a fixed seed, so a
    result is reproducible); ``mean`` and ``ci95`` are None when there is no value."""
    data = np.array([v for v in values if v is not None], dtype=np.float64)
    if len(data) == 0:
        return {"mean": None, "ci95": None, "n": 0}
    rng = np.random.default_rng(seed)
    means = data[rng.integers(0, len(data), (BOOTSTRAP_RESAMPLES, len(data)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return {"mean": float(data.mean()), "ci95": [float(low), float(high)], "n": len(data)}


def aggregate(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Every :data:`AGGREGATES` key over the instance rows (a key a row lacks, as in results
    written before it existed, counts as no value)."""
    return {key: mean_ci([None if r.get(ROW_KEY.get(key, key)) is None
                          else float(r[ROW_KEY.get(key, key)]) for r in rows])
            for key in AGGREGATES}


GROUP_FIELDS = {"group": (str,), "vehicles": (int, type(None)), "episodes": (int,)}
"""What the tables and plots read of every group of a result, with the types allowed."""
RESULT_FIELDS = {"method": (str,), "suite": (str,), "groups": (list,), "instances": (list,),
                 "checkpoint": (str, type(None)), "global_step": (int, type(None)),
                 "reference": (str, type(None))}
"""What they read of a result itself (the last three may be missing)."""
_OPTIONAL = ("checkpoint", "global_step", "reference")
_JSON_NAMES = {dict: "object", list: "array", str: "string", int: "integer", float: "number",
               bool: "boolean", type(None): "null"}


def _kinds(kinds: tuple[type, ...]) -> str:
    return " or ".join(_JSON_NAMES[k] for k in kinds)


def _is_number(value: Any) -> bool:
    """A finite JSON number (json reads NaN and Infinity too; no table or IQM can use them)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _bad_aggregate(value: Any) -> bool:
    if not isinstance(value, dict) or not (value.get("mean") is None or
                                           _is_number(value["mean"])):
        return True
    ci95 = value.get("ci95")
    if value.get("mean") is None:
        return ci95 is not None
    return not (isinstance(ci95, list) and len(ci95) == 2 and all(map(_is_number, ci95)))


def result_problem(result: Any, aggregates: Sequence[str] = AGGREGATES,
                   group_fields: Mapping[str, tuple[type, ...]] = GROUP_FIELDS) -> str | None:
    """Why ``result`` (a parsed ``results/*.json``) is not a benchmark result the tables can
    draw, or None when it is one: the fields they read, of the right types, and every
    aggregate of ``aggregates`` it has shaped ``{"mean", "ci95"}``."""
    if not isinstance(result, dict):
        return f"holds a JSON {_JSON_NAMES.get(type(result), 'value')}, not a result object"
    for key, kinds in RESULT_FIELDS.items():
        if key not in result and key in _OPTIONAL:
            continue
        if not isinstance(result.get(key), kinds) or isinstance(result.get(key), bool):
            return f"has no {key!r} {_kinds(kinds)}"
    if not all(isinstance(part, dict) for part in [*result["groups"], *result["instances"]]):
        return "has a group or instance that is not an object"
    for group in result["groups"]:
        for key, kinds in group_fields.items():
            if not isinstance(group.get(key), kinds) or isinstance(group.get(key), bool):
                return f"has a group without a {key!r} {_kinds(kinds)}"
    for part in [result, *result["groups"]]:
        for key in aggregates:
            if key in part and _bad_aggregate(part[key]):
                return f"has a {key!r} that is not {{\"mean\", \"ci95\"}} of finite numbers"
    return None
