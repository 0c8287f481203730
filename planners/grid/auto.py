"""The automatic chain: CBS for small fleets, then prioritized planning, then LaCAM.

Up to :data:`CBS_MAX_VEHICLES` agents, CBS over the goal sequences (Sharon et al. 2015,
optimal sum of costs) gets its share of the time; larger fleets, or a CBS that runs out of
its share, go to prioritized SIPP planning (Silver 2005; Phillips & Likhachev 2011), and if
no priority order works in time, to LaCAM (Okumura 2023), which is complete. The result is
the stage that finished, with ``stats["fallbacks"]`` counting the stages that timed out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from planners.errors import InstanceError
from planners.grid.cbs import CBSConfig, solve_cbs
from planners.grid.fleet import solve_lacam
from planners.grid.instance import Instance
from planners.grid.prioritized import solve_prioritized
from planners.result import PlanResult, PlanStatus

CBS_MAX_VEHICLES = 32
"""CBS is tried up to this many agents. Measured on generated rack warehouses, CBS proves
the tours' optimum in well under a second up to 64 vehicles, but prioritized planning is
within 0.5% of it there at a tenth of the time, and CBS's risk of spending its whole share
on one hard conflict grows with the fleet."""


@dataclass(frozen=True)
class AutoConfig:
    """How the chain shares its time limit."""

    cbs_share: float = 0.5
    """Fraction of the time limit CBS gets before falling back, in (0, 1]."""
    prioritized_share: float = 0.5
    """Fraction of the time then left prioritized planning gets before LaCAM, in (0, 1]."""
    cbs_max_vehicles: int = CBS_MAX_VEHICLES
    """CBS is skipped for larger fleets."""
    cbs: CBSConfig = field(default_factory=CBSConfig)
    """The CBS improvements to use."""

    def __post_init__(self) -> None:
        for name in ("cbs_share", "prioritized_share"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise InstanceError(f"{name} must be in (0, 1], got {getattr(self, name)}")


def solve_auto(
    instance: Instance, config: AutoConfig, *, time_limit: float, rng: np.random.Generator
) -> PlanResult:
    """Run the chain on a prepared :class:`Instance` within ``time_limit`` seconds."""
    deadline = time.perf_counter() + time_limit
    head = [config.cbs_share] if instance.n <= config.cbs_max_vehicles else []
    shares = [*head, config.prioritized_share, 1.0]
    stages = [_cbs, _prioritized, _lacam][3 - len(shares):]
    result, fallbacks = None, 0
    for stage, share in zip(stages, shares, strict=True):
        budget = share * (deadline - time.perf_counter())
        if result is not None and budget <= 0:
            break
        result = stage(instance, config, max(budget, 0.0), rng)
        if result.status is not PlanStatus.TIMEOUT:
            break
        fallbacks += 1
    assert result is not None  # the chain has at least two stages
    return replace(result, stats={**result.stats, "fallbacks": float(fallbacks)})


def _cbs(instance: Instance, config: AutoConfig, limit: float,
         rng: np.random.Generator) -> PlanResult:
    return solve_cbs(instance, time_limit=limit, config=config.cbs)


def _prioritized(instance: Instance, config: AutoConfig, limit: float,
                 rng: np.random.Generator) -> PlanResult:
    return solve_prioritized(instance, time_limit=limit, rng=rng)


def _lacam(instance: Instance, config: AutoConfig, limit: float,
           rng: np.random.Generator) -> PlanResult:
    return solve_lacam(instance, time_limit=limit, rng=rng)
