"""What an expert dataset is made of: the env, the planner, the count and the seeds."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from planners.sampling import SAMPLING_PLANNERS
from sdrl.errors import GenerationError
from warehouse.scenarios import Motion
from warehouse.spec import EnvSpec

GENERATOR_VERSION = "1"
"""Bumped whenever the planning or recording of an episode changes (invalidates caches)."""
Planner = Literal["cbs", "prioritized", "ompl"]
"""Tour planners: ``cbs`` (CBS over goal sequences, prioritized SIPP if CBS times out) or
``prioritized`` (the large-fleet planner alone), both on the lattice; ``ompl`` (sampling
planners per leg, tracked into actions, prioritized in space-time) for either motion."""
PLANNERS: tuple[Planner, ...] = get_args(Planner)
SEED_STRIDE = 1_000_000


def default_planner(motion: Motion) -> Planner:
    """The expert planner of a motion model: ``cbs`` (lattice) or ``ompl`` (continuous)."""
    return "ompl" if motion == "continuous" else "cbs"


@dataclass(frozen=True)
class ExpertSpec:
    """What to generate; together with the layout's content it keys the cache."""

    env: EnvSpec = field(default_factory=EnvSpec)
    """The env the experts are planned and replayed in."""
    planner: Planner = "cbs"
    """Tour planner: ``cbs``, ``prioritized`` or ``ompl``."""
    sampler: str = "bitstar"
    """The OMPL planner of ``ompl``'s legs (``planners.sampling.SAMPLING_PLANNERS``)."""
    episodes: int = 200
    """Verified episodes to keep."""
    seed: int = 0
    """Base seed; attempt ``i`` resets the env with ``seed * 1_000_000 + i``."""
    time_limit: float = 10.0
    """Planning time limit per episode, seconds."""

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise GenerationError(
                f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}"
            )
        if self.env.motion == "continuous" and self.planner != "ompl":
            raise GenerationError(
                f"planner {self.planner!r} plans on the lattice; continuous experts need "
                "--planner ompl"
            )
        if self.sampler not in SAMPLING_PLANNERS:
            raise GenerationError(
                f"unknown OMPL planner {self.sampler!r}; choose one of "
                f"{', '.join(SAMPLING_PLANNERS)}"
            )
        if self.episodes < 1 or self.time_limit < 0:
            raise GenerationError("episodes must be >= 1 and time_limit >= 0")

    @property
    def dataset_id(self) -> str:
        """The Minari id, ``warehouse/<scenario or layout>-<planner>[-continuous]-v0``."""
        motion = "" if self.env.motion == "lattice" else f"-{self.env.motion}"
        return f"warehouse/{self.env.name}-{self.planner}{motion}-v0"

    def attempt_seed(self, index: int) -> int:
        """The env reset seed of attempt ``index``."""
        return self.seed * SEED_STRIDE + index

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict of the settings."""
        return {"env": self.env.to_dict(), "planner": self.planner, "sampler": self.sampler,
                "episodes": self.episodes, "seed": self.seed, "time_limit": self.time_limit}

    def cache_key(self) -> str:
        """Hash of everything that changes the dataset (not the worker count)."""
        data = {**self.to_dict(), "layout_hash": self.env.layout_hash(),
                "version": GENERATOR_VERSION}
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]
