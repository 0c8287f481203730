"""Running a method on a suite's instances: a policy batched in the vector env, a planner one
instance at a time, replayed in the env by the expert generator's own code.

**Policies** (a checkpoint's network, or the uniform-random baseline) are decentralised
(under ``assignment="tours"`` each episode first gets the tour planner's cargo assignment,
:class:`sdrl.common.assigning.TourAssigner`, its planning time charged to the decisions):
every vehicle's action comes from its own observation through the shared network
(:meth:`sdrl.deploy.policy.Policy.act`). All ``E`` instances of a group run at once as the ``E``
envs of one vector env; an env's first episode is its instance. Decision time per step is
the wall time of the batched ``act`` call over all ``E x K`` vehicles, divided by ``E``:
per-warehouse inference, amortised over the batch.

**Planners** (the lattice tour planners of :mod:`planners.registry`, e.g. ``pp``
prioritized SIPP, ``lacam`` LaCAM, ``auto`` CBS up to 32 vehicles, then prioritized planning,
then LaCAM) plan each instance's cargo tours centrally
(:func:`sdrl.experts.episode.plan_and_replay`), and the plan is replayed in the single env
reset with the instance's seed; the replay's infos feed the same
:class:`~.metrics.EpisodeTally` as a policy's. Decision time per step is the planning wall
time over the episode's steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import torch
from tqdm import tqdm

from planners.shield import ShieldName
from sdrl.benchmark.metrics import EpisodeTally, aggregate, join_reference, mean_ci
from sdrl.benchmark.suites import InstanceGroup
from sdrl.common.assigning import TourAssigner
from sdrl.common.envs import check_obs_dim
from sdrl.common.progress import bar_disabled
from sdrl.common.shielding import Shielder
from sdrl.deploy.controller import Controller, ControllerConfig
from sdrl.deploy.policy import Policy
from sdrl.errors import SdrlError
from sdrl.experts.episode import plan_and_replay
from sdrl.experts.spec import ExpertSpec
from warehouse.actions import NUM_ACTIONS
from warehouse.core import WarehouseCore
from warehouse.procedural import ProceduralCore

Baseline = Literal["random", "shortest"]
"""The policy-free baselines."""
PlannerName = str
"""A lattice tour planner (:func:`sdrl.experts.spec.lattice_planners`), by its registry name."""
Decide = Callable[[np.ndarray], np.ndarray]
"""``(E, K, obs_dim)`` observations to ``(E, K)`` actions."""


@dataclass(frozen=True)
class Method:
    """What is benchmarked.

    Attributes:
        name: its label in results, tables and plots (a checkpoint: its run's label).
        planner: the planner, for a planner method.
        policy: the trained policy, for a checkpoint (None: uniform random when no planner).
        greedy: take the policy's most likely action instead of sampling.
        shield: the collision shield over a policy's proposals (:mod:`planners.shield`).
        baseline: without a policy or planner: random (uniform actions) or shortest (a move
            along a shortest path to each vehicle's target).
        info: what else identifies it (the checkpoint path and its training env).
    """

    name: str
    planner: PlannerName | None = None
    policy: Policy | None = None
    greedy: bool = False
    shield: ShieldName = "none"
    baseline: Baseline = "random"
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return "planner" if self.planner else "policy"

    def decide(self, seed: int, envs: Any) -> tuple[Decide, Controller | Shielder | None]:
        """The joint decision on the batch ``envs`` (samples seeded by ``seed``: a group's
        seed, or a lifelong episode's), and what runs the shield, where one does (its
        ``handovers`` are counted)."""
        policy = self.policy
        if policy is None:
            rng = np.random.default_rng(seed)
            shielder = Shielder(envs.core, self.shield)

            def propose(obs: np.ndarray) -> np.ndarray:
                if self.baseline == "shortest":
                    return shortest_moves(shielder)
                return rng.integers(0, NUM_ACTIONS, obs.shape[:2])

            if self.shield == "none":
                return propose, None
            return lambda obs: shielder(propose(obs)), shielder
        generator = torch.Generator().manual_seed(seed)
        if self.shield == "none":
            return lambda obs: policy.act(obs, self.greedy, generator=generator), None
        controller = Controller(policy, envs, self.shield,
                                ControllerConfig(greedy=self.greedy), generator)
        return controller.joint, controller


def shortest_moves(shielder: Shielder) -> np.ndarray:
    """``(B, n)`` each vehicle's move along a shortest path to its target (ties: the lower
    action; blocked cells are never nearer)."""
    core = shielder.core
    view = shielder.goals.view()
    distance = np.stack([view.distance(core.cell + m) for m in core.moves], axis=2)
    return np.argmin(distance, axis=2).astype(np.int64)


def instance_info(core: WarehouseCore, env: int, group: InstanceGroup, seed: int) -> dict[str, Any]:
    """The columns that name an instance: group, seed, layout (and its generator seed)."""
    layout_seed = int(core.layout_keys[env, 0]) if isinstance(core, ProceduralCore) else None
    return {"group": group.name, "seed": seed, "layout": core.layout_of(env).name,
            "layout_seed": layout_seed, "vehicles": core.n_vehicles, "cargo": core.n_cargo}


def step_limits(core: WarehouseCore) -> np.ndarray:
    """``(B,)`` step limit of each env's current episode."""
    return np.broadcast_to(np.asarray(core.max_steps), (core.num_envs,)).copy()


def run_policy(
    method: Method, group: InstanceGroup, bar: tqdm, record: int = 0
) -> tuple[list[dict[str, Any]], list[np.ndarray]]:
    """The group's instances played by a policy, batched; and the ``(T, K)`` actions of the
    first ``record`` instances (to replay them for a recording).

    Raises:
        CheckpointError: the policy's observation size does not fit the group's env.
    """
    envs = group.env.make_vec(group.episodes)
    if method.policy is not None:
        check_obs_dim(envs, method.policy.obs_dim, "the checkpoint's policy")
    obs, _ = envs.reset(seed=group.seed)
    core = envs.core
    assigner = TourAssigner(core) if core.config.assignment == "tours" else None
    infos = [instance_info(core, i, group, s) for i, s in enumerate(group.seeds)]
    tally = EpisodeTally(envs.num_envs, envs.n_vehicles, step_limits(core))
    decide, controller = method.decide(group.seed, envs)
    handovers = np.zeros(envs.num_envs, dtype=np.int64)
    planner_share = np.zeros(envs.num_envs)
    actions_of: list[list[np.ndarray]] = [[] for _ in range(min(record, envs.num_envs))]
    while not tally.done:
        began = time.perf_counter()
        if assigner is not None and (fresh := assigner()).size:
            obs[fresh] = core.observe(fresh)
        actions = decide(obs)
        seconds = time.perf_counter() - began
        live = tally.live
        for i, kept in enumerate(actions_of):
            if live[i]:
                kept.append(np.array(actions[i]))
        obs, _, _, _, info = envs.step(actions)
        ended = tally.observe(info, seconds / envs.num_envs)
        if controller is not None:
            handovers[ended] = controller.handovers[ended]
            planner_share[ended] = controller.planner_share[ended]
        bar.update(len(ended))
    envs.close()
    shielded = controller is not None
    rows = [{**infos[i], **tally.row(i), "shield": method.shield,
             "assignment": core.config.assignment,
             "handovers": int(handovers[i]) if shielded else None,
             "planner_share": float(planner_share[i]) if shielded else None}
            for i in range(envs.num_envs)]
    check_shielded(method.shield, f"group {group.name}", rows)
    return rows, [np.stack(a) for a in actions_of]


def check_shielded(shield: ShieldName, where: str, rows: list[dict[str, Any]]) -> None:
    """A shielded run's env recorded no collision, or this is a bug and says so.

    Args:
        shield: the run's shield (none: collisions are the policy's own).
        where: the group or instance, for the message (``group racks-32x32-k8-c24``).
        rows: the episodes, each with its ``seed`` and ``collisions_per_vehicle``.

    Raises:
        SdrlError: naming the shield, where and the episode seed.
    """
    if shield == "none":
        return
    for row in rows:
        if row["collisions_per_vehicle"] > 0:
            raise SdrlError(
                f"bug: the {shield} shield let a collision through in {where}, episode seed "
                f"{row['seed']} ({row['collisions_per_vehicle']:.3f} per vehicle)")


def run_planner(
    planner: PlannerName, group: InstanceGroup, time_limit: float, bar: tqdm
) -> list[dict[str, Any]]:
    """The group's instances planned one by one and replayed in the env (a fixed instance,
    the same at every seed, is planned once)."""
    spec = ExpertSpec(env=group.env, planner=planner, episodes=1,
                      time_limit=time_limit)
    state: dict[str, Any] = {}
    rows: list[dict[str, Any]] = []
    for seed in group.seeds:
        env = state.get("env")
        if rows and env is not None and not env.config.randomize:
            rows.append({**rows[0], "seed": seed})
            bar.update(1)
            continue
        infos: list[dict[str, Any]] = []
        attempt = plan_and_replay(spec, 0, seed, state, record=False, observe=infos.append)
        env = state["env"]
        tally = EpisodeTally(1, env.n_vehicles, step_limits(env.core))
        for info in infos:
            tally.observe_single(info)
        row = tally.row(0)
        planning = float(attempt.meta["planning_time_s"])
        row["time_per_step_ms"] = 1000.0 * planning / max(row["steps"], 1)
        rows.append({**instance_info(env.core, 0, group, seed), **row,
                     "status": attempt.meta["status"], "reason": attempt.meta["reason"],
                     "planning_time_s": planning,
                     "planned_sum_of_costs": attempt.meta.get("sum_of_costs")})
        bar.update(1)
    return rows


@dataclass(frozen=True)
class GroupResult:
    """One group's instance rows and the recorded actions of its first instances."""

    rows: list[dict[str, Any]]
    actions: list[np.ndarray]


def run_group(
    method: Method, group: InstanceGroup, reference: PlannerName | None, time_limit: float,
    bar: tqdm, record: int = 0,
) -> GroupResult:
    """A method on one group, joined with the reference planner on the same instances
    (``reference`` None: no cost ratio)."""
    actions: list[np.ndarray] = []
    if method.planner is not None:
        rows = run_planner(method.planner, group, time_limit, bar)
    else:
        rows, actions = run_policy(method, group, bar, record)
    if reference is None:
        return GroupResult([join_reference(r, None) for r in rows], actions)
    if reference == method.planner:
        return GroupResult([join_reference(r, r) for r in rows], actions)
    refs = run_planner(reference, group, time_limit, bar)
    return GroupResult([join_reference(r, ref) for r, ref in zip(rows, refs, strict=True)],
                       actions)


def group_summary(group: InstanceGroup, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """A group's aggregates, with its name and fleet size (the plots' x axis)."""
    return {"group": group.name, "vehicles": rows[0]["vehicles"] if rows else group.vehicles,
            "cargo": rows[0]["cargo"] if rows else None, "episodes": len(rows),
            "env": group.env.to_dict(), **aggregate(rows), **fallback_means(rows)}


def fallback_means(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """A shielded policy's mean handovers to the planner per instance and the share of
    vehicle-steps the planner drove (n 0 without a shield)."""
    return {key: mean_ci([r.get(key) for r in rows]) for key in ("handovers", "planner_share")}


def preflight(method: Method, groups: list[InstanceGroup]) -> None:
    """Fail before any work on what would fail mid-run: every group's env is built and reset
    once (counts that do not fit a layout are the env's own errors) and a policy's
    observation size is checked against it.

    Raises:
        CheckpointError: the policy's observations do not fit a group's env.
        WarehouseError: a group's env cannot be made (bad layout, too many vehicles, ...).
    """
    for group in groups:
        envs = group.env.make_vec(1)
        envs.reset(seed=group.seed)
        if method.policy is not None:
            check_obs_dim(envs, method.policy.obs_dim, "the checkpoint's policy")
        envs.close()


def benchmark(
    method: Method, groups: list[InstanceGroup], *, suite: str,
    reference: PlannerName | None = "pp", time_limit: float = 10.0, record: int = 0,
    show_progress: bool = True,
) -> tuple[dict[str, Any], dict[str, list[np.ndarray]]]:
    """Score ``method`` on every group; the result (the ``--json`` object) and, per group,
    the actions of a policy's first ``record`` instances.

    Args:
        method: the method.
        groups: the instance groups.
        suite: the suite's name (recorded in the result).
        reference: the planner whose sum of costs divides the method's (``cost_ratio``).
        time_limit: planning seconds per instance.
        record: instances per group whose policy actions are kept.
        show_progress: draw a progress bar over the instances.
    """
    preflight(method, groups)
    per_instance = 1 if reference is None or reference == method.planner else 2
    total = per_instance * sum(g.episodes for g in groups)
    rows: list[dict[str, Any]] = []
    summaries, actions = [], {}
    with tqdm(total=total, desc=f"benchmark {method.name}", unit="inst",
              disable=bar_disabled(show_progress)) as bar:
        for group in groups:
            done = run_group(method, group, reference, time_limit, bar, record)
            rows += done.rows
            summaries.append(group_summary(group, done.rows))
            actions[group.name] = done.actions
    result = {"method": method.name, "kind": method.kind, "suite": suite,
              "reference": reference, "time_limit_s": time_limit, **method.info,
              **aggregate(rows), **fallback_means(rows), "groups": summaries,
              "instances": rows}
    return result, actions
