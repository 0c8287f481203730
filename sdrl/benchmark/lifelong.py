"""The lifelong benchmark (``--task lifelong``): a method runs never-ending pickup-and-drop
tasks (:mod:`warehouse.lifelong`) for a fixed horizon and is scored by throughput.

Every episode is the single lifelong env reset with the episode's seed, so every method
meets the same layout, starts and task stream (the stream is a function of the env's seed;
the ``tasks_digest`` column fingerprints the starts and the first tasks), and task
assignment is the world's, the same for all: the benchmark compares motion. The metrics
are the env's own end-of-episode ``info["metrics"]`` (deliveries, throughput, service
time, collisions, idle share; docs/lifelong.md), whatever drives the vehicles:

* **lifelong planners** (:data:`planners.lifelong.LIFELONG_PLANNERS`: ``rhcr``, Li et al.
  2021, windowed prioritized planning every ``period`` steps; ``pibt``, Okumura et al.
  2022, each step) are called once per step with the engine's frame, the vehicles' cells,
  their targets' cells and the distance fields to them, and their joint action is executed;
* **policies** (a checkpoint's network, or the random and shortest-path baselines) act on
  their observations as in the collect benchmark, optionally under a collision shield
  (:class:`sdrl.deploy.controller.Controller`); a shielded episode with a collision is a bug
  and raises.

``time_per_step_ms`` is the wall time of the decision per executed step: a planner's call
with the reading of its inputs (an RHCR step that replans carries the replan), a policy's
forward pass with the shield. Episodes run one at a time (no batching across episodes), so
a policy's time is that of one warehouse, as a planner's.

The first ``record`` episodes of each group keep a :class:`LifelongTrace` (the vehicles'
cells, the waiting items, cumulative deliveries, and per-cell visit and wait counts) for
the Rerun recordings of :mod:`sdrl.benchmark.report`.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from tqdm import tqdm

from planners.errors import PlannerError
from planners.lifelong import LIFELONG_PLANNERS, LifelongPlanner, make_lifelong_planner
from planners.shield import ShieldName
from planners.shield.frame import Frame, GoalDistances
from sdrl.benchmark.methods import Method, check_shielded
from sdrl.benchmark.metrics import mean_ci
from sdrl.benchmark.suites import LifelongGroup
from sdrl.common.envs import check_obs_dim
from sdrl.common.progress import bar_disabled
from sdrl.common.shielding import Shielder
from sdrl.deploy.controller import Controller
from sdrl.errors import SdrlError, TrainConfigError
from sdrl.reporting.viz import LifelongTrace
from warehouse.geometry import FREE
from warehouse.layout import Layout
from warehouse.lifelong import LifelongTasks
from warehouse.vector import WarehouseVectorEnv

LIFELONG_AGGREGATES = ("throughput", "throughput_per_vehicle", "service_time",
                       "collisions_per_vehicle", "idle_fraction", "time_per_step_ms")
"""The aggregated keys of a lifelong result, each ``{"mean", "ci95", "n"}`` over episodes."""
ENV_METRICS = ("deliveries", "throughput", "throughput_per_vehicle", "service_time",
               "collisions_per_vehicle", "idle_fraction", "completion_rate", "steps")
"""The env's end-of-episode metrics copied into each row (``service_time`` None when
nothing was delivered)."""
Decide = Callable[[np.ndarray], np.ndarray]
"""``(1, K, obs_dim)`` observations to ``(1, K)`` actions."""


@dataclass(frozen=True)
class LifelongMethod:
    """What drives the vehicles.

    Attributes:
        name: its label in results, tables and plots (``rhcr(w10,h5)``, ``pibt``,
            ``sdrl+pibt``).
        planner: a lifelong planner's registry name, for a planner method.
        options: the planner's config fields.
        policy: the policy method (a checkpoint, random or shortest; its shield), for a
            policy method.
    """

    name: str
    planner: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    policy: Method | None = None

    def __post_init__(self) -> None:
        if (self.planner is None) == (self.policy is None):
            raise SdrlError("a lifelong method is a planner or a policy, exactly one")

    @property
    def kind(self) -> str:
        return "planner" if self.planner is not None else "policy"

    @property
    def shield(self) -> ShieldName:
        return self.policy.shield if self.policy is not None else "none"

    @property
    def info(self) -> dict[str, Any]:
        """What identifies it in a result (the planner and its options, or the policy's
        checkpoint, training env, greedy and shield)."""
        if self.planner is not None:
            return {"planner": self.planner, "options": dict(self.options)}
        assert self.policy is not None
        return {"shield": self.policy.shield, "greedy": self.policy.greedy,
                "baseline": None if self.policy.policy is not None else self.policy.baseline,
                **self.policy.info}

    def planner_instance(self) -> LifelongPlanner:
        """A fresh controller of the planner."""
        assert self.planner is not None
        return make_lifelong_planner(self.planner, **self.options)


def planner_label(name: str, options: Mapping[str, Any]) -> str:
    """A planner's label from its config: ``rhcr(w10,h5)`` for a windowed planner (window w,
    period h), else its name."""
    if "window" in options and "period" in options:
        return f"{name}(w{options['window']},h{options['period']})"
    return name


def planner_method(name: str, given: Mapping[str, Any], label: str | None = None
                   ) -> LifelongMethod:
    """The lifelong planner ``name`` with the options ``given`` (None values: its
    defaults); options its config lacks are refused.

    Raises:
        TrainConfigError: an unknown planner, an option it has not, or a bad value.
    """
    entry = LIFELONG_PLANNERS.get(name)
    if entry is None:
        raise TrainConfigError(f"--planner {name} is not a lifelong planner; for --task "
                               f"lifelong choose {'|'.join(LIFELONG_PLANNERS)}")
    default = entry.config()
    names = [f.name for f in fields(entry.config)]
    extra = sorted(k for k, v in given.items() if v is not None and k not in names)
    if extra:
        flags = " and ".join("--" + k.replace("_", "-") for k in extra)
        raise TrainConfigError(f"{flags}: not an option of lifelong planner {name} (its "
                               f"options: {', '.join(names)})")
    options = {k: given[k] if given.get(k) is not None else getattr(default, k) for k in names}
    try:
        make_lifelong_planner(name, **options)
    except PlannerError as exc:
        raise TrainConfigError(str(exc)) from exc
    return LifelongMethod(label or planner_label(name, options), planner=name, options=options)


# ---------------------------------------------------------------------- deciders
class PlannerDriver:
    """A lifelong planner fed from env 0 of a lattice engine (see the module doc)."""

    def __init__(self, planner: LifelongPlanner, core: LifelongTasks):
        self.planner, self.core = planner, core
        engine: Any = core
        self.frame = Frame.from_padded(engine.static_of(0) == FREE, engine.padded_cols)
        planner.reset(core.n_vehicles)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        core = self.core
        target = core.targets()[0]
        point = np.maximum(target, 0)
        goals = np.where(target >= 0, core.point_cells()[0][point], -1)
        distances = GoalDistances(core.table, core.point_rows()[0][point], core.cells_per_env)
        return self.planner(self.frame, core.cell[0], goals, distances)[None]

    def stats(self) -> dict[str, float]:
        return {f"planner_{k}": float(v) for k, v in self.planner.stats.items()}


# ---------------------------------------------------------------------- traces
class TraceRecorder:
    """Builds a :class:`LifelongTrace` from env 0 of a lifelong engine, a step at a time:
    :meth:`before` reads the state a step starts from, :meth:`after` the step's info."""

    def __init__(self, core: LifelongTasks, layout: Layout, cells: np.ndarray):
        self.core, self.layout = core, layout
        self.cells = [np.asarray(cells, dtype=np.int64)]
        self.carrying: list[np.ndarray] = []
        self.items: list[np.ndarray] = []
        self.deliveries = [0]
        rows, cols = layout.shape
        self.visits = np.zeros((rows, cols), dtype=np.int64)
        self.waits = np.zeros((rows, cols), dtype=np.int64)
        self.busy = np.zeros(core.n_vehicles, dtype=bool)

    def before(self) -> None:
        core: Any = self.core
        self.carrying.append(core.carry[0] >= 0)
        self.items.append(core.to_cells(core.cargo_cell[0][core.alive[0]]))
        self.busy = (core.carry[0] >= 0) | (core.claim[0] >= 0)

    def after(self, info: Mapping[str, Any], delivered: int) -> None:
        here = np.asarray(info["positions"][0], dtype=np.int64)
        np.add.at(self.visits, (here[:, 1], here[:, 0]), 1)
        stayed = self.busy & (here == self.cells[-1]).all(axis=1)
        np.add.at(self.waits, (here[stayed, 1], here[stayed, 0]), 1)
        self.cells.append(here)
        self.deliveries.append(delivered)

    def trace(self, group: str, seed: int) -> LifelongTrace:
        carrying = [*self.carrying, self.carrying[-1]] if self.carrying else self.carrying
        items = [*self.items, self.items[-1]] if self.items else self.items
        return LifelongTrace(group, seed, self.layout, np.stack(self.cells),
                             np.stack(carrying), items, np.array(self.deliveries),
                             self.visits, self.waits)


