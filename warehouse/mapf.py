"""One-shot MAPF tasks: a start and a goal per vehicle, played as an RL episode.

With ``EnvConfig.task="mapf"`` the layout's cargo are the goals: vehicle ``i`` must reach
cargo ``i`` (so ``n_cargo`` equals ``n_vehicles``), from the layout's fixed vehicles and cargo
(a MovingAI ``.scen`` instance made into a layout) or drawn from its zones at every reset
with ``randomize``. Goals are never collected: the episode succeeds, and terminates, at the
first step where every vehicle stands on its own goal; it truncates at ``max_steps``.
Motion and collisions are the lattice engine's, so a conflict-free MAPF plan replays with
zero collisions and its cost here equals the planner's.

**Observation**: the cargo worlds' layout; the cargo channel shows every goal, the first
point is the vehicle's own goal with its path guidance, the others the nearest other goals.
**Rewards** (Table 1 units): ``pick`` (+30) the first time a vehicle reaches its goal,
``complete`` (+30) each when all stand on their goals, ``step``, collisions, and ``closer``
towards the own goal.

**Metrics** (POGEMA's names where they exist): ``csr`` (cooperative success: 1 when every
vehicle is on its goal at the end), ``isr`` (individual success: the share of vehicles on
their goals at the end), ``makespan`` and ``sum_of_costs`` (a vehicle's cost is the step it
last arrived on its goal; NaN unless the episode succeeded), with ``completion_rate`` the
``isr``.
"""

from __future__ import annotations

import numpy as np

from warehouse.assignment import target_first
from warehouse.core import WarehouseCore
from warehouse.errors import ConfigError

MAPF_FIELDS: tuple[str, ...] = ("reached", "arrived_at")
"""The per-env arrays one-shot tasks add to an engine's state."""


class MapfCore(WarehouseCore):
    """One-shot MAPF episodes on one layout (module doc)."""

    def _allocate(self) -> None:
        if self.n_cargo != self.n_vehicles:
            raise ConfigError(f"task='mapf' gives each vehicle one goal: n_cargo must equal "
                              f"n_vehicles, got {self.n_cargo} goals for {self.n_vehicles} "
                              "vehicles")
        if not self.geodesic:
            raise ConfigError("task='mapf' reads geodesic distance fields; drop "
                              "rewards.distance='manhattan'")
        if self.config.motion != "lattice":
            raise ConfigError("task='mapf' runs on the lattice motion model only")
        super()._allocate()
        b, n = self.num_envs, self.n_vehicles
        self.reached = np.zeros((b, n), dtype=bool)
        self.arrived_at = np.zeros((b, n), dtype=np.int64)
        self.STATE_FIELDS = (*self.STATE_FIELDS, *MAPF_FIELDS)
        self.assigned = True  # the potential shaping of an assigned target

    def reset(self, envs: np.ndarray) -> None:
        super().reset(envs)
        envs = np.asarray(envs, dtype=np.int64)
        on = self.cell[envs] == self.cargo_cell[envs]
        self.reached[envs] = on
        self.arrived_at[envs] = 0
        self.left[envs] = self.n_vehicles - on.sum(axis=1)

    def _aim(self, rows: slice | np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The own goal first, then the nearest other goals."""
        b, n = dist.shape[:2]
        own = np.broadcast_to(np.arange(n), (b, n))
        return target_first(dist, own, self.nearest_count)

    def set_tours(self, envs: np.ndarray, owner: np.ndarray, rank: np.ndarray) -> None:
        """Refused: a MAPF vehicle's goal is fixed."""
        raise ConfigError("set_tours plans cargo tours; a MAPF vehicle's goal is fixed")

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every env one step (module doc).

        Returns:
            ``(vehicle_rewards (B, n), terminated (B,), truncated (B,), terms)``.
        """
        actions, current, target, hits = self._advance(actions)
        dist = self.distances(slice(None))
        before = self.near_dist[:, :, 0]
        same = np.take_along_axis(dist, self.near_idx[:, :, :1], axis=2)[:, :, 0]
        closer = self._target_shaping(before, same)
        self.near_idx, self.near_dist = self._aim(slice(None), dist)
        on = target == self.cargo_cell
        arrived = on & (current != target)
        first = on & ~self.reached
        self.reached |= on
        self.arrived_at = np.where(arrived, self.steps[:, None] + 1, self.arrived_at)
        all_on = on.all(axis=1)
        self.left = self.n_vehicles - on.sum(axis=1)
        return self._settle(closer, first, np.broadcast_to(all_on[:, None], on.shape), hits,
                            all_on)

    def episode_metrics(self) -> dict[str, np.ndarray]:
        """The paper's metrics with ``csr``, ``isr``, ``makespan`` and ``sum_of_costs``."""
        metrics = super().episode_metrics()
        on = self.cell == self.cargo_cell
        success = on.all(axis=1)
        isr = on.mean(axis=1)
        metrics.update({
            "completion_rate": isr,
            "csr": success.astype(np.float64),
            "isr": isr,
            "makespan": np.where(success, self.arrived_at.max(axis=1), np.nan),
            "sum_of_costs": np.where(success, self.arrived_at.sum(axis=1), np.nan),
        })
        return metrics
