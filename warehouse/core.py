"""The batched lattice engine: B warehouse envs x n vehicles stepped with array operations.

Every face of the environment (the gymnasium env at B = 1, the vector env at B = n, the
PettingZoo env) drives this one class, so they agree by construction and there is one step
function to optimise.

State lives in flat arrays over a padded grid (POGEMA-style): the occupancy grid is padded
by ``pad = obs_radius`` cells coded ``WALL``, so a move off the world is a wall hit without
bounds checks and an observation window is a fixed set of flat offsets. Cells are flat
indices ``(row + pad) * padded_cols + (col + pad)``.

Step semantics (lattice, MAPF-exact): each vehicle proposes a move; a move into an obstacle
or wall fails (the vehicle stays, obstacle/wall penalty). Then vehicles that would end in one
cell (vertex conflict) or swap cells (swap conflict) all stay with the agent penalty; this
repeats until no conflict is left (a vehicle bumped back can block another, at most n
rounds). A vehicle that ends on an uncollected cargo picks it.

Targets: at reset and after every step each vehicle's observed cargoes (``near_idx``,
``near_dist``) are recomputed. Slot 0 is the vehicle's target, the cargo ``EnvConfig.
assignment`` gives it (:mod:`warehouse.assignment`: the nearest, a greedy matching, or a
tour plan from :meth:`WarehouseCore.set_tours`), the other slots its nearest other
uncollected cargoes; :meth:`WarehouseCore.targets` reads the targets.

Resets draw positions with each env's own ``np.random.Generator`` (a short loop over the
envs being reset); ``step`` itself has no Python loop over envs or vehicles. The arrays named
in ``STATE_FIELDS`` and those generators are the episodes' whole state, which
:meth:`WarehouseCore.snapshot` copies out and :meth:`WarehouseCore.restore` puts back.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

import numpy as np
from gymnasium.utils import seeding

from warehouse.actions import ACTION_NAMES, MOVES, validate_actions
from warehouse.assignment import assign, check_tours, target_first, tour_targets
from warehouse.config import EnvConfig
from warehouse.conflicts import resolve_conflicts
from warehouse.distances import FAR, padded_distances
from warehouse.draws import draw_cells, episode_counts
from warehouse.errors import ConfigError, ResetNeededError
from warehouse.geometry import FREE, OBSTACLE, WALL, occupancy_grid
from warehouse.layout import Layout
from warehouse.observe import (
    BLOCKED_BIT,
    CARGO_BIT,
    VEHICLE_BIT,
    ObsArrays,
    Observer,
    nearest_cargo,
)
from warehouse.rewards import REWARD_TERMS
from warehouse.snapshot import check_snapshot, take_snapshot
from warehouse.zones import check_counts, drawable_cells

_MAX_TABLE = 40_000_000
"""Largest geodesic distance table (entries) built for randomised instances."""
COLLISION_KINDS = ("obstacle", "wall", "agent")


class WarehouseCore:
    """State and step of ``num_envs`` independent warehouse episodes on one layout.

    Args:
        layout: the warehouse (its vehicles and cargo are the fixed instance).
        config: environment options.
        num_envs: batch size B.
    """

    STATE_FIELDS: tuple[str, ...] = (
        "cell", "cargo_cell", "cargo_row", "alive", "cargo_grid", "layer", "near_idx",
        "near_dist", "left", "steps", "ep_return", "ep_collisions", "needs_reset",
    )
    """The per-env arrays (env axis first) that reset and step change: with the generators,
    the whole state of the episodes (:meth:`snapshot`). With ``assignment="tours"`` an
    engine's own tuple adds :attr:`TOUR_FIELDS`."""
    TOUR_FIELDS: tuple[str, ...] = ("owner", "rank")
    """The tour plans (:meth:`set_tours`): ``(B, k)`` owner vehicle (-1: none) and rank."""
    distance_dtype: type[np.generic] = np.int64
    """Type of the distances to cargo (whole cells on the lattice)."""

    def __init__(self, layout: Layout, config: EnvConfig, num_envs: int):
        if num_envs < 1:
            raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
        self.layout, self.config, self.num_envs = layout, config, num_envs
        self.n_vehicles, self.n_cargo = episode_counts(layout, config)
        grid = occupancy_grid(layout)
        self.rows, self.cols = grid.shape
        self._frame(self.rows, self.cols)
        self.static = self.pad_grid(grid)
        self.max_steps: int | np.ndarray = config.max_steps

        free = grid == FREE
        self.fixed_vehicles = self.to_flat(layout.vehicle_cells())
        self.fixed_cargo = self.to_flat(layout.cargo_cells())
        if config.randomize:
            check_counts(layout, grid, self.n_vehicles, self.n_cargo)
            starts, cargo = drawable_cells(layout, grid)
            self.start_candidates, self.cargo_candidates = self.to_flat(starts), self.to_flat(cargo)
        else:
            self.start_candidates, self.cargo_candidates = self.fixed_vehicles, self.fixed_cargo
        # One joint draw where both zones are the same cells (the paper's dynamic scenario).
        self.joint_draw = np.array_equal(self.start_candidates, self.cargo_candidates)
        self.geodesic = config.rewards.distance == "geodesic"
        self.paper_shaping = config.rewards.shaping == "paper"
        self.per_env_fields = False
        if self.geodesic:
            self._build_distance_table(free)
        self._allocate()

    def _frame(self, rows: int, cols: int) -> None:
        """The padded frame every env's grid sits in (``rows x cols`` cells inside)."""
        pad = self.pad = self.config.obs_radius
        self.padded_cols = cols + 2 * pad
        self.cells_per_env = (rows + 2 * pad) * self.padded_cols
        self.moves = MOVES[:, 1] * self.padded_cols + MOVES[:, 0]

    def pad_grid(self, grid: np.ndarray) -> np.ndarray:
        """A ``(rows, cols)`` occupancy grid in the padded frame, flat; outside it is wall."""
        frame_rows = self.cells_per_env // self.padded_cols
        padded = np.full((frame_rows, self.padded_cols), WALL, dtype=np.int8)
        rows, cols = grid.shape
        padded[self.pad : self.pad + rows, self.pad : self.pad + cols] = grid
        return padded.ravel()

    def _allocate(self) -> None:
        """The per-env state arrays, the observer and the generators."""
        if self.config.guidance and not self.geodesic:
            raise ConfigError("guidance reads the geodesic distance fields; drop guidance or "
                              "use rewards.distance='geodesic'")
        self.observer = self._make_observer()
        b, n, k = self.num_envs, self.n_vehicles, self.n_cargo
        config = self.config
        self.cell = np.zeros((b, n), dtype=np.int64)
        self.cargo_cell = np.zeros((b, k), dtype=np.int64)
        self.cargo_row = np.zeros((b, k), dtype=np.int64)
        self.alive = np.zeros((b, k), dtype=bool)
        self.cargo_grid = np.full((b, self.cells_per_env), -1, dtype=np.int16)
        self.static_bits = np.where(self.static != FREE, BLOCKED_BIT, 0).astype(np.uint8)
        self.layer = np.zeros((b, self.cells_per_env), dtype=np.uint8)
        self.nearest_count = min(config.nearest_cargo, k)
        self.near_idx = np.zeros((b, n, self.nearest_count), dtype=np.int64)
        self.near_dist = np.zeros((b, n, self.nearest_count), dtype=self.distance_dtype)
        self.left = np.zeros(b, dtype=np.int64)
        self.steps = np.zeros(b, dtype=np.int64)
        self.ep_return = np.zeros((b, n), dtype=np.float64)
        self.ep_collisions = np.zeros((b, 3), dtype=np.int64)
        self.needs_reset = np.ones(b, dtype=bool)
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(b)]
        self.action_names = ACTION_NAMES
        self._not_self = ~np.eye(n, dtype=bool)[None]
        self.assigned = config.assignment != "nearest"
        self.tours = config.assignment == "tours"
        self.owner = np.full((b, k), -1, dtype=np.int64)
        self.rank = np.zeros((b, k), dtype=np.int64)
        if self.tours:  # nearest and greedy snapshots stay as they were
            self.STATE_FIELDS = (*self.STATE_FIELDS, *self.TOUR_FIELDS)

    # ------------------------------------------------------------------ coordinates
    def to_flat(self, cells: np.ndarray) -> np.ndarray:
        """``(..., 2)`` ``(col, row)`` cells to flat padded indices."""
        cells = np.asarray(cells, dtype=np.int64)
        return (cells[..., 1] + self.pad) * self.padded_cols + cells[..., 0] + self.pad

    def to_cells(self, flat: np.ndarray) -> np.ndarray:
        """Flat padded indices to ``(..., 2)`` ``(col, row)`` cells."""
        row, col = np.divmod(flat, self.padded_cols)
        return np.stack([col - self.pad, row - self.pad], axis=-1)

    # ------------------------------------------------------------------ distances
    def _build_distance_table(self, free: np.ndarray) -> None:
        """Geodesic distances from every cell a cargo can occupy, shared by all envs; where
        that table would pass ``_MAX_TABLE`` entries, per-env fields from each episode's own
        cargo instead (built at reset: memory ``B * k * cells``, never cells squared)."""
        sources = self.cargo_candidates
        if len(sources) * self.cells_per_env > _MAX_TABLE:
            self.per_env_fields = True
            self.free = free
            self.table = np.full(self.num_envs * self.n_cargo * self.cells_per_env, FAR,
                                 dtype=np.int16)
            return
        self.table = self.distance_rows(free, self.to_cells(sources)).ravel()
        self.table_row_of = np.full(self.cells_per_env, -1, dtype=np.int64)
        self.table_row_of[sources] = np.arange(len(sources))

    def distance_rows(self, free: np.ndarray, sources: np.ndarray) -> np.ndarray:
        """``(S, cells)`` int16 padded distance rows from ``(S, 2)`` cells (``FAR`` where a
        cell is unreachable or outside ``free``)."""
        return padded_distances(free, sources, self.pad, self.padded_cols, self.cells_per_env)

    def distances(self, rows: slice | np.ndarray) -> np.ndarray:
        """``(b, n, k)`` distances from the vehicles of the given envs to every cargo."""
        cell, cargo_cell = self.cell[rows], self.cargo_cell[rows]
        if self.geodesic:
            index = self.cargo_row[rows][:, None, :] * self.cells_per_env + cell[:, :, None]
            return self.table[index].astype(np.int64)
        vr, vc = np.divmod(cell, self.padded_cols)
        cr, cc = np.divmod(cargo_cell, self.padded_cols)
        return np.abs(vr[:, :, None] - cr[:, None, :]) + np.abs(vc[:, :, None] - cc[:, None, :])

    # ------------------------------------------------------------------ reset
    def seed(self, env_index: int, seed: int | None) -> None:
        """Re-seed one env's generator (gymnasium's ``np_random`` construction)."""
        self.rngs[env_index] = seeding.np_random(seed)[0]

    def reset(self, envs: np.ndarray) -> None:
        """Start new episodes in the envs whose indices are given."""
        envs = np.asarray(envs, dtype=np.int64)
        if envs.size == 0:
            return
        k = self.n_cargo
        vehicles, cargo = self._draw(envs)
        self.cell[envs] = vehicles
        self.cargo_cell[envs] = cargo
        if self.geodesic:
            self.cargo_row[envs] = self._cargo_rows(envs, cargo)
        self.alive[envs] = True
        self.cargo_grid[envs] = -1
        self.cargo_grid[envs[:, None], cargo] = np.arange(k, dtype=np.int16)
        self.layer[envs] = self._static_bits(envs)
        self.layer[envs[:, None], cargo] |= CARGO_BIT
        self.layer[envs[:, None], vehicles] |= VEHICLE_BIT
        self._place(envs)
        self.owner[envs] = -1
        self.rank[envs] = 0
        self.near_idx[envs], self.near_dist[envs] = self._aim(envs, self.distances(envs))
        self.left[envs] = k
        self.steps[envs] = 0
        self.ep_return[envs] = 0.0
        self.ep_collisions[envs] = 0
        self.needs_reset[envs] = False

    def _draw(self, envs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(b, n)`` vehicle and ``(b, k)`` cargo cells of new episodes in ``envs``."""
        n, k = self.n_vehicles, self.n_cargo
        if not self.config.randomize:
            return (np.broadcast_to(self.fixed_vehicles, (len(envs), n)),
                    np.broadcast_to(self.fixed_cargo, (len(envs), k)))
        drawn = [draw_cells(self.rngs[i], self.start_candidates, self.cargo_candidates, n, k,
                            self.joint_draw) for i in envs]
        return np.stack([v for v, _ in drawn]), np.stack([c for _, c in drawn])

    def _cargo_rows(self, envs: np.ndarray, cargo: np.ndarray) -> np.ndarray:
        """Rows of the distance table for the new episodes' cargo (per-env fields: built)."""
        if not self.per_env_fields:
            return self.table_row_of[cargo]
        k, cells = self.n_cargo, self.cells_per_env
        table = self.table.reshape(self.num_envs, k * cells)
        for i, row in zip(envs, cargo, strict=True):
            table[i] = self.distance_rows(self.free, self.to_cells(row)).ravel()
        return envs[:, None] * k + np.arange(k)

    def _static_bits(self, envs: np.ndarray) -> np.ndarray:
        """The blocked-cell bits a new episode's layer starts from."""
        return self.static_bits

    # ------------------------------------------------------------------ step
    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        """Validate a ``(B, n)`` integer action array and return it as int64."""
        return validate_actions(actions, (self.num_envs, self.n_vehicles), self.action_names)

    def _place(self, envs: np.ndarray) -> None:
        """Motion-model state of freshly reset envs (the lattice model has none)."""

    def _move(self, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """Targets ``(B, n)`` cells and the obstacle, wall and agent hits of ``actions``."""
        current = self.cell
        proposed = current + self.moves[actions]
        code = self._codes(proposed)
        hit_obstacle = code == OBSTACLE
        hit_wall = code == WALL
        target = np.where(code == FREE, proposed, current)
        if self.n_vehicles > 1:
            target, hit_agent = resolve_conflicts(current, target, self._not_self)
        else:
            hit_agent = np.zeros_like(hit_obstacle)
        return target, hit_obstacle, hit_wall, hit_agent

    def _codes(self, cells: np.ndarray) -> np.ndarray:
        """``(B, n)`` occupancy codes of flat cells, one row per env."""
        return self.static[cells]

    def _arrivals(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cargo picked by moving to ``target``: per-vehicle counts ``(B, n)``, and the
        ``(env, cargo)`` index pairs of every pick."""
        cargo_here = self.cargo_grid[np.arange(self.num_envs)[:, None], target]
        picked = cargo_here >= 0
        env_idx, veh_idx = np.nonzero(picked)
        return picked.astype(np.int64), env_idx, cargo_here[env_idx, veh_idx].astype(np.int64)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every env one step.

        The ``closer`` shaping measures the distance before and after the move to the same
        cargo, the vehicle's target before the step (``paper``: pays ``closer`` when it
        shrank; ``potential`` with an assignment: ``closer * (d - gamma * d')``, 0 where the
        target is out of reach). A target that changes after the step (reassigned, or taken
        by another vehicle) is measured from the next step on, so the change itself pays
        nothing. ``potential`` with ``nearest`` keeps the potential of the nearest cargo
        (:mod:`warehouse.rewards`).

        Returns:
            ``(vehicle_rewards (B, n), terminated (B,), truncated (B,), terms)`` where
            ``terms`` maps each reward term to its ``(B, n)`` values.
        """
        actions, current, target, hits = self._advance(actions)
        hit_obstacle, hit_wall, hit_agent = hits
        rewards_cfg = self.config.rewards
        picked, env_idx, taken = self._arrivals(target)
        if env_idx.size:
            where = self.cargo_cell[env_idx, taken]
            self.alive[env_idx, taken] = False
            np.subtract.at(self.left, env_idx, 1)
            self.cargo_grid[env_idx, where] = -1
            self.layer[env_idx, where] &= ~CARGO_BIT

        d_after_all = self.distances(slice(None))
        before = self.near_dist[:, :, 0]
        # the target held before the move, even if the move (or another vehicle) took it
        same = np.take_along_axis(d_after_all, self.near_idx[:, :, :1], axis=2)[:, :, 0]
        if self.paper_shaping:
            closer = np.where(same < before, rewards_cfg.closer, 0.0)
        elif self.assigned:
            reach = (before < FAR) & (same < FAR)
            closer = np.where(reach, rewards_cfg.closer * (before - rewards_cfg.gamma * same),
                              0.0)
        else:
            after = np.where(self.alive[:, None, :], d_after_all, FAR).min(axis=2)
            after = np.where(after >= FAR, 0, after)
            closer = rewards_cfg.closer * (before - rewards_cfg.gamma * after)
        self.near_idx, self.near_dist = self._aim(slice(None), d_after_all)

        all_done = self.left == 0
        hits = (hit_obstacle, hit_wall, hit_agent)
        return self._settle(closer, picked, (picked > 0) & all_done[:, None], hits, all_done)

    def _advance(self, actions: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """The motion of every task's step: ``(actions, cells before, cells after, (obstacle,
        wall, agent) hits)``, the vehicles moved in the layer.

        Raises:
            ResetNeededError: an env not started or ended.
            ActionError: actions of the wrong shape or range.
        """
        if self.needs_reset.any():
            env = int(np.flatnonzero(self.needs_reset)[0])
            raise ResetNeededError(
                f"env {env} must be reset before stepping (not started, or its episode ended)"
            )
        actions = self.check_actions(actions)
        current = self.cell
        target, hit_obstacle, hit_wall, hit_agent = self._move(actions)
        rows = np.arange(self.num_envs)[:, None]
        self.layer[rows, current] &= ~VEHICLE_BIT
        self.layer[rows, target] |= VEHICLE_BIT
        self.cell = target
        return actions, current, target, (hit_obstacle, hit_wall, hit_agent)

    def _target_shaping(self, before: np.ndarray, same: np.ndarray) -> np.ndarray:
        """The ``closer`` term towards a target held through the step: distance ``before``
        and ``same`` after (``paper``: ``closer`` when it shrank; ``potential``: ``closer *
        (d - gamma * d')``; 0 where the target is out of reach)."""
        rewards_cfg = self.config.rewards
        if self.paper_shaping:
            return np.where((same < before) & (before < FAR), rewards_cfg.closer, 0.0)
        reach = (before < FAR) & (same < FAR)
        return np.where(reach, rewards_cfg.closer * (before - rewards_cfg.gamma * same), 0.0)

    def _settle(self, closer: np.ndarray, picks: np.ndarray, completes: np.ndarray,
                hits: tuple[np.ndarray, ...], done: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """The end of every task's step: the reward terms of ``(B, n)`` ``closer`` values,
        pick and complete counts and obstacle, wall and agent hits; the step and episode
        counters; and the ends (``done``: the task's own termination)."""
        rewards_cfg = self.config.rewards
        hit_obstacle, hit_wall, hit_agent = hits
        terms = {
            "step": np.full(closer.shape, rewards_cfg.step),
            "closer": closer,
            "pick": picks * rewards_cfg.pick,
            "complete": completes * rewards_cfg.complete,
            "obstacle": hit_obstacle * rewards_cfg.obstacle,
            "wall": hit_wall * rewards_cfg.wall,
            "agent": hit_agent * rewards_cfg.agent,
        }
        vehicle_rewards = cast(np.ndarray, sum(terms[t] for t in REWARD_TERMS))
        self.steps += 1
        self.ep_return += vehicle_rewards
        self.ep_collisions += np.stack(
            [hit_obstacle.sum(1), hit_wall.sum(1), hit_agent.sum(1)], axis=1
        )
        terminated: np.ndarray = done
        if self.config.reset_on_collision:
            terminated = terminated | (hit_obstacle | hit_wall | hit_agent).any(axis=1)
        truncated = (self.steps >= self.max_steps) & ~terminated
        self.needs_reset |= terminated | truncated
        return vehicle_rewards, terminated, truncated, terms

    # ------------------------------------------------------------------ targets
    def _aim(self, rows: slice | np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(near_idx, near_dist)`` of the given envs from their ``(b, n, k)`` distances:
        the target first, then the nearest other uncollected cargo."""
        alive = self.alive[rows]
        dist = np.where(alive[:, None, :], dist, FAR)
        if not self.assigned:
            return nearest_cargo(dist, self.nearest_count)
        fixed = (tour_targets(self.owner[rows], self.rank[rows], alive, self.n_vehicles)
                 if self.tours else None)
        return target_first(dist, assign(dist, alive, fixed), self.nearest_count)

    def set_tours(self, envs: np.ndarray, owner: np.ndarray, rank: np.ndarray) -> None:
        """Give running episodes a plan (``assignment="tours"``) until their next reset.

        A vehicle's target is then its uncollected owned cargo of lowest rank (ties: lowest
        index); vehicles that own none left are matched greedily to the uncollected cargo no
        tour targets (the nearest one beyond that). :func:`warehouse.assignment.plan_arrays`
        turns a planner's per-vehicle tours into one env's row of ``owner`` and ``rank``.

        Args:
            envs: ``(b,)`` env indices.
            owner: ``(b, k)`` the vehicle that collects each cargo, -1 for none.
            rank: ``(b, k)`` the cargo's place in its owner's visiting order (lowest first).

        Raises:
            ConfigError: another assignment, or an argument of the wrong shape or range.
            ResetNeededError: an env not started or ended (its reset would drop the plan).
        """
        if not self.tours:
            raise ConfigError(f"set_tours needs assignment='tours', this env has "
                              f"assignment={self.config.assignment!r}")
        envs, owner, rank = check_tours(envs, owner, rank, self.num_envs, self.n_vehicles,
                                        self.n_cargo)
        if self.needs_reset[envs].any():
            env = int(envs[self.needs_reset[envs]][0])
            raise ResetNeededError(f"env {env} must be reset before set_tours (its reset would "
                                   "drop the plan)")
        self.owner[envs], self.rank[envs] = owner, rank
        self.near_idx[envs], self.near_dist[envs] = self._aim(envs, self.distances(envs))

    def targets(self) -> np.ndarray:
        """``(B, n)`` the cargo each vehicle aims at (its first observed cargo, the ``closer``
        shaping's target), -1 where no uncollected cargo is in reach."""
        return np.where(self.near_dist[:, :, 0] < FAR, self.near_idx[:, :, 0], -1)

    def point_cells(self) -> np.ndarray:
        """``(B, k)`` flat cells of the points :meth:`targets` index (the cargo here)."""
        return self.cargo_cell

    def point_rows(self) -> np.ndarray:
        """``(B, k)`` the distance-table row of every point (geodesic distances only)."""
        return self.cargo_row

    def target_cells(self) -> np.ndarray:
        """``(B, n, 2)`` ``(col, row)`` cells of :meth:`targets`, ``(-1, -1)`` where none."""
        target = self.targets()
        flat = np.take_along_axis(self.cargo_cell, np.maximum(target, 0), axis=1)
        return np.where(target[..., None] >= 0, self.to_cells(flat), -1)

    # ------------------------------------------------------------------ state
    def snapshot(self) -> dict[str, Any]:
        """The episodes' state: ``{"num_envs": B, "arrays": {name: copy}, "rngs": JSON}``.

        ``arrays`` holds the :attr:`STATE_FIELDS`, ``rngs`` each env generator's
        ``bit_generator.state``; :meth:`restore` puts it back, here or in a fresh engine of
        the same layout, options and batch size.
        """
        return take_snapshot(self.num_envs, self.state_arrays(), self.rngs)

    def restore(self, snapshot: Mapping[str, Any]) -> None:
        """Continue from a :meth:`snapshot`: its arrays (cast to this engine's dtypes) and
        generator states replace the current ones.

        Raises:
            StateError: naming the field that does not fit (missing, unknown, wrong shape or
                env count); then nothing is changed.
        """
        current = self.state_arrays()
        arrays, states = check_snapshot(snapshot, current, self.rngs)
        for name, value in arrays.items():
            current[name][...] = value  # in place: views and observers keep their arrays
        for rng, state in zip(self.rngs, states, strict=True):
            rng.bit_generator.state = state

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The live arrays of the episodes' state (:attr:`STATE_FIELDS`, and the per-env
        distance fields), env axis first: what :meth:`snapshot` copies."""
        arrays = {name: getattr(self, name) for name in self.STATE_FIELDS}
        if self.per_env_fields:  # the episodes' own distance fields
            arrays["table"] = self.table
        return arrays

    # ------------------------------------------------------------------ reporting
    def _make_observer(self) -> Observer:
        """The observation builder of this motion model (a motion model may extend it)."""
        return Observer(self.num_envs, self.rows, self.cols, self.pad, self.n_cargo,
                        self.config.nearest_cargo, self.config.guidance)

    def _observed(self) -> ObsArrays:
        """The arrays the observer reads (a motion model may add its own)."""
        return ObsArrays(
            self.layer, self.cell, self.cargo_cell, self.near_idx, self.near_dist, self.left,
            *self._fields(),
        )

    def _fields(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The geodesic distance fields and each cargo's row in them (None: manhattan)."""
        return (self.table, self.cargo_row) if self.geodesic else (None, None)

    def observe(self, envs: np.ndarray | None = None) -> np.ndarray:
        """``(B, n, obs_dim)`` float32 observations (of the given envs only, if any)."""
        return self.observer.observe(self._observed(), envs)

    def layout_of(self, env: int) -> Layout:
        """The layout env ``env`` runs on (one for all envs here)."""
        return self.layout

    def shape_of(self, env: int) -> tuple[int, int]:
        """``(rows, cols)`` of env ``env``'s layout."""
        return self.rows, self.cols

    def static_of(self, env: int) -> np.ndarray:
        """Env ``env``'s flat padded occupancy codes."""
        return self.static

    def positions(self) -> np.ndarray:
        """``(B, n, 2)`` ``(col, row)`` cells of every vehicle."""
        return self.to_cells(self.cell)

    def cargo_left(self) -> np.ndarray:
        """``(B,)`` number of uncollected cargoes."""
        return self.left.copy()

    def episode_metrics(self) -> dict[str, np.ndarray]:
        """The paper's four metrics (and collisions by kind) of the current episodes, ``(B,)``."""
        collisions = self.ep_collisions
        return {
            "return": self.ep_return.mean(axis=1),
            "steps": self.steps.copy(),
            "completion_rate": (self.n_cargo - self.left) / self.n_cargo,
            "collisions": collisions.sum(axis=1),
            **{
                f"collisions_{kind}": collisions[:, i].copy()
                for i, kind in enumerate(COLLISION_KINDS)
            },
        }