def tasks_digest(core: LifelongTasks) -> str:
    """A fingerprint of env 0's episode at its start: the ``(col, row)`` cells of the
    vehicles, of the open tasks and of the queued ones (equal for every method on one seed,
    whatever padding its observation options give the engine)."""
    engine: Any = core
    digest = hashlib.sha256()
    for flat in (core.cell[0], core.cargo_cell[0], core.drop_cell[0], core.queue_pick[0],
                 core.queue_drop[0]):
        cells = np.ascontiguousarray(engine.to_cells(flat), dtype=np.int64)
        digest.update(cells.tobytes())
    return digest.hexdigest()[:12]


# ---------------------------------------------------------------------- running
def run_episode(method: LifelongMethod, group: LifelongGroup, envs: WarehouseVectorEnv,
                layout: Layout, seed: int, record: bool
                ) -> tuple[dict[str, Any], LifelongTrace | None]:
    """One episode of ``method`` in ``envs`` reset with ``seed``: its row and, if
    ``record``, its trace."""
    obs, info = envs.reset(seed=seed)
    core: Any = envs.core
    digest = tasks_digest(core)
    shielded: Controller | Shielder | None = None
    driver = None
    if method.planner is not None:
        driver = PlannerDriver(method.planner_instance(), core)
        decide: Decide = driver
    else:
        assert method.policy is not None
        decide, shielded = method.policy.decide(seed, envs)
    recorder = TraceRecorder(core, layout, info["positions"][0]) if record else None
    seconds, played = 0.0, 0
    while True:
        if recorder is not None:
            recorder.before()
        began = time.perf_counter()
        actions = decide(obs)
        seconds += time.perf_counter() - began
        played += 1
        obs, _, _, _, info = envs.step(actions)
        ended = bool(np.asarray(info.get("_metrics", [False]))[0])
        if recorder is not None:  # the engine was reset after the last step: use the metrics
            recorder.after(info, int(info["metrics"]["deliveries"][0]) if ended
                           else int(core.delivered[0]))
        if ended:
            metrics = {k: float(v[0]) for k, v in info["metrics"].items()}
            break
    row: dict[str, Any] = {
        "group": group.name, "world": group.world, "seed": seed, "layout": layout.name,
        "vehicles": group.vehicles, "tasks": group.tasks, "horizon": group.horizon,
        "tasks_digest": digest,
        **{k: _finite(metrics[k]) for k in ENV_METRICS},
        "time_per_step_ms": 1000.0 * seconds / max(played, 1), "shield": method.shield,
    }
    row["deliveries"], row["steps"] = int(metrics["deliveries"]), int(metrics["steps"])
    if driver is not None:
        row.update(driver.stats())
    if shielded is not None:
        row["handovers"] = int(shielded.handovers[0])
        row["planner_share"] = float(shielded.planner_share[0])
    trace = recorder.trace(group.name, seed) if recorder is not None else None
    return row, trace


