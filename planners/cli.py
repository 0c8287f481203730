"""Flags of ``python -m planners {solve,sample}``: one frozen dataclass per subcommand.

tyro generates the parser from :class:`SolveArgs` and :class:`SampleArgs`, so each field's
docstring is its flag's help. :func:`parse_args` keeps the CLI's contract that bad
arguments are one line on stderr and exit status 2. ``--solver``'s choices are the planners of
:mod:`planners.registry`, read when the command line is parsed (so registered ones count).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, NoReturn

import tyro

from planners.registry import planner_names
from planners.sampling import SamplingPlannerName, StateSpace
from warehouse.cli import UsageError, parse, program
from warehouse.scenarios import PaperScenario

PROG = program("python -m planners")


def solver_choices() -> Any:
    """The ``Literal`` of the registered planners' names, for tyro."""
    return Literal[planner_names()]


_WORLD = tyro.conf.create_mutex_group(required=True, title="world (exactly one)")


@dataclass(frozen=True)
class SolveArgs:
    """Solve the first K agents of a MovingAI scenario with a grid solver."""

    map: Path
    """MovingAI .map file."""
    scen: Path
    """MovingAI .scen file."""
    agents: int
    """Number of agents K (the first K lines of the scenario)."""
    solver: Annotated[str, tyro.conf.arg(constructor_factory=solver_choices)] = "cbs"
    """A planner of planners.registry (their guarantees: docs/planners.md)."""
    weight: float = 1.5
    """ECBS suboptimality bound w, in [1, 1000]."""
    time_limit: float = 60.0
    """Wall-clock budget of the search in seconds, in (0, 1e6]."""
    connectivity: Literal[4, 8] = 4
    """8 = single-agent octile A* (needs --agents 1)."""
    seed: int = 0
    """Seed of the randomised solvers, in [0, 2**64 - 2]."""
    json: bool = False
    """Print one JSON object instead of key: value lines."""


@dataclass(frozen=True)
class SampleArgs:
    """Plan one vehicle with an OMPL sampling planner."""

    layout: Annotated[Path | None, _WORLD] = None
    """Layout file (.yaml, .yml, .json or .map); needs --start and --goal."""
    scenario: Annotated[PaperScenario | None, _WORLD] = None
    """Built-in scenario; start and goal default to its first vehicle and first cargo."""
    start: str | None = None
    """X,Y in metres (X,Y,HEADING in radians for the unicycle motions)."""
    goal: str | None = None
    """X,Y in metres (X,Y,HEADING for the unicycle motions)."""
    planner: SamplingPlannerName = "rrtstar"
    """OMPL planner."""
    motion: StateSpace = "disc"
    """disc (holonomic), reeds_shepp or dubins (car-like)."""
    time_limit: float = 1.0
    """Wall-clock budget in seconds, in (0, 1e6]."""
    seed: int | None = None
    """OMPL seed, in [0, 2**64 - 2]; unseeded by default."""
    turning_radius: float | None = None
    """Metres, for reeds_shepp and dubins (default: the cell size)."""
    simplify: bool = True
    """Simplify the path (shortcutting and smoothing) within the time limit."""
    json: bool = False
    """Print one JSON object instead of key: value lines."""


Command = (
    Annotated[SolveArgs, tyro.conf.subcommand("solve")]
    | Annotated[SampleArgs, tyro.conf.subcommand("sample")]
)
"""The subcommands, by name."""


def fail(message: str) -> NoReturn:
    """Print ``message`` as the CLI's one-line error and exit with status 2."""
    print(f"{PROG}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def parse_args(argv: Sequence[str]) -> SolveArgs | SampleArgs:
    """Parse the command line; ``--help`` exits 0, a bad argument calls :func:`fail`."""
    try:
        args: SolveArgs | SampleArgs = parse(
            Command, argv, PROG, description="Solve MovingAI MAPF scenarios with the grid "
            "planners, or plan one vehicle with an OMPL sampling planner.")
    except UsageError as exc:
        fail(str(exc))
    return args
