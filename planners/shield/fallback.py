"""Deadlock and livelock handling: a vehicle that stops making progress is handed over.

:class:`Progress` follows every vehicle's distance to its goal. A vehicle progresses when
that distance falls below the least it has reached for this goal (or it gets a new goal).
One that has not progressed for ``patience`` steps (stuck behind others, or wandering back
and forth) is handed to the planner for ``window`` steps: its preferences become PIBT's
own, the shortest-path ranking of its moves, and its priority rises above every vehicle
still driven by the policy, so priority inheritance pushes the others out of its way. The
counts of handovers are the fallback's report (how often the policy needed the planner).

The time since a vehicle last progressed is also the base of every vehicle's shield
priority (:func:`shield_priorities`), as in PIBT, so the longer a vehicle waits the sooner
it is served.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.errors import InstanceError

HANDOVER_BOOST = 1.0e6
"""Priority added to a handed-over vehicle (above any waiting time)."""


@dataclass(frozen=True)
class FallbackConfig:
    """When a stuck vehicle is handed to the planner, and for how long."""

    patience: int = 2
    """Steps without progress before the handover (0: never hand over). 2 was chosen on
    training-split procedural worlds (docs/hybrid.md), never on the benchmark's."""
    window: int = 8
    """Steps the planner then drives the vehicle."""

    def __post_init__(self) -> None:
        if self.patience < 0 or self.window < 1:
            raise InstanceError(f"fallback patience must be >= 0 and window >= 1, got "
                                f"patience={self.patience}, window={self.window}")


class Progress:
    """Per-vehicle progress towards the goal over a batch of ``(B, n)`` vehicles."""

    FIELDS = ("best", "goal", "since", "handover", "handovers", "driven", "steps")
    """The arrays that are the tracker's whole state."""

    def __init__(self, config: FallbackConfig, shape: tuple[int, int]):
        self.config = config
        self.best = np.zeros(shape, dtype=np.int64)
        self.goal = np.full(shape, -1, dtype=np.int64)
        self.since = np.zeros(shape, dtype=np.int64)
        self.handover = np.zeros(shape, dtype=np.int64)
        self.handovers = np.zeros(shape[0], dtype=np.int64)
        self.driven = np.zeros(shape[0], dtype=np.int64)
        self.steps = np.zeros(shape[0], dtype=np.int64)

    def reset(self, envs: np.ndarray) -> None:
        """Forget the envs whose episodes restart."""
        for name in ("best", "since", "handover", "handovers", "driven", "steps"):
            getattr(self, name)[envs] = 0
        self.goal[envs] = -1

    def update(self, goal: np.ndarray, distance: np.ndarray) -> None:
        """Record the vehicles' goals and distances after a step (or at the start)."""
        progressed = (goal != self.goal) | (distance < self.best)
        self.best = np.where(progressed, distance, self.best)
        self.goal = goal.copy()
        self.since = np.where(progressed, 0, self.since + 1)
        self.handover = np.maximum(self.handover - 1, 0)
        patience = self.config.patience
        if patience:
            start = (self.since >= patience) & (self.handover == 0)
            self.handover[start] = self.config.window
            self.since[start] = 0
            self.handovers += start.sum(axis=1)
        self.driven += self.handed_over.sum(axis=1)
        self.steps += 1

    @property
    def planner_share(self) -> np.ndarray:
        """``(B,)`` the share of vehicle-steps the planner drove in each env's episode."""
        return self.driven / np.maximum(self.steps * self.best.shape[1], 1)

    def snapshot(self) -> dict[str, np.ndarray]:
        """The tracker's arrays (copies), for a checkpoint."""
        return {name: getattr(self, name).copy() for name in self.FIELDS}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a :meth:`snapshot` of a tracker of the same shape.

        Raises:
            InstanceError: a field is missing or has another shape.
        """
        for name in self.FIELDS:
            value = np.asarray(state.get(name))
            if value.shape != getattr(self, name).shape:
                raise InstanceError(f"fallback state field {name!r}: expected shape "
                                    f"{getattr(self, name).shape}, got {value.shape}")
        for name in self.FIELDS:
            getattr(self, name)[...] = state[name]

    @property
    def handed_over(self) -> np.ndarray:
        """``(B, n)`` bool: vehicles the planner drives this step."""
        return self.handover > 0


def shield_priorities(since: np.ndarray, confidence: np.ndarray,
                      handed_over: np.ndarray) -> np.ndarray:
    """Who the shield serves first: handed-over vehicles, then the longest without progress,
    then the most confident (``confidence`` in [0, 1], e.g. the top action's probability)."""
    return np.where(handed_over, HANDOVER_BOOST, 0.0) + since + np.clip(confidence, 0.0, 0.999)


def planner_preferences(candidate_distance: np.ndarray) -> np.ndarray:
    """PIBT's own ranking as preferences: nearer the goal is better (``(..., 5)``)."""
    return -np.asarray(candidate_distance, dtype=np.float64)
