"""Command line: ``python -m planners {solve,sample} ...``.

``solve --map M.map --scen S.scen --agents K`` reads the first ``K`` agents of a MovingAI
scenario, runs a grid solver and prints a summary, or with ``--json`` one JSON object
(``status``, ``sum_of_costs``, ``makespan``, ``lower_bound``, ``runtime_s``,
``nodes_expanded``, ``paths`` as ``[x, y]`` per step, and ``length`` for single-agent A*).

``sample (--layout L.yaml | --scenario NAME) --start X,Y --goal X,Y`` plans one vehicle with
an OMPL sampling planner; ``--json`` prints ``status``, ``planner``, ``motion``, ``length``,
``runtime_s``, ``message`` and ``path`` as ``[x, y]`` (``[x, y, heading]``) points in metres.
A scenario's first vehicle and first cargo are the default start and goal.

Exit status: 0 solved, 1 timeout or infeasible, 2 bad arguments or files (with a one-line
message). The flags are generated from :mod:`planners.cli`.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

import numpy as np

from planners.checks import check_seed, check_time_limit, check_weight
from planners.cli import SampleArgs, SolveArgs, fail, parse_args
from planners.errors import InstanceError, PlannerError
from planners.registry import planner
from planners.sampling import plan_path
from planners.scen import load_problem
from planners.solvers import solve
from warehouse.errors import WarehouseError
from warehouse.loaders import load_layout
from warehouse.scenarios import builtin_layout


def _point(flag: str, text: str, motion: str) -> tuple[float, ...]:
    form = "X,Y" if motion == "disc" else "X,Y or X,Y,HEADING"
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in ((2,) if motion == "disc" else (2, 3)):
        fail(f"{flag} must be {form} (numbers) for --motion {motion}, got {text!r}")
    return values


def _sample(args: SampleArgs) -> int:
    start = None if args.start is None else _point("--start", args.start, args.motion)
    goal = None if args.goal is None else _point("--goal", args.goal, args.motion)
    if args.layout is not None and (start is None or goal is None):
        fail("--layout needs --start and --goal (only --scenario supplies defaults)")
    try:
        if args.layout is not None:
            layout = load_layout(args.layout)
        else:
            assert args.scenario is not None  # the required mutex group gives one of the two
            layout = builtin_layout(args.scenario)
        result = plan_path(layout, start or layout.vehicles[0], goal or layout.cargo[0],
                           planner=args.planner, motion=args.motion,
                           time_limit=args.time_limit, seed=args.seed,
                           simplify=args.simplify, turning_radius=args.turning_radius)
    except (PlannerError, WarehouseError) as exc:
        fail(str(exc))
    out = result.to_dict()
    if args.json:
        print(json.dumps(out))
    else:
        for key in ("status", "planner", "motion", "length", "runtime_s", "message"):
            if out.get(key) not in (None, ""):
                print(f"{key}: {out[key]}")
        print(f"waypoints: {len(out['path'])}")
    return 0 if result.status.solved else 1


def _solve(args: SolveArgs) -> int:
    if args.connectivity == 8 and args.agents != 1:
        fail("--connectivity 8 is single-agent A*: use --agents 1")
    try:
        problem = load_problem(args.map, args.scen, args.agents)
        solver = "astar" if args.connectivity == 8 else args.solver
        config = planner(solver).configure(weight=args.weight, connectivity=args.connectivity)
        result = solve(problem.grid, problem.starts, problem.goals, solver=solver,
                       time_limit=args.time_limit, rng=np.random.default_rng(args.seed),
                       config=config)
    except (PlannerError, WarehouseError) as exc:
        fail(str(exc))
    out = result.to_dict()
    if result.solver == "astar":
        out["length"] = out["sum_of_costs"]
    if args.json:
        print(json.dumps(out))
    else:
        for key in ("status", "solver", "sum_of_costs", "makespan", "lower_bound", "runtime_s",
                    "nodes_expanded", "length", "message"):
            if out.get(key) not in (None, ""):
                print(f"{key}: {out[key]}")
    return 0 if result.status.solved else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (bad arguments exit 2 with one line)."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        check_time_limit(args.time_limit, "--time-limit")
        if args.seed is not None:
            check_seed(args.seed, "--seed")
        if isinstance(args, SolveArgs):
            check_weight(args.weight, "--weight")
    except InstanceError as exc:
        fail(str(exc))
    if isinstance(args, SampleArgs):
        return _sample(args)
    return _solve(args)


if __name__ == "__main__":
    sys.exit(main())
