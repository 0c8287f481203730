"""Lifelong tasks: pickups in the cargo zone, deliveries in the drop zone, for ever.

With ``EnvConfig.task="lifelong"`` an episode never runs out of work. It holds ``C =
n_cargo`` tasks at every step; a task is a pickup cell (drawn from the cargo zone) and a drop
cell (from the layout's ``drop_zone``, or its start zone without one). Task slot ``j`` goes
round a cycle: *waiting* (its item lies at its pickup cell: ``alive[j]``), *carried* (a
vehicle picked it: ``carry[v] == j``), *delivered* (the carrier reached its drop cell), and
then holds the next task of the env's stream at once (with ``task_rate``, tasks instead
arrive as a Poisson stream of that many per step and wait, oldest first, for a vacant
slot; a task's service time counts from its arrival). A vehicle carries at most one item:
a free vehicle that ends a step on a cell with waiting items picks one (the lowest slot
there); a carrier that ends a step on its drop cell delivers. Episodes never terminate
(unless ``reset_on_collision``); they truncate at ``max_steps`` (the horizon ``T``).

**The task stream.** Each env draws its tasks with its own generator, ``TASK_CHUNK`` at a
time into a queue (pickup uniform over the cargo zone, drop uniform over the drop zone), so
the stream is a function of the env's seed alone: every method that runs an env of one
seed meets the same tasks in the same order. Several waiting items may share a pickup
cell (``task_count`` counts them); the initial ``C`` are distinct cells none under a
vehicle.

**Assignment is part of the world** and the same for every method: a free vehicle keeps the
waiting task it claimed until it or another vehicle picks that task; free vehicles without
a claim are matched to unclaimed waiting tasks greedily, closest pair first by geodesic
distance (:func:`warehouse.assignment.greedy_matching`), or with ``task_assignment=
"optimal"`` by the matching of least total distance (:func:`optimal_claims`); a carrier's
target is its drop cell. A vehicle left without a task (more free vehicles than waiting
tasks) aims at its nearest waiting item and counts as idle.

**Observation** (the layout of :mod:`warehouse.observe`, so a policy of the cargo worlds
runs here as it is): the cargo channel shows cells with waiting items; the first described
point is the vehicle's target (its claimed pickup, or its drop cell while carrying), with
its path guidance, and the others its nearest waiting items; the "cargo left" value is the
fraction of the ``C`` tasks waiting. Points are indexed ``0..C-1`` for pickups and ``C +
j`` for slot ``j``'s drop cell (:meth:`LifelongTasks.targets`).

**Rewards** (Table 1 units): ``pick`` (+30) for a pickup, ``complete`` (+30) for a delivery,
``step`` each step, collisions as in the cargo worlds, and the ``closer`` shaping towards the
target held before the step.

**Metrics** (``episode_metrics``): ``deliveries``, ``throughput`` (deliveries per step),
``throughput_per_vehicle``, ``service_time`` (mean steps from a task's issue to its
delivery), ``collisions_per_vehicle``, ``idle_fraction`` (vehicle-steps without a task), and
the paper's four, with ``completion_rate`` the share of the episode's issued tasks
delivered.

Distances are geodesic fields from every cell a task can use (pickup or drop), built once
per layout: shared by all envs on a fixed layout, one table per env on procedural worlds
(built at reset, ``B * cells * sources`` int16). ``step`` has no Python loop over envs or
vehicles; it refills a queue (a loop over the envs whose queue ran low) once every
``TASK_CHUNK`` tasks.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from warehouse.assignment import greedy_matching, min_cost_matching
from warehouse.core import WarehouseCore
from warehouse.distances import FAR
from warehouse.errors import ConfigError, LayoutError
from warehouse.geometry import FREE, OBSTACLE
from warehouse.observe import CARGO_BIT, VEHICLE_BIT, ObsArrays, nearest_cargo
from warehouse.procedural import ProceduralCore, SourcedLayout
from warehouse.zones import drawing_component, zone_mask

TASK_CHUNK = 256
"""Tasks drawn into an env's queue at a time (at least ``2 C``)."""
MAX_TASK_TABLE = 256_000_000
"""Largest lifelong distance table (entries, int16, so 512 MB): sources x padded cells, over
all envs (B = 256 procedural envs of up to 32 x 32 cells need about 166M)."""