def _finite(value: float) -> float | None:
    return None if math.isnan(value) else value


def open_env(method: LifelongMethod, group: LifelongGroup, layout: Layout
             ) -> WarehouseVectorEnv:
    """The group's env on ``layout``, checked against a policy's observation size.

    Raises:
        CheckpointError: the policy's observation size does not fit the group's env.
        WarehouseError: the counts do not fit the layout, or a bad layout.
    """
    envs = group.make(layout)
    if method.policy is not None and method.policy.policy is not None:
        check_obs_dim(envs, method.policy.policy.obs_dim, "the checkpoint's policy")
    return envs


def run_group(method: LifelongMethod, group: LifelongGroup, bar: tqdm, record: int = 0,
              envs: WarehouseVectorEnv | None = None
              ) -> tuple[list[dict[str, Any]], list[LifelongTrace]]:
    """Every episode of a group (one env for a fixed layout, reset per seed, else one per
    episode; ``envs``: the first one, opened already) and the traces of its first
    ``record``."""
    rows: list[dict[str, Any]] = []
    traces: list[LifelongTrace] = []
    for k, seed in enumerate(group.seeds):
        layout = group.layout_for(seed)
        if envs is None or (k and group.layout is None):
            if envs is not None:
                envs.close()
            envs = open_env(method, group, layout)
        row, trace = run_episode(method, group, envs, layout, seed, k < record)
        rows.append(row)
        if trace is not None:
            traces.append(trace)
        bar.update(1)
    if envs is not None:
        envs.close()
    check_shielded(method.shield, f"lifelong group {group.name}", rows)
    return rows, traces


