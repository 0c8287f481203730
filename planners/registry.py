"""The planner registry: one entry per planner, read by every command, benchmark and doc.

An entry names a planner once and says what it is: the function that solves a prepared
:class:`~planners.grid.instance.Instance`, its frozen config dataclass, and its
:class:`Capabilities` (which problems it solves, what it guarantees). ``planners.solve``,
the tour planner, ``python -m planners solve --solver``, the expert generator, the oracle
and ``python -m sdrl.benchmark --planner`` all look planners up here, and
:func:`markdown_table` renders the solver table of ``docs/planners.md``. :func:`register`
adds a planner at run time: one module with its solve function and config, plus one entry.

Files saved before the registry use two other names (:data:`RENAMED`): ``cbs`` for the
automatic chain ``auto`` (expert dataset ids such as ``warehouse/dynamic-cbs-v0``, expert
metadata, a saved ``oracle.planner``) and ``prioritized`` for ``pp``. Only readers of saved
things translate them (:func:`from_saved`); no command offers them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal, Protocol

import numpy as np

from planners.errors import InstanceError
from planners.grid.astar import AStarConfig, astar
from planners.grid.auto import AutoConfig, solve_auto
from planners.grid.cbs import CBSConfig, solve_cbs
from planners.grid.ecbs import ECBSConfig, solve_ecbs
from planners.grid.fleet import PIBTConfig, solve_lacam, solve_pibt
from planners.grid.instance import Instance
from planners.grid.prioritized import solve_prioritized
from planners.result import PlanResult

Problem = Literal["single", "fleet", "tours"]
"""One agent to one goal; a fleet, one goal each (MAPF); a fleet through goal sequences."""
Guarantee = Literal["optimal", "bounded", "complete", "incomplete"]
"""What a returned plan or a failure proves: an optimal sum of costs; a cost within a
factor of the optimum; a plan whenever one exists (given time); only a valid plan."""


class SolveFn(Protocol):
    """Plan ``instance`` within ``time_limit`` seconds (0 times out at once)."""

    def __call__(self, instance: Instance, config: Any, *, time_limit: float,
                 rng: np.random.Generator) -> PlanResult: ...


@dataclass(frozen=True)
class Capabilities:
    """What a planner solves and what it guarantees.

    Attributes:
        problems: the kinds of problem it accepts.
        guarantee: the strongest claim its plans carry.
    """

    problems: frozenset[Problem]
    guarantee: Guarantee

    def solves(self, problem: Problem) -> bool:
        """Whether it accepts ``problem``."""
        return problem in self.problems


@dataclass(frozen=True)
class NoOptions:
    """The config of a planner without settings."""


@dataclass(frozen=True)
class PlannerEntry:
    """One planner.

    Attributes:
        name: its one name, in every command, result and table.
        solve: the function that plans a prepared instance.
        config: its frozen config dataclass; ``config()`` is the default.
        capabilities: what it solves and guarantees.
        method: the method and its reference, for the table.
        claim: the guarantee in words, for the table.
    """

    name: str
    solve: SolveFn
    config: type
    capabilities: Capabilities
    method: str
    claim: str

    def configure(self, **options: Any) -> Any:
        """Its config with the given ``options`` that are fields of it (the rest ignored)."""
        names = {f.name for f in fields(self.config)}
        return self.config(**{k: v for k, v in options.items() if k in names})


def _astar(instance: Instance, config: AStarConfig, *, time_limit: float,
           rng: np.random.Generator) -> PlanResult:
    if instance.n != 1 or len(instance.goal_seqs[0]) != 1:
        raise InstanceError("astar plans one agent to one goal; choose a fleet planner")
    cells = instance.grid.cells
    return astar(instance.grid, cells[instance.starts[0]], cells[instance.finals[0]],
                 connectivity=config.connectivity, time_limit=time_limit)


def _cbs(instance: Instance, config: CBSConfig, *, time_limit: float,
         rng: np.random.Generator) -> PlanResult:
    return solve_cbs(instance, time_limit=time_limit, config=config)


def _ecbs(instance: Instance, config: ECBSConfig, *, time_limit: float,
          rng: np.random.Generator) -> PlanResult:
    return solve_ecbs(instance, time_limit=time_limit, weight=config.weight)


def _pp(instance: Instance, config: NoOptions, *, time_limit: float,
        rng: np.random.Generator) -> PlanResult:
    return solve_prioritized(instance, time_limit=time_limit, rng=rng)


def _lacam(instance: Instance, config: NoOptions, *, time_limit: float,
           rng: np.random.Generator) -> PlanResult:
    return solve_lacam(instance, time_limit=time_limit, rng=rng)


def _pibt(instance: Instance, config: PIBTConfig, *, time_limit: float,
          rng: np.random.Generator) -> PlanResult:
    return solve_pibt(instance, time_limit=time_limit, max_steps=config.max_steps, rng=rng)


_ALL: frozenset[Problem] = frozenset(("single", "fleet", "tours"))
_PLANNERS: dict[str, PlannerEntry] = {e.name: e for e in (
    PlannerEntry("astar", _astar, AStarConfig, Capabilities(frozenset({"single"}), "optimal"),
                 "A* (Hart et al. 1968), 4- or 8-connected (octile, no corner cutting)",
                 "optimal; 8-connected lengths equal the `.scen` `optimal_length` column"),
    PlannerEntry("cbs", _cbs, CBSConfig, Capabilities(_ALL, "optimal"),
                 "CBS (Sharon et al. 2015) + ICBS prioritisation, bypass, WDG heuristic, "
                 "rectangle, corridor and target reasoning, conflict-avoidance tie-breaking",
                 "optimal sum of costs, or `TIMEOUT` with a lower bound"),
    PlannerEntry("ecbs", _ecbs, ECBSConfig, Capabilities(_ALL, "bounded"),
                 "ECBS (Barer et al. 2014): focal search at both levels, weight `w` = 1.5",
                 "cost <= `w` x optimum, with the proved lower bound; or `TIMEOUT`"),
    PlannerEntry("pp", _pp, NoOptions, Capabilities(_ALL, "incomplete"),
                 "prioritized planning with SIPP (Silver 2005; Phillips & Likhachev 2011), "
                 "order restarts",
                 "valid plan or `TIMEOUT`; lower bound = sum of single-agent optima"),
    PlannerEntry("lacam", _lacam, NoOptions, Capabilities(_ALL, "complete"),
                 "LaCAM (Okumura 2023) with PIBT as successor generator",
                 "a plan, or `INFEASIBLE` proved, given time; lower bound reported"),
    PlannerEntry("pibt", _pibt, PIBTConfig, Capabilities(_ALL, "incomplete"),
                 "PIBT (Okumura et al. 2022) rollout with LaCAM3's swap (Okumura 2023)",
                 "valid plan when it finishes; no completeness proof (LaCAM has one)"),
    PlannerEntry("auto", solve_auto, AutoConfig, Capabilities(_ALL, "complete"),
                 "`cbs` up to 32 agents, then `pp`, then `lacam`, each on the previous "
                 "one's timeout",
                 "as the stage that finished: optimal from `cbs`, else a valid plan"),
)}
RENAMED: Mapping[str, str] = {"cbs": "auto", "prioritized": "pp"}
"""Planner names in files saved before the registry, by the planner they named; read only."""


def register(entry: PlannerEntry) -> None:
    """Add a planner at run time (remove it with :func:`unregister`).

    Raises:
        InstanceError: the name is taken.
    """
    if entry.name in _PLANNERS:
        raise InstanceError(f"a planner named {entry.name!r} is already registered")
    _PLANNERS[entry.name] = entry


def unregister(name: str) -> None:
    """Remove a planner :func:`register` added (or any other, by name)."""
    planner(name)
    del _PLANNERS[name]


def planner(name: str, problem: Problem | None = None) -> PlannerEntry:
    """The entry named ``name`` (that solves ``problem``, if given).

    Raises:
        InstanceError: no such planner (or it does not solve ``problem``), naming the
            planners there are.
    """
    entry = _PLANNERS.get(name)
    if entry is None or (problem is not None and not entry.capabilities.solves(problem)):
        what = "planner" if problem is None else f"{problem} planner"
        raise InstanceError(f"unknown {what} {name!r}; choose one of "
                            f"{', '.join(planner_names(problem))}")
    return entry


def planner_names(problem: Problem | None = None) -> tuple[str, ...]:
    """Names of the planners (that solve ``problem``), in table order."""
    return tuple(name for name, e in _PLANNERS.items()
                 if problem is None or e.capabilities.solves(problem))


def tour_planners(*, storable: bool = False) -> tuple[str, ...]:
    """Names of the planners that plan cargo tours, in table order.

    Args:
        storable: leave out the names saved files use for another planner (``cbs`` meant
            ``auto`` there), so that every name a run saves reads back as the planner it
            named: the choices of anything that saves a planner name.
    """
    return tuple(n for n in planner_names("tours") if not (storable and n in RENAMED))


def from_saved(name: str) -> str:
    """The planner a name read from a saved file means (:data:`RENAMED`, else itself)."""
    return RENAMED.get(name, name)


def saved_name(name: str) -> str:
    """The name files saved before the registry used for ``name`` (itself if not renamed):
    what expert dataset ids and cache keys carry, so existing ones stay valid."""
    return next((old for old, new in RENAMED.items() if new == name), name)


def markdown_table() -> str:
    """The solver table of ``docs/planners.md``, rendered from the entries."""
    rows = ["| name | solves | guarantee | method | in detail |", "| --- | --- | --- | --- | --- |"]
    for e in _PLANNERS.values():
        problems = ", ".join(p for p in ("single", "fleet", "tours")
                             if e.capabilities.solves(p))
        rows.append(f"| `{e.name}` | {problems} | {e.capabilities.guarantee} | {e.method} "
                    f"| {e.claim} |")
    return "\n".join(rows) + "\n"