LIFELONG_FIELDS: tuple[str, ...] = (
    "drop_cell", "drop_row", "born", "carry", "claim", "task_count", "queue_pick",
    "queue_drop", "queue_next", "delivered", "issued", "service_sum", "idle_steps",
)
"""The per-env arrays lifelong tasks add to an engine's state (:meth:`WarehouseCore.snapshot`)."""


class LifelongTasks:
    """Lifelong tasks over a lattice engine: mixed into :class:`WarehouseCore` (one layout)
    and :class:`ProceduralCore` (a layout per episode); see the module doc."""

    # the engine's attributes this mixin reads and writes (set by the engine's __init__)
    num_envs: int
    n_vehicles: int
    n_cargo: int
    cells_per_env: int
    config: Any
    rngs: list[np.random.Generator]
    table: np.ndarray
    cell: np.ndarray
    cargo_cell: np.ndarray
    cargo_row: np.ndarray
    alive: np.ndarray
    layer: np.ndarray
    near_idx: np.ndarray
    near_dist: np.ndarray
    nearest_count: int
    left: np.ndarray
    steps: np.ndarray
    ep_return: np.ndarray
    ep_collisions: np.ndarray
    needs_reset: np.ndarray
    STATE_FIELDS: tuple[str, ...]
    # what each lifelong engine provides: the ``(pickups, drops)`` flat cells env ``env``
    # draws its tasks from, and the table rows of flat ``cells`` (broadcast with ``env``)
    _task_cells: Callable[[int], tuple[np.ndarray, np.ndarray]]
    _rows_of: Callable[[np.ndarray, np.ndarray], np.ndarray]

    def _lifelong_arrays(self) -> None:
        """The task state (called from the engine's ``_allocate``)."""
        if self.config.rewards.distance != "geodesic":
            raise ConfigError("lifelong tasks read geodesic distance fields; drop "
                              "rewards.distance='manhattan'")
        if self.config.motion != "lattice":
            raise ConfigError("lifelong tasks run on the lattice motion model only")
        b, n, k = self.num_envs, self.n_vehicles, self.n_cargo
        self.queue_size = max(TASK_CHUNK, 2 * k)
        self.drop_cell = np.zeros((b, k), dtype=np.int64)
        self.drop_row = np.zeros((b, k), dtype=np.int64)
        self.born = np.zeros((b, k), dtype=np.int64)
        self.carry = np.full((b, n), -1, dtype=np.int64)
        self.claim = np.full((b, n), -1, dtype=np.int64)
        self.task_count = np.zeros((b, self.cells_per_env), dtype=np.int16)
        self.queue_pick = np.zeros((b, self.queue_size), dtype=np.int64)
        self.queue_drop = np.zeros((b, self.queue_size), dtype=np.int64)
        self.queue_next = np.zeros(b, dtype=np.int64)
        self.delivered = np.zeros(b, dtype=np.int64)
        self.issued = np.zeros(b, dtype=np.int64)
        self.service_sum = np.zeros(b, dtype=np.int64)
        self.idle_steps = np.zeros(b, dtype=np.int64)
        self.rate = self.config.task_rate
        self.queue_time = np.zeros((b, self.queue_size), dtype=np.float64)
        self.STATE_FIELDS = (*self.STATE_FIELDS, *LIFELONG_FIELDS,
                             *(("queue_time",) if self.rate is not None else ()))

    # ------------------------------------------------------------------ task cells
    def _draw_tasks(self, env: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        pickups, drops = self._task_cells(env)
        rng = self.rngs[env]
        return (pickups[rng.integers(0, len(pickups), count)],
                drops[rng.integers(0, len(drops), count)])

    def _refill_queues(self, envs: np.ndarray) -> None:
        """Top up the queues of ``envs``: unused tasks move to the front, new ones follow."""
        q = self.queue_size
        for env in envs:
            start = int(self.queue_next[env])
            kept = q - start
            latest = self.queue_time[env, -1]  # the last arrival drawn so far (0 at reset)
            for queue in (self.queue_pick, self.queue_drop, self.queue_time):
                queue[env, :kept] = queue[env, start:].copy()
            self.queue_pick[env, kept:], self.queue_drop[env, kept:] = self._draw_tasks(
                int(env), q - kept)
            if self.rate is not None:
                gaps = self.rngs[env].exponential(1.0 / self.rate, q - kept)
                self.queue_time[env, kept:] = latest + np.cumsum(gaps)
            self.queue_next[env] = 0

    # ------------------------------------------------------------------ reset
    def reset(self, envs: np.ndarray) -> None:
        """Start new episodes in ``envs``: vehicles and ``C`` distinct pickups drawn as in the
        cargo worlds, their drops and the queue from each env's generator."""
        envs = np.asarray(envs, dtype=np.int64)
        if envs.size == 0:
            return
        vehicles, pickups = self._draw(envs)  # type: ignore[attr-defined]
        self._episode_tables(envs)
        self.cell[envs] = vehicles
        self.cargo_cell[envs] = pickups
        drops = np.stack([self._draw_tasks(int(e), self.n_cargo)[1] for e in envs])
        self.drop_cell[envs] = drops
        self.queue_next[envs] = self.queue_size
        self.queue_time[envs] = 0.0
        self._refill_queues(envs)
        self.cargo_row[envs] = self._rows_of(envs[:, None], pickups)
        self.drop_row[envs] = self._rows_of(envs[:, None], drops)
        self.alive[envs] = True
        self.born[envs] = 0
        self.carry[envs] = -1
        self.claim[envs] = -1
        self.task_count[envs] = 0
        np.add.at(self.task_count, (envs[:, None], pickups), 1)
        self.layer[envs] = self._static_bits(envs)  # type: ignore[attr-defined]
        self.layer[envs[:, None], pickups] |= CARGO_BIT
        self.layer[envs[:, None], vehicles] |= VEHICLE_BIT
        for name in ("delivered", "service_sum", "idle_steps", "steps"):
            getattr(self, name)[envs] = 0
        self.issued[envs] = self.n_cargo
        self.left[envs] = self.n_cargo
        self.ep_return[envs] = 0.0
        self.ep_collisions[envs] = 0
        self.needs_reset[envs] = False
        self._aim_tasks(envs)

    def _episode_tables(self, envs: np.ndarray) -> None:
        """Distance fields of the new episodes' layouts (procedural worlds build them)."""

    # ------------------------------------------------------------------ distances
    def _pickup_distances(self, rows: slice | np.ndarray) -> np.ndarray:
        """``(b, n, C)`` distances from each vehicle to each waiting item (``FAR``: carried)."""
        cells = self.cells_per_env
        index = self.cargo_row[rows][:, None, :] * cells + self.cell[rows][:, :, None]
        dist = self.table[index].astype(np.int64)
        return np.where(self.alive[rows][:, None, :], dist, FAR)

    def _drop_distances(self, rows: slice | np.ndarray) -> np.ndarray:
        """``(b, n)`` each carrier's distance to its drop cell (``FAR`` for free vehicles)."""
        carry = self.carry[rows]
        row = np.take_along_axis(self.drop_row[rows], np.maximum(carry, 0), axis=1)
        dist = self.table[row * self.cells_per_env + self.cell[rows]].astype(np.int64)
        return np.where(carry >= 0, dist, FAR)

    def point_cells(self) -> np.ndarray:
        """``(B, 2 C)`` flat cells of the observed points: pickups, then drops."""
        return np.concatenate([self.cargo_cell, self.drop_cell], axis=1)

    def point_rows(self) -> np.ndarray:
        """``(B, 2 C)`` the distance-table row of every point."""
        return np.concatenate([self.cargo_row, self.drop_row], axis=1)

    # ------------------------------------------------------------------ assignment
    def _aim_tasks(self, rows: slice | np.ndarray) -> None:
        """Claims and observed points of the given envs (module doc: assignment)."""
        k, m = self.n_cargo, self.nearest_count
        alive, carry = self.alive[rows], self.carry[rows]
        claim = self.claim[rows]
        # a claim ends when its task is picked (by anyone) or its claimer carries
        claim = np.where((claim >= 0) & (carry < 0), claim, -1)
        claim = np.where(np.take_along_axis(alive, np.maximum(claim, 0), axis=1), claim, -1)
        dist = self._pickup_distances(rows)
        held = np.zeros_like(alive)
        env, vehicle = np.nonzero(claim >= 0)
        held[env, claim[env, vehicle]] = True
        seeking = (carry < 0) & (claim < 0)
        if seeking.any():
            if self.config.task_assignment == "optimal":
                match = optimal_claims(dist, seeking, alive & ~held)
            else:
                allowed = seeking[:, :, None] & (alive & ~held)[:, None, :]
                match = greedy_matching(dist, allowed)
            claim = np.where(seeking, match, claim)
        self.claim[rows] = claim
        carrying = carry >= 0
        target = np.where(claim >= 0, claim, dist.argmin(axis=2))
        # one partition for all: a free vehicle's target sorts first (-1), a carrier's list
        # is its nearest waiting items behind its drop cell
        is_target = (np.arange(k) == target[..., None]) & ~carrying[..., None]
        index, near = nearest_cargo(np.where(is_target, -1, dist), m)
        near[..., 0] = np.where(carrying, near[..., 0],
                                np.take_along_axis(dist, target[..., None], axis=2)[..., 0])
        if carrying.any():
            index = np.where(carrying[..., None], np.roll(index, 1, axis=2), index)
            near = np.where(carrying[..., None], np.roll(near, 1, axis=2), near)
            index[..., 0] = np.where(carrying, k + np.maximum(carry, 0), index[..., 0])
            near[..., 0] = np.where(carrying, self._drop_distances(rows), near[..., 0])
        self.near_idx[rows], self.near_dist[rows] = index, near

    def targets(self) -> np.ndarray:
        """``(B, n)`` each vehicle's target point (pickup ``j``, or ``C + j`` for slot ``j``'s
        drop), -1 where none is in reach."""
        return np.where(self.near_dist[:, :, 0] < FAR, self.near_idx[:, :, 0], -1)

    def target_cells(self) -> np.ndarray:
        """``(B, n, 2)`` ``(col, row)`` cells of :meth:`targets`, ``(-1, -1)`` where none."""
        target = self.targets()
        flat = np.take_along_axis(self.point_cells(), np.maximum(target, 0), axis=1)
        return np.where(target[..., None] >= 0, self.to_cells(flat), -1)  # type: ignore[attr-defined]

    def set_tours(self, envs: np.ndarray, owner: np.ndarray, rank: np.ndarray) -> None:
        """Refused: lifelong tasks have their own assignment (module doc)."""
        raise ConfigError("set_tours plans cargo tours; lifelong tasks are assigned by the world")

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every env one step (the cargo engine's motion and collisions; picks,
        deliveries and new tasks as in the module doc).

        Returns:
            ``(vehicle_rewards (B, n), terminated (B,), truncated (B,), terms)``.
        """
        actions, current, target, hits = self._advance(actions)  # type: ignore[attr-defined]
        b = self.num_envs
        rows = np.arange(b)[:, None]

        # the closer shaping: distance now to the point targeted before the step
        before = self.near_dist[:, :, 0]
        aim_row = np.take_along_axis(self.point_rows(), self.near_idx[:, :, 0], axis=1)
        same = self.table[aim_row * self.cells_per_env + target].astype(np.int64)

        carry = self.carry
        free_before = carry < 0
        drop_here = np.take_along_axis(self.drop_cell, np.maximum(carry, 0), axis=1)
        delivering = ~free_before & (target == drop_here)
        picking = free_before & (self.task_count[rows, target] > 0)
        self._pick(picking)
        self._deliver(delivering)

        closer = self._target_shaping(before, same)  # type: ignore[attr-defined]
        self._aim_tasks(slice(None))
        idle = (self.carry < 0) & (self.claim < 0)
        self.idle_steps += idle.sum(axis=1)
        return self._settle(closer, picking, delivering, hits,  # type: ignore[attr-defined]
                            np.zeros(b, dtype=bool))

    def _pick(self, picking: np.ndarray) -> None:
        """Free vehicles on cells with waiting items take one each (the lowest slot)."""
        env, vehicle = np.nonzero(picking)
        if env.size == 0:
            return
        cell = self.cell[env, vehicle]
        slot = (self.alive[env] & (self.cargo_cell[env] == cell[:, None])).argmax(axis=1)
        self.alive[env, slot] = False
        self.carry[env, vehicle] = slot
        self.task_count[env, cell] -= 1
        emptied = self.task_count[env, cell] == 0
        self.layer[env[emptied], cell[emptied]] &= ~CARGO_BIT
        np.subtract.at(self.left, env, 1)

    def _deliver(self, delivering: np.ndarray) -> None:
        """Carriers on their drop cells deliver; each slot takes its env's next task at once,
        or, with ``task_rate``, stays vacant until a task of the stream has arrived."""
        env, vehicle = np.nonzero(delivering)
        if env.size:
            slot = self.carry[env, vehicle]
            self.carry[env, vehicle] = -1
            now = self.steps[env] + 1
            np.add.at(self.delivered, env, 1)
            np.add.at(self.service_sum, env, now - self.born[env, slot])
            if self.rate is None:
                order = np.argsort(env, kind="stable")
                self._issue(env[order], slot[order])
        if self.rate is not None:
            self._issue_arrived()

    def _issue_arrived(self) -> None:
        """Vacant slots take the stream's tasks that have arrived by now, oldest first."""
        k, now = self.n_cargo, self.steps + 1
        low = np.flatnonzero(self.queue_next + k > self.queue_size)
        if low.size:
            self._refill_queues(low)
        carried = np.zeros_like(self.alive)
        env, vehicle = np.nonzero(self.carry >= 0)
        carried[env, self.carry[env, vehicle]] = True
        vacant = ~self.alive & ~carried
        ready = (self.queue_time <= now[:, None]).sum(axis=1) - self.queue_next
        fill = np.minimum(vacant.sum(axis=1), ready)
        rank = np.cumsum(vacant, axis=1) - 1
        env, slot = np.nonzero(vacant & (rank < fill[:, None]))
        if env.size:
            self._issue(env, slot)

    def _issue(self, env: np.ndarray, slot: np.ndarray) -> None:
        """Give slots ``(env, slot)`` (``env`` sorted) their envs' next tasks: the i-th slot of
        an env this step takes the i-th next task of its queue."""
        first = np.searchsorted(env, env)
        counts = np.bincount(env, minlength=self.num_envs)
        low = np.flatnonzero(self.queue_next + counts > self.queue_size)
        if low.size:
            self._refill_queues(low)
        position = self.queue_next[env] + np.arange(len(env)) - first
        pickup, drop = self.queue_pick[env, position], self.queue_drop[env, position]
        # a task is born when it arrives (at once: now; with a rate: its arrival step)
        born = (self.steps[env] + 1 if self.rate is None
                else np.floor(self.queue_time[env, position]).astype(np.int64))
        self.queue_next += counts
        self.cargo_cell[env, slot], self.drop_cell[env, slot] = pickup, drop
        self.cargo_row[env, slot] = self._rows_of(env, pickup)
        self.drop_row[env, slot] = self._rows_of(env, drop)
        self.alive[env, slot] = True
        self.born[env, slot] = born
        np.add.at(self.task_count, (env, pickup), 1)
        self.layer[env, pickup] |= CARGO_BIT
        np.add.at(self.left, env, 1)
        np.add.at(self.issued, env, 1)

    # ------------------------------------------------------------------ reporting
    def _observed(self) -> ObsArrays:
        table = self.table
        return ObsArrays(self.layer, self.cell, self.point_cells(), self.near_idx,
                         self.near_dist, self.left, table, self.point_rows())

    def cargo_left(self) -> np.ndarray:
        """``(B,)`` waiting tasks."""
        return self.left.copy()

    def episode_metrics(self) -> dict[str, np.ndarray]:
        """The lifelong metrics of the current episodes (module doc), ``(B,)`` each."""
        n = self.n_vehicles
        steps = np.maximum(self.steps, 1)
        collisions = self.ep_collisions
        throughput = self.delivered / steps
        return {
            "return": self.ep_return.mean(axis=1),
            "steps": self.steps.copy(),
            "completion_rate": self.delivered / np.maximum(self.issued, 1),
            "collisions": collisions.sum(axis=1),
            **{f"collisions_{kind}": collisions[:, i].copy()
               for i, kind in enumerate(("obstacle", "wall", "agent"))},
            "deliveries": self.delivered.copy(),
            "throughput": throughput,
            "throughput_per_vehicle": throughput / n,
            "service_time": np.where(self.delivered > 0,
                                     self.service_sum / np.maximum(self.delivered, 1), np.nan),
            "collisions_per_vehicle": collisions.sum(axis=1) / n,
            "idle_fraction": self.idle_steps / (steps * n),
        }


def optimal_claims(dist: np.ndarray, seeking: np.ndarray, open_tasks: np.ndarray) -> np.ndarray:
    """``(b, n)`` the claims of least total distance of the ``seeking`` vehicles over the
    ``open_tasks`` of each env (:func:`~warehouse.assignment.min_cost_matching`, a loop over
    the envs with seekers; -1 where a vehicle gets none or only an unreachable one)."""
    claim = np.full(seeking.shape, -1, dtype=np.int64)
    for env in np.flatnonzero(seeking.any(axis=1) & open_tasks.any(axis=1)):
        vehicles, tasks = np.flatnonzero(seeking[env]), np.flatnonzero(open_tasks[env])
        cost = dist[env][np.ix_(vehicles, tasks)]
        match = min_cost_matching(cost)
        got = match >= 0
        reach = np.zeros_like(got)
        reach[got] = cost[np.flatnonzero(got), match[got]] < FAR
        claim[env, vehicles[reach]] = tasks[match[reach]]
    return claim


def drop_candidates(layout: Any, grid: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """``(D, 2)`` ``(col, row)`` drop cells: the layout's drop zone clipped to the drawing
    component, or the start cells ``starts`` where it has none.

    Raises:
        LayoutError: a drop zone with no free cell connected to the start zone.
    """
    if layout.drop_zone is None:
        return starts
    mask = zone_mask(layout, "drop_zone", grid == FREE) & drawing_component(layout, grid)
    cells = np.ascontiguousarray(np.argwhere(mask)[:, ::-1])
    if len(cells) == 0:
        raise LayoutError(f"{layout.source}: no drop_zone cell of layout {layout.name!r} is free "
                          "and connected to the start zone")
    return cells


class LifelongCore(LifelongTasks, WarehouseCore):
    """Lifelong tasks on one layout: every env shares its distance table, kept twice (field
    per source for guidance and goals, and cell-major for the vehicle-to-item distances)."""

    def _build_distance_table(self, free: np.ndarray) -> None:
        starts = self.to_cells(self.start_candidates)
        grid = np.where(free, FREE, OBSTACLE).astype(np.int8)
        self.drop_candidates = self.to_flat(drop_candidates(self.layout, grid, starts))
        sources = np.union1d(self.cargo_candidates, self.drop_candidates)
        if len(sources) * self.cells_per_env > MAX_TASK_TABLE:
            raise ConfigError(
                f"lifelong tasks on layout {self.layout.name!r} need distance fields from "
                f"{len(sources)} pickup and drop cells over {self.cells_per_env} cells, above "
                f"the {MAX_TASK_TABLE:,}-entry limit; narrow its cargo_zone or drop_zone")
        fields = self.distance_rows(free, self.to_cells(sources))
        self.table = fields.ravel()
        self.by_cell = np.ascontiguousarray(fields.T)
        self.table_row_of = np.full(self.cells_per_env, -1, dtype=np.int64)
        self.table_row_of[sources] = np.arange(len(sources))

    def _allocate(self) -> None:
        super()._allocate()
        self._lifelong_arrays()

    def _task_cells(self, env: int) -> tuple[np.ndarray, np.ndarray]:
        return self.cargo_candidates, self.drop_candidates

    def _pickup_distances(self, rows: slice | np.ndarray) -> np.ndarray:
        # the cell-major copy: one vehicle's distances to every item come from one short row,
        # not one cache line per item of a large table (measured 3x faster at 1,000 x 1,000)
        dist = self.by_cell[self.cell[rows][:, :, None], self.cargo_row[rows][:, None, :]]
        dist = dist.astype(np.int64)
        return np.where(self.alive[rows][:, None, :], dist, FAR)

    def _rows_of(self, env: np.ndarray, cells: np.ndarray) -> np.ndarray:
        return self.table_row_of[cells]


class ProceduralLifelongCore(LifelongTasks, ProceduralCore):
    """Lifelong tasks on procedural worlds: each env's table covers its own layout's pickup
    and drop cells, built at reset; the table grows (64 sources at a time) when a layout
    needs more, and a snapshot carries its size."""

    def _allocate(self) -> None:
        self.sources_per_env = 0
        self.table = np.zeros(0, dtype=np.int16)
        super()._allocate()
        self._lifelong_arrays()
        self.row_of = np.full((self.num_envs, self.cells_per_env), -1, dtype=np.int64)
        self.task_cells: list[tuple[np.ndarray, np.ndarray] | None] = [None] * self.num_envs
        self.STATE_FIELDS = (*self.STATE_FIELDS, "row_of")

    def _install(self, env: int, sourced: SourcedLayout) -> None:
        super()._install(env, sourced)
        self._keep_task_cells(env, sourced)

    def _keep_task_cells(self, env: int, sourced: SourcedLayout) -> None:
        """Env ``env``'s pickup and drop cells on its layout ``sourced``."""
        drops = drop_candidates(sourced.layout, sourced.grid, sourced.starts)
        self.task_cells[env] = (self.to_flat(sourced.cargo), self.to_flat(drops))

    def _task_cells(self, env: int) -> tuple[np.ndarray, np.ndarray]:
        cells = self.task_cells[env]
        if cells is None:
            raise ConfigError(f"env {env} has no layout before its first reset")
        return cells

    def _grow(self, sources: int) -> None:
        """Room for ``sources`` fields per env (the old fields kept)."""
        size = -(-sources // 64) * 64
        total = self.num_envs * size * self.cells_per_env
        if total > MAX_TASK_TABLE:
            raise ConfigError(
                f"lifelong tasks on {self.num_envs} procedural envs need {total:,} distance "
                f"entries ({size} pickup and drop cells per layout), above the "
                f"{MAX_TASK_TABLE:,} limit; use fewer envs or smaller worlds")
        table = np.full((self.num_envs, size, self.cells_per_env), FAR, dtype=np.int16)
        if self.sources_per_env:
            table[:, : self.sources_per_env] = self.table.reshape(
                self.num_envs, self.sources_per_env, self.cells_per_env)
            env, cell = np.nonzero(self.row_of >= 0)
            local = self.row_of[env, cell] - env * self.sources_per_env
            self.row_of[env, cell] = env * size + local
        self.sources_per_env, self.table = size, table.ravel()

    def _episode_tables(self, envs: np.ndarray) -> None:
        sources = [np.union1d(*self._task_cells(int(e))) for e in envs]
        need = max(len(s) for s in sources)
        if need > self.sources_per_env:
            self._grow(need)
        size, cells = self.sources_per_env, self.cells_per_env
        table = self.table.reshape(self.num_envs, size * cells)
        for env, flat in zip(envs, sources, strict=True):
            grid = self.grids[env]
            assert grid is not None  # installed by _draw
            fields = self.distance_rows(grid == FREE, self.to_cells(flat))
            table[env, : len(flat) * cells] = fields.ravel()
            self.row_of[env] = -1
            self.row_of[env, flat] = env * size + np.arange(len(flat))

    def _rows_of(self, env: np.ndarray, cells: np.ndarray) -> np.ndarray:
        return self.row_of[env, cells]

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """As :meth:`ProceduralCore.restore`, the table first sized as the snapshot's."""
        table = snapshot.get("arrays", {}).get("table") if isinstance(snapshot, Mapping) else None
        if table is not None and np.size(table) != self.table.size:
            per_env = np.size(table) // max(self.num_envs * self.cells_per_env, 1)
            if per_env * self.num_envs * self.cells_per_env == np.size(table):
                self.sources_per_env = per_env
                self.table = np.full(np.size(table), FAR, dtype=np.int16)
        super().restore(snapshot)
        for env, key in enumerate(self.layout_keys):
            if key[0] >= 0:
                self._keep_task_cells(env, self.source.build(tuple(int(x) for x in key)))
