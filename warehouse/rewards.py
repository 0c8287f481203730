"""The external reward: Table 1 of the SDRL paper, and the shaping rules.

Per vehicle and step the reward is the sum of these terms (``info["reward_terms"]``):

========== ======= ===========================================================
term       default when
========== ======= ===========================================================
step       -0.1    every step, waiting included
closer     +0.6    ``paper``: the distance to the target decreased (see below)
pick       +30     the vehicle entered a cell holding an uncollected cargo
complete   +30     that pick collected the last cargo of the episode
obstacle   -15     the move ran into an obstacle (the vehicle stays)
wall       -15     the move ran into a wall (the vehicle stays)
agent      -30     a vertex or swap conflict with another vehicle (both stay)
========== ======= ===========================================================

Shaping (the ``closer`` term): in ``paper`` mode the target is the nearest uncollected cargo
chosen before the move, and the term pays ``closer`` when the distance to that same cargo
after the move is smaller, so the step that picks a cargo earns it too. In ``potential``
mode the term is ``closer * (d(s) - gamma * d(s'))`` with ``d`` the distance to the nearest
uncollected cargo (0 once none is left): potential-based shaping (Ng et al. 1999), which
leaves the optimal policy unchanged. Distances are ``geodesic`` (4-connected shortest
paths around obstacles, the default) or ``manhattan``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

from warehouse.errors import ConfigError
from warehouse.validate import check_option

REWARD_TERMS = ("step", "closer", "pick", "complete", "obstacle", "wall", "agent")
MAX_REWARD = 1e6
"""Largest reward term in absolute value: a billion steps of it sum to 1e15, still an exact
integer in float64, and no table needs more (Table 1 tops out at 30)."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward values and shaping rule; the defaults are Table 1 of the paper."""

    pick: float = 30.0
    """Reaching (picking) a cargo."""
    complete: float = 30.0
    """Extra reward on the pick that completes all cargo."""
    obstacle: float = -15.0
    """Running into an obstacle."""
    wall: float = -15.0
    """Running into a wall."""
    agent: float = -30.0
    """Colliding with another vehicle."""
    step: float = -0.1
    """Every step."""
    closer: float = 0.6
    """Moving a step closer to the target (scale of the shaping term)."""
    shaping: Literal["paper", "potential"] = "paper"
    """``paper``: pay ``closer`` on a decrease of the target distance; ``potential``:
    potential-based shaping with the distance as (negative) potential."""
    distance: Literal["geodesic", "manhattan"] = "geodesic"
    """How distances to cargo are measured: around obstacles, or ignoring them."""
    gamma: float = 0.99
    """Discount used by ``potential`` shaping."""

    def __post_init__(self) -> None:
        if self.shaping not in ("paper", "potential"):
            raise ConfigError(
                f"RewardConfig.shaping must be 'paper' or 'potential', got {self.shaping!r}"
            )
        if self.distance not in ("geodesic", "manhattan"):
            raise ConfigError(
                f"RewardConfig.distance must be 'geodesic' or 'manhattan', got {self.distance!r}"
            )
        for term in REWARD_TERMS:
            check_option(f"RewardConfig.{term}", getattr(self, term), -MAX_REWARD, MAX_REWARD)
        check_option("RewardConfig.gamma", self.gamma, 0.0, 1.0, above=True)

    @classmethod
    def from_dict(cls, values: dict[str, object]) -> RewardConfig:
        """Build from a mapping, rejecting unknown keys by name."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known, key=repr)  # keys may be of mixed types
        if unknown:
            raise ConfigError(
                f"unknown reward key {unknown[0]!r}; allowed: {', '.join(sorted(known))}"
            )
        return cls(**values)  # type: ignore[arg-type]
