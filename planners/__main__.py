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
message).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import NoReturn

import numpy as np

from planners.errors import PlannerError
from planners.sampling import MOTIONS, SAMPLING_PLANNERS, plan_path
from planners.solvers import SOLVERS, solve
from warehouse.errors import WarehouseError
from warehouse.layout import load_layout
from warehouse.scenarios import SCENARIOS, builtin_layout


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``planners`` argument parser."""
    parser = _Parser(prog="python -m planners",
                     description="Solve MovingAI MAPF scenarios with the grid planners.")
    sub = parser.add_subparsers(dest="command", required=True)
    solve_cmd = sub.add_parser("solve", help="solve the first K agents of a MovingAI scenario")
    solve_cmd.add_argument("--map", required=True, help="MovingAI .map file")
    solve_cmd.add_argument("--scen", required=True, help="MovingAI .scen file")
    solve_cmd.add_argument("--agents", type=int, required=True, help="number of agents K")
    solve_cmd.add_argument("--solver", default="cbs", choices=sorted(SOLVERS),
                           help="cbs (optimal), ecbs (bounded), pp, lacam, pibt (large fleets), "
                           "astar (K = 1)")
    solve_cmd.add_argument("--weight", type=float, default=1.5,
                           help="ECBS suboptimality bound w >= 1")
    solve_cmd.add_argument("--time-limit", type=float, default=60.0, help="seconds")
    solve_cmd.add_argument("--connectivity", type=int, choices=(4, 8), default=4,
                           help="8 = single-agent octile A* (needs --agents 1)")
    solve_cmd.add_argument("--seed", type=int, default=0, help="seed of randomised solvers")
    solve_cmd.add_argument("--json", action="store_true", help="print one JSON object")
    sample = sub.add_parser("sample", help="plan one vehicle with an OMPL sampling planner")
    world = sample.add_mutually_exclusive_group(required=True)
    world.add_argument("--layout", help="layout file (.yaml, .yml, .json or .map)")
    world.add_argument("--scenario", choices=SCENARIOS,
                       help="built-in scenario; start and goal default to its first vehicle "
                       "and first cargo")
    sample.add_argument("--start", help="X,Y in metres (X,Y,HEADING in radians for the "
                        "unicycle motions)")
    sample.add_argument("--goal", help="X,Y in metres (X,Y,HEADING for the unicycle motions)")
    sample.add_argument("--planner", default="rrtstar", choices=SAMPLING_PLANNERS)
    sample.add_argument("--motion", default="disc", choices=MOTIONS,
                        help="disc (holonomic), reeds_shepp or dubins (car-like)")
    sample.add_argument("--time-limit", type=float, default=1.0, help="seconds")
    sample.add_argument("--seed", type=int, default=None, help="OMPL seed (>= 0)")
    sample.add_argument("--turning-radius", type=float, default=None,
                        help="metres, for reeds_shepp and dubins (default: the cell size)")
    sample.add_argument("--no-simplify", action="store_true", help="skip path simplification")
    sample.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def _point(parser: argparse.ArgumentParser, flag: str, text: str, motion: str) -> tuple[float, ...]:
    form = "X,Y" if motion == "disc" else "X,Y or X,Y,HEADING"
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in ((2,) if motion == "disc" else (2, 3)):
        parser.error(f"{flag} must be {form} (numbers) for --motion {motion}, got {text!r}")
    return values


def _sample(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    start = None if args.start is None else _point(parser, "--start", args.start, args.motion)
    goal = None if args.goal is None else _point(parser, "--goal", args.goal, args.motion)
    if args.layout is not None and (start is None or goal is None):
        parser.error("--layout needs --start and --goal (only --scenario supplies defaults)")
    try:
        layout = load_layout(args.layout) if args.layout else builtin_layout(args.scenario)
        result = plan_path(layout, start or layout.vehicles[0], goal or layout.cargo[0],
                           planner=args.planner, motion=args.motion,
                           time_limit=args.time_limit, seed=args.seed,
                           simplify=not args.no_simplify, turning_radius=args.turning_radius)
    except (PlannerError, WarehouseError) as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    out = result.to_dict()
    if args.json:
        print(json.dumps(out))
    else:
        for key in ("status", "planner", "motion", "length", "runtime_s", "message"):
            if out.get(key) not in (None, ""):
                print(f"{key}: {out[key]}")
        print(f"waypoints: {len(out['path'])}")
    return 0 if result.status.solved else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.time_limit <= 0:
        parser.error(f"--time-limit must be positive, got {args.time_limit}")
    if args.command == "sample":
        return _sample(parser, args)
    if args.connectivity == 8 and args.agents != 1:
        parser.error("--connectivity 8 is single-agent A*: use --agents 1")
    from planners.scen import load_problem

    try:
        problem = load_problem(args.map, args.scen, args.agents)
        solver = "astar" if args.connectivity == 8 else args.solver
        result = solve(problem.grid, problem.starts, problem.goals, solver=solver,
                       time_limit=args.time_limit, connectivity=args.connectivity,
                       rng=np.random.default_rng(args.seed), weight=args.weight)
    except (PlannerError, WarehouseError) as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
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


if __name__ == "__main__":
    sys.exit(main())