def aggregate(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Every :data:`LIFELONG_AGGREGATES` key over the rows (mean and 95% bootstrap interval
    over episodes; None values, as an undelivered episode's service time, left out)."""
    return {key: mean_ci([r.get(key) for r in rows]) for key in LIFELONG_AGGREGATES}


def group_summary(group: LifelongGroup, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """A group's aggregates, with its world, fleet size (the plots' x axis) and seeds."""
    layouts = sorted({r["layout"] for r in rows})
    return {"group": group.name, "world": group.world, "vehicles": group.vehicles,
            "tasks": group.tasks, "horizon": group.horizon, "episodes": len(rows),
            "seeds": [r["seed"] for r in rows],
            "layout": layouts[0] if len(layouts) == 1 else f"{len(layouts)} generated",
            **aggregate(rows)}


def benchmark_lifelong(
    method: LifelongMethod, groups: list[LifelongGroup], *, suite: str, record: int = 0,
    show_progress: bool = True,
) -> tuple[dict[str, Any], list[LifelongTrace]]:
    """Score ``method`` on every group; the result (the ``--json`` object) and the traces
    of the first ``record`` episodes of each group.

    Raises:
        CheckpointError: the policy's observations do not fit the first group's env.
        WarehouseError: the first group's env cannot be made (checked before any work; the
            built-in suites' groups all fit).
    """
    rows: list[dict[str, Any]] = []
    summaries, traces = [], []
    total = sum(g.episodes for g in groups)
    first = open_env(method, groups[0], groups[0].layout_for(groups[0].seed)) if groups else None
    with tqdm(total=total, desc=f"lifelong {method.name}", unit="ep",
              disable=bar_disabled(show_progress)) as bar:
        for i, group in enumerate(groups):
            done, kept = run_group(method, group, bar, record, first if i == 0 else None)
            rows += done
            traces += kept
            summaries.append(group_summary(group, done))
    horizons = sorted({g.horizon for g in groups})
    result = {"method": method.name, "kind": method.kind, "task": "lifelong", "suite": suite,
              "horizon": horizons[0] if len(horizons) == 1 else horizons, **method.info,
              **aggregate(rows), "groups": summaries, "instances": rows}
    return result, traces
