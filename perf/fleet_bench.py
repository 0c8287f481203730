"""Large-fleet benchmark: LaCAM and PIBT against prioritized planning (pp, the baseline, in
the same run) with 200 to 1000 vehicles on MovingAI's warehouse and 512 on generated racks.

``python tools/bench.py fleet`` or ``python perf/fleet_bench.py``; the defaults are the full
protocol (K = 200, 500, 1000 on warehouse-10-20-10-2-1 random scenarios 1-5, K = 512 on five
generated 128 x 128 rack layouts, 60 s per instance), which took 11 minutes on the loaded
2-core machine, most of it pp spending its whole limit at K = 1000. A reduced run of about
two minutes:

    python tools/bench.py fleet --agents 200 1000 --scens 1 2 --layouts 1 --time-limit 20

Protocol: the agents are the first K lines of a random scenario; on a generated layout (the
``procedural`` world's held-out racks, as the lifelong-large suite builds them) the starts
and goals are distinct free cells drawn with ``np.random.default_rng(seed)``. A time is the
wall-clock seconds of :func:`planners.solve`, so it includes building the instance's
distance tables; a failure counts as the time limit. Every plan is checked (starts, goals,
unit moves on free cells, no vertex or swap conflict) and an invalid one counts as failed.
Printed per solver and instance set: success, median and max seconds, median and max cost
over the lower bound (the sum of single-agent shortest paths), and the median of each
instance's time over pp's on the instances both solve. Targets: LaCAM solves every
warehouse instance with 200 agents in 2 s, with 1000 in 30 s, and every generated one in
30 s; the exit status is 0 when every target that was run holds.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tyro
from tqdm import tqdm

from planners.grid.conflicts import first_conflict, padded
from planners.grid.graph import GridMap
from planners.scen import load_grid, load_scen
from planners.solvers import solve
from warehouse.geometry import FREE
from warehouse.sources import SPLIT_SEEDS, GeneratedSource, WorldParams

REPO = Path(__file__).resolve().parents[1]
MAP = "warehouse-10-20-10-2-1"
BASELINE = "pp"
TARGETS = {f"{MAP} K=200": 2.0, f"{MAP} K=1000": 30.0}
"""Instance set -> seconds within which LaCAM must solve every instance of it."""
GENERATED_TARGET = 30.0
"""Seconds within which LaCAM must solve every generated instance."""


def default_data() -> Path:
    """The MovingAI folder: ``$MAPF_BENCHMARK_DIR`` or ``shared/data`` beside the repo."""
    env = os.environ.get("MAPF_BENCHMARK_DIR")
    return Path(env) if env else REPO.parent / "shared" / "data" / "mapf-benchmark"


@dataclass(frozen=True)
class FleetBenchArgs:
    """Flags of ``bench.py fleet`` (defaults: the full protocol)."""

    data: Path = field(default_factory=default_data)
    """MovingAI folder (the warehouse map and its random scenarios)."""
    solvers: tuple[str, ...] = ("lacam", "pibt", BASELINE)
    """Fleet planners by registry name; pp is the baseline of the time ratios."""
    agents: tuple[int, ...] = (200, 500, 1000)
    """Agent counts K on the MovingAI warehouse."""
    scens: tuple[int, ...] = (1, 2, 3, 4, 5)
    """Random scenario numbers (and rng seeds) on the MovingAI warehouse."""
    layout_agents: int = 512
    """Agents on each generated layout."""
    layout_size: int = 128
    """Side of the generated rack layouts, cells."""
    layouts: tuple[int, ...] = (1, 2, 3, 4, 5)
    """Generated layouts, by seed (offset into the held-out seeds); none: skip them."""
    time_limit: float = 60.0
    """Seconds per instance and solver."""


@dataclass
class Outcome:
    """One solver on one instance."""

    solved: bool
    seconds: float
    ratio: float | None
    """Sum of costs over the lower bound (None unless solved)."""


def plan_error(grid: GridMap, starts: np.ndarray, goals: np.ndarray,
               paths: tuple[np.ndarray, ...]) -> str | None:
    """What is wrong with a plan of ``(col, row)`` paths, or ``None`` if it is valid."""
    if len(paths) != len(starts):
        return f"{len(paths)} paths for {len(starts)} agents"
    pos = padded(paths)
    if not (pos[:, 0] == starts).all() or not (pos[:, -1] == goals).all():
        return "a path does not run from its start to its goal"
    if not grid.free[pos[..., 1], pos[..., 0]].all():
        return "a path leaves the free cells"
    if (np.abs(np.diff(pos, axis=1)).sum(axis=2) > 1).any():
        return "a path jumps"
    conflict = first_conflict(paths)
    return None if conflict is None else f"{conflict.kind} conflict at t={conflict.time}"


def run(grid: GridMap, starts: np.ndarray, goals: np.ndarray, solver: str, seed: int,
        limit: float) -> Outcome:
    """Solve one instance, time it and check the plan."""
    began = time.perf_counter()
    result = solve(grid, starts, goals, solver=solver, time_limit=limit,
                   rng=np.random.default_rng(seed))
    took = time.perf_counter() - began
    if not result.status.solved:
        return Outcome(False, limit, None)
    error = plan_error(grid, starts, goals, result.paths)
    if error is not None:
        print(f"{solver}: invalid plan ({error})", file=sys.stderr)
        return Outcome(False, limit, None)
    return Outcome(True, took, result.suboptimality)


def movingai_sets(args: FleetBenchArgs) -> list[tuple[str, list[tuple]]]:
    """``(name, [(grid, starts, goals, seed), ...])`` per K on the MovingAI warehouse."""
    grid = load_grid(args.data / f"{MAP}.map")
    sets = []
    for k in args.agents:
        cases = []
        for scen in args.scens:
            agents = load_scen(args.data / f"{MAP}-random-{scen}.scen")[:k]
            cases.append((grid, np.array([a.start for a in agents]),
                          np.array([a.goal for a in agents]), scen))
        sets.append((f"{MAP} K={k}", cases))
    return sets


def generated_set(args: FleetBenchArgs) -> tuple[str, list[tuple]]:
    """The generated rack layouts with random distinct starts and goals."""
    size = args.layout_size
    source = GeneratedSource(WorldParams(min_size=size, max_size=size, split="eval"))
    cases = []
    for seed in args.layouts:
        layout = source.build((SPLIT_SEEDS["eval"] + seed, size, size))
        grid = GridMap(layout.grid == FREE)
        rng = np.random.default_rng(seed)
        picks = rng.choice(grid.n, size=(2, args.layout_agents), replace=False)
        starts, goals = grid.cells[picks[0]], grid.cells[picks[1]]
        cases.append((grid, starts, goals, seed))
    return f"racks {size}x{size} K={args.layout_agents}", cases


def summary(outcomes: list[Outcome], base: list[Outcome] | None) -> str:
    """One table row: success, median and max seconds, cost/LB, time over the baseline."""
    rate = sum(o.solved for o in outcomes) / len(outcomes)
    times = [o.seconds for o in outcomes]
    costs = [o.ratio for o in outcomes if o.ratio is not None]
    med = f"{statistics.median(costs):>9.3f}{max(costs):>9.3f}" if costs else f"{'-':>9}{'-':>9}"
    pairs = [o.seconds / b.seconds for o, b in zip(outcomes, base or [], strict=False)
             if o.solved and b.solved]
    over = f"{statistics.median(pairs):>9.2f}" if pairs else f"{'-':>9}"
    return (f"{rate:>8.0%}{statistics.median(times):>9.2f}{max(times):>8.2f}{med}{over}")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; 0 when every target that was run holds, 1 otherwise."""
    args = tyro.cli(FleetBenchArgs, args=sys.argv[1:] if argv is None else argv,
                    prog="bench.py fleet", description=__doc__.split("\n\n")[0])
    if not (args.data / f"{MAP}.map").is_file():
        print(f"bench.py fleet: error: no {MAP}.map in {args.data}", file=sys.stderr)
        return 2
    sets = movingai_sets(args) + ([generated_set(args)] if args.layouts else [])
    targets = {**TARGETS, **({sets[-1][0]: GENERATED_TARGET} if args.layouts else {})}
    total = len(args.solvers) * sum(len(cases) for _, cases in sets)
    bar = tqdm(total=total, desc="fleet", unit="run", file=sys.stderr)
    table: dict[tuple[str, str], list[Outcome]] = {}
    for name, cases in sets:
        for solver in args.solvers:
            row = table[(name, solver)] = []
            for grid, starts, goals, seed in cases:
                row.append(run(grid, starts, goals, solver, seed, args.time_limit))
                bar.update(1)
    bar.close()
    print(f"\nLarge fleets ({args.time_limit:g} s limit; seconds include the distance tables; "
          f"x {BASELINE}: median time over {BASELINE}'s where both solve)")
    print(f"{'instances':<34}{'solver':<7}{'success':>8}{'med s':>9}{'max s':>8}"
          f"{'cost/LB':>9}{'max':>9}{'x ' + BASELINE:>9}")
    ok = True
    for name, _ in sets:
        for solver in args.solvers:
            outcomes = table[(name, solver)]
            print(f"{name:<34}{solver:<7}{summary(outcomes, table.get((name, BASELINE)))}")
        if name in targets and "lacam" in args.solvers:
            outcomes = table[(name, "lacam")]
            met = all(o.solved and o.seconds <= targets[name] for o in outcomes)
            ok &= met
            print(f"  target: lacam solves every instance in {targets[name]:g} s: "
                  f"{'met' if met else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
