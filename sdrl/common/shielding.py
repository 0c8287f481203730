"""A shield of :mod:`planners.shield` run over a warehouse engine's envs.

:class:`Shielder` reads what a shield needs from the engine, without changing it: each
env's frame (its free cells), the vehicles' cells, and their goals with the distance fields
to them (:class:`warehouse.goals.EngineGoals`). It turns proposed actions, and optionally a
policy's probabilities, into preferences, keeps the fallback's progress per vehicle, and
returns the joint action the engine then executes. Training (``--shield`` on
``sdrl.train``, where only the sampled actions are known) and deployment
(:class:`sdrl.deploy.controller.Controller`, which also has the probabilities) share it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.shield import (
    FallbackConfig,
    Frame,
    GoalDistances,
    PIBTShield,
    Progress,
    ShieldName,
    naive_shield,
    shield_priorities,
)
from planners.shield.fallback import planner_preferences
from sdrl.errors import SdrlError
from warehouse.core import WarehouseCore
from warehouse.geometry import FREE
from warehouse.goals import EngineGoals

PROPOSAL_BONUS = 2.0
"""Added to the proposed action's preference so that it is every vehicle's first choice
(probabilities are at most 1)."""
UNKNOWN_CONFIDENCE = 0.5
"""The confidence of a proposal whose probabilities are not given."""


def engine_of(env: Any) -> WarehouseCore:
    """The lattice engine behind a warehouse env face (gymnasium, vector or PettingZoo).

    Raises:
        SdrlError: not a warehouse env, or not on the lattice.
    """
    for candidate in (env, getattr(env, "unwrapped", None), getattr(env, "env", None)):
        core = getattr(candidate, "core", None)
        if isinstance(core, WarehouseCore):
            if core.config.motion != "lattice":
                raise SdrlError("a shield drives lattice envs; this env has motion="
                                f"{core.config.motion!r}")
            return core
    raise SdrlError(f"{type(env).__name__} is not a warehouse env (no engine found)")


class Shielder:
    """One shield over every env of an engine.

    Args:
        core: the engine.
        shield: none, naive or pibt.
        swap: pibt's swap operation.
        fallback: pibt's handover of stuck vehicles to the planner.
    """

    def __init__(self, core: WarehouseCore, shield: ShieldName,
                 swap: bool = True, fallback: FallbackConfig | None = None):
        self.core, self.shield = core, shield
        self.pibt = PIBTShield(swap=swap)
        self.progress = Progress(fallback or FallbackConfig(), (core.num_envs, core.n_vehicles))
        self.goals = EngineGoals(core)
        self.frames: dict[int, Frame] = {}
        self.changed = 0
        self.decided = 0

    def __call__(self, actions: np.ndarray, probs: np.ndarray | None = None) -> np.ndarray:
        """``(B, n)`` int64 executed actions for ``(B, n)`` proposed ones (and their
        ``(B, n, 5)`` probabilities: the rest of each vehicle's preference order; without
        them the other moves are ranked by distance to the goal)."""
        actions = np.asarray(actions, dtype=np.int64)
        if self.shield == "none":
            chosen = actions
        elif self.shield == "naive":
            core = self.core
            free = np.stack([self.frame(e).free for e in range(core.num_envs)])
            chosen = naive_shield(free, core.padded_cols, core.cell, actions)
        else:
            chosen = self._pibt(actions, probs)
        self.changed += int((chosen != actions).sum())
        self.decided += chosen.size
        return chosen

    def frame(self, env: int) -> Frame:
        """Env ``env``'s frame, checked at each episode's start (a procedural env may have
        drawn a new layout)."""
        core, known = self.core, self.frames.get(env)
        if known is None or core.steps[env] == 0:
            free = core.static_of(env) == FREE
            if known is None or not np.array_equal(known.free, free):
                self.frames[env] = Frame.from_padded(free, core.padded_cols)
        return self.frames[env]

    def _pibt(self, actions: np.ndarray, probs: np.ndarray | None) -> np.ndarray:
        """CS-PIBT over every env, with the fallback's handovers."""
        core, progress = self.core, self.progress
        progress.reset(np.flatnonzero(core.steps == 0))
        view = self.goals.view()
        progress.update(view.goals, view.distance(core.cell))
        if probs is None:
            preferences = np.zeros((*actions.shape, 5))
            confidence = np.full(actions.shape, UNKNOWN_CONFIDENCE)
        else:
            preferences = np.array(probs, dtype=np.float64)
            confidence = preferences.max(axis=2)
        np.put_along_axis(preferences, actions[:, :, None], PROPOSAL_BONUS, axis=2)
        handed = progress.handed_over
        priorities = shield_priorities(progress.since, confidence, handed)
        chosen = np.empty_like(actions)
        for e in range(core.num_envs):
            frame = self.frame(e)
            goals = GoalDistances(view.table(e), view.rows[e], core.cells_per_env)
            prefs = preferences[e]
            if handed[e].any():
                moves = core.cell[e][:, None] + frame.moves
                prefs = np.where(handed[e][:, None], planner_preferences(goals.at(moves)),
                                 prefs)
            chosen[e] = self.pibt(frame, core.cell[e], prefs, goals, priorities[e])
        return chosen

    @property
    def handovers(self) -> np.ndarray:
        """``(B,)`` handovers to the planner in each env's current episode."""
        return self.progress.handovers.copy()

    @property
    def planner_share(self) -> np.ndarray:
        """``(B,)`` the share of vehicle-steps the planner drove in each env's episode."""
        return self.progress.planner_share
