"""Grid planner benchmark: CBS (with each improvement switched off) against pymapf's CBS, the
held-out scenarios and the warehouse ladder for the CBSH2-style CBS, the large-fleet solvers
on warehouse-10-20-10-2-1, and how closely short time limits hold.

``python tools/bench.py planners`` or ``python perf/planners_bench.py``; the defaults
are the full protocol (every map of the MovingAI data, the first 5 random scenarios,
K = 5..30, 60 s per instance; the held-out ``-even-1`` scenarios of five maps at
K = 10..25; the warehouse ladder K = 20..120; fleets of K = 50..200 in 10 s), which takes
hours. A quick run (a few minutes):

    python perf/planners_bench.py --maps empty-8-8 random-32-32-10 --scens 1 2 \\
        --agents 5 10 15 --time-limit 5 --heldout-maps empty-16-16 random-32-32-10 \\
        --ladder-agents 20 40 60 --ladder-scens 1 3 --no-pymapf --fleet-agents 50 200 \\
        --fleet-scens 1

The held-out section (``--heldout-*``) runs the configurations of ``--compare`` (default:
``full`` and ``old``, the configuration before WDG and symmetry reasoning, as the baseline)
and pymapf on scenarios never used to tune anything; the ladder runs them on
warehouse-10-20-10-2-1 at growing K, beside the published CBSH2-RTC figures (quoted, not
run). Both print each solver's time over the baseline measured in the same run.

Protocol (as in the MovingAI MAPF papers): agents are the first K lines of a scenario; K
grows, and once a solver fails at some K on a scenario it is counted as failing every larger
K there without being run. Runtimes include building each solver's instance; a failure
counts as the time limit in medians and totals; every solver is warmed up once per map
first. pymapf runs in the same process, on the same instances, in the same run, so the time
ratio (over the instances both solve) compares like with like; when both solve an
instance their costs must agree (both are optimal), and any mismatch is printed.

The deadline section runs each solver with a short limit on 400 agents, beside a heap that
grows by 150k objects per round (as in a long test session or a trainer), once as shipped
(cyclic collector paused, :mod:`planners.gc_pause`) and once with the collector on,
interleaved: the worst overrun of the limit and the nodes expanded in it.
"""

from __future__ import annotations

import gc
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import tyro
from tqdm import tqdm

from planners.grid.cbs import CBSConfig, solve_cbs
from planners.grid.ecbs import solve_ecbs
from planners.grid.fleet import solve_lacam
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.grid.prioritized import solve_prioritized
from planners.registry import planner_names
from planners.scen import load_grid, load_scen
from planners.solvers import solve

REPO = Path(__file__).resolve().parents[1]
ALL_MAPS = ("empty-8-8", "empty-16-16", "random-32-32-10", "room-32-32-4", "maze-32-32-2",
            "warehouse-10-20-10-2-1", "warehouse-10-20-10-2-2")
FLEET_MAP = "warehouse-10-20-10-2-1"
Variant = Literal["full", "no-prioritize", "no-bypass", "no-heuristic", "cg", "dg", "no-cat",
                  "no-target", "no-rectangle", "no-corridor", "old", "plain"]
"""CBS configurations: all improvements, each one switched off (or the heuristic weakened),
the configuration before WDG and symmetry reasoning (``old``), and none."""
VARIANTS: dict[Variant, CBSConfig] = {
    "full": CBSConfig(),
    "no-prioritize": CBSConfig(prioritize=False),
    "no-bypass": CBSConfig(bypass=False),
    "no-heuristic": CBSConfig(heuristic="none"),
    "cg": CBSConfig(heuristic="cg"),
    "dg": CBSConfig(heuristic="dg"),
    "no-cat": CBSConfig(conflict_avoidance=False),
    "no-target": CBSConfig(target_reasoning=False),
    "no-rectangle": CBSConfig(rectangle_reasoning=False),
    "no-corridor": CBSConfig(corridor_reasoning=False),
    "old": CBSConfig(heuristic="cg", rectangle_reasoning=False, corridor_reasoning=False),
    "plain": CBSConfig(prioritize=False, bypass=False, heuristic="none", conflict_avoidance=False,
                       target_reasoning=False, rectangle_reasoning=False,
                       corridor_reasoning=False),
}
HELDOUT_MAPS = ("empty-8-8", "empty-16-16", "random-32-32-10", "room-32-32-4", "maze-32-32-2")
"""Maps of the held-out section (their ``-even-1`` scenarios, never used for tuning)."""
CBSH2_RTC_REFERENCE = ("published CBSH2-RTC (Li et al. 2021, C++), as quoted in issue 23, not "
                       "run here: all five warehouse-10-20-10-2-1 random scenarios at K = 60 "
                       "in 0.06-0.15 s each, and solving on up to K = 120")
PYMAPF = "pymapf"
TARGET_RATIO = 0.5
"""Our CBS time over pymapf's CBS time to reach."""
FLEET_TARGET = (200, 10.0, 1.5)
"""Agents, seconds and cost over the lower bound the large-fleet solver must meet."""
DEADLINE_SOLVERS = {"cbs": solve_cbs, "ecbs": solve_ecbs, "pp": solve_prioritized,
                    "lacam": solve_lacam}
"""The searches of the deadline section by registry name, undecorated: each one's
``__wrapped__`` is the same search with the collector on."""
DEADLINE_SLACK = 0.05
"""Seconds past a short limit a shipped solver may return after."""


def fleet_choices() -> Any:
    """``--fleet-solvers``' choices: the registered planners that solve fleets."""
    return tuple[Literal[planner_names("fleet")], ...]


@dataclass
class Runs:
    """Outcomes of one solver on one map and K: successes, times, costs by instance."""

    solved: list[bool] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    costs: dict[str, float] = field(default_factory=dict)
    ratios: list[float] = field(default_factory=list)


def default_data() -> Path:
    """The MovingAI folder: ``$MAPF_BENCHMARK_DIR`` or ``shared/data`` beside the repo."""
    env = os.environ.get("MAPF_BENCHMARK_DIR")
    return Path(env) if env else REPO.parent / "shared" / "data" / "mapf-benchmark"


@dataclass(frozen=True)
class PlannersBenchArgs:
    """Flags of ``bench.py planners`` (defaults: the full protocol)."""

    data: Path = field(default_factory=default_data)
    """MovingAI folder (maps and random scenarios)."""
    maps: tuple[str, ...] = ALL_MAPS
    """Map names of the CBS section."""
    scens: tuple[int, ...] = (1, 2, 3, 4, 5)
    """Random scenario numbers of the CBS section."""
    agents: tuple[int, ...] = (5, 10, 15, 20, 25, 30)
    """Agent counts K of the CBS section, increasing."""
    time_limit: float = 60.0
    """CBS seconds per instance."""
    variants: tuple[Variant, ...] = tuple(VARIANTS)
    """CBS configurations (each improvement switched off)."""
    pymapf: bool = True
    """Run pymapf's CBS as the baseline."""
    fleet_solvers: Annotated[tuple[str, ...], tyro.conf.arg(
        constructor_factory=fleet_choices)] = ("pp", "ecbs", "lacam")
    """Large-fleet solvers; the first one is checked against the 200-vehicle target."""
    fleet_agents: tuple[int, ...] = (50, 100, 150, 200)
    """Agent counts of the large-fleet section."""
    fleet_scens: tuple[int, ...] = (1, 2, 3, 4, 5)
    """Random scenario numbers of the large-fleet section."""
    fleet_time_limit: float = 10.0
    """Seconds per large-fleet instance."""
    deadline_agents: int = 400
    """Agents of the deadline section (the first K of random scenario 1)."""
    deadline_limit: float = 0.2
    """Seconds each solver gets in the deadline section."""
    deadline_rounds: int = 10
    """Rounds of the deadline section (each grows the heap, then runs both ways)."""
    compare: tuple[Variant, ...] = ("full", "old")
    """CBS configurations of the held-out and ladder sections; the last is the baseline."""
    heldout_maps: tuple[str, ...] = HELDOUT_MAPS
    """Maps of the held-out section."""
    heldout_scen: str = "even-1"
    """Scenario of the held-out section (outside the random-1..5 protocol)."""
    heldout_agents: tuple[int, ...] = (10, 15, 20, 25)
    """Agent counts of the held-out section."""
    ladder_agents: tuple[int, ...] = (20, 40, 60, 80, 100, 120)
    """Agent counts of the warehouse ladder, increasing."""
    ladder_scens: tuple[int, ...] = (1, 2, 3, 4, 5)
    """Random scenarios of the warehouse ladder."""
    sections: tuple[Literal["cbs", "heldout", "ladder", "fleet", "deadline"], ...] = (
        "cbs", "heldout", "ladder", "fleet", "deadline")
    """Sections to run."""


def _pymapf_runner(map_path: Path) -> Callable[[np.ndarray, np.ndarray, float], tuple]:
    import pymapf
    from pymapf.algorithms.cbs import ConflictBasedSearch

    rows = map_path.read_text().splitlines()[4:]
    grid = pymapf.GridMap([[ch not in ".GS" for ch in row] for row in rows])

    def run(starts: np.ndarray, goals: np.ndarray, limit: float) -> tuple[bool, float | None]:
        agents = [pymapf.Agent(str(i), (int(s[1]), int(s[0])), (int(g[1]), int(g[0])))
                  for i, (s, g) in enumerate(zip(starts, goals, strict=True))]
        solver = ConflictBasedSearch(max_expansions=10**12, time_limit=limit)
        solution = solver.solve(pymapf.MAPFProblem(grid, agents))
        return solution is not None, None if solution is None else float(solution.sum_of_costs)

    return run


def _attempt(name: str, grid: GridMap, pm: Callable | None, starts: np.ndarray,
             goals: np.ndarray, limit: float) -> tuple[bool, float | None, float]:
    """Run one solver on one instance: (solved, cost, wall seconds)."""
    began = time.perf_counter()
    if name == PYMAPF:
        assert pm is not None
        ok, cost = pm(starts, goals, limit)
    else:
        result = solve(grid, starts, goals, solver="cbs", time_limit=limit,
                       config=VARIANTS[name])
        ok, cost = result.status.solved, result.sum_of_costs
    return ok, cost, time.perf_counter() - began


def run_cbs(args: PlannersBenchArgs) -> tuple[dict, list[str]]:
    """CBS variants and pymapf on every (map, scen, K); returns results and cost mismatches."""
    solvers = [*args.variants, *([PYMAPF] if args.pymapf else [])]
    table: dict[tuple[str, int, str], Runs] = {}
    mismatches: list[str] = []
    total = len(args.maps) * len(args.scens) * len(args.agents) * len(solvers)
    bar = tqdm(total=total, desc="CBS", unit="run", file=sys.stderr)
    for map_name in args.maps:
        map_path = args.data / f"{map_name}.map"
        grid = load_grid(map_path)
        pm = _pymapf_runner(map_path) if args.pymapf else None
        warm = load_scen(args.data / f"{map_name}-random-{args.scens[0]}.scen")[:2]
        for name in solvers:  # untimed warm-up: first calls pay for imports and caches
            _attempt(name, grid, pm, np.array([a.start for a in warm]),
                     np.array([a.goal for a in warm]), args.time_limit)
        for scen in args.scens:
            agents = load_scen(args.data / f"{map_name}-random-{scen}.scen")
            failed_at: dict[str, int] = {}
            for k in args.agents:
                starts = np.array([a.start for a in agents[:k]])
                goals = np.array([a.goal for a in agents[:k]])
                for name in solvers:
                    runs = table.setdefault((map_name, k, name), Runs())
                    bar.update(1)
                    if name in failed_at or k > len(agents):
                        runs.solved.append(False)
                        runs.times.append(args.time_limit)
                        continue
                    ok, cost, took = _attempt(name, grid, pm, starts, goals, args.time_limit)
                    runs.solved.append(ok)
                    runs.times.append(took if ok else args.time_limit)
                    if ok and cost is not None:
                        runs.costs[f"{scen}"] = cost
                    else:
                        failed_at[name] = k
                costs = {n: table[(map_name, k, n)].costs.get(f"{scen}") for n in solvers}
                known = {c for c in costs.values() if c is not None}
                if len(known) > 1:
                    mismatches.append(f"{map_name} scen {scen} K={k}: {costs}")
    bar.close()
    return table, mismatches


def print_cbs(args: PlannersBenchArgs, table: dict, mismatches: list[str]) -> bool:
    """Print the CBS table; True if the time-ratio target holds."""
    solvers = [*args.variants, *([PYMAPF] if args.pymapf else [])]
    head = f"{'map':<24}{'K':>4}" + "".join(f"{n[:13]:>15}" for n in solvers)
    print(f"\nCBS: success rate / median seconds ({len(args.scens)} scenarios, "
          f"{args.time_limit:g} s limit; failures count as the limit)")
    print(head)
    ours_total = theirs_total = 0.0
    pairs: list[tuple[float, float]] = []
    for map_name in args.maps:
        for k in args.agents:
            cells = []
            for name in solvers:
                runs = table[(map_name, k, name)]
                rate = sum(runs.solved) / len(runs.solved)
                cells.append(f"{rate:4.0%} {statistics.median(runs.times):8.3f}")
            print(f"{map_name:<24}{k:>4}" + "".join(f"{c:>15}" for c in cells))
            if args.pymapf and "full" in args.variants:
                ours, theirs = table[(map_name, k, "full")], table[(map_name, k, PYMAPF)]
                ours_total += sum(ours.times)
                theirs_total += sum(theirs.times)
                pairs += [(a, b) for a, b, x, y in zip(ours.times, theirs.times, ours.solved,
                                                       theirs.solved, strict=True) if x and y]
    for name in solvers:
        runs_all = [table[(m, k, name)] for m in args.maps for k in args.agents]
        solved = sum(sum(r.solved) for r in runs_all)
        count = sum(len(r.solved) for r in runs_all)
        spent = sum(sum(r.times) for r in runs_all)
        print(f"  {name:<14} solved {solved}/{count}, total {spent:.1f} s")
    ok = True
    if args.pymapf and "full" in args.variants and pairs:
        ours_both, theirs_both = (sum(x) for x in zip(*pairs, strict=True))
        ratio = ours_both / theirs_both
        geo = float(np.exp(np.mean([np.log(a / b) for a, b in pairs])))
        ok = ratio <= TARGET_RATIO
        print(f"time ours/pymapf on the {len(pairs)} instances both solved: total {ratio:.3f} "
              f"(target <= {TARGET_RATIO}: {'met' if ok else 'MISSED'}), geometric mean "
              f"{geo:.3f}; over all instances, failures at the limit: "
              f"{ours_total / theirs_total:.3f}")
    print(f"cost mismatches between optimal solvers: {len(mismatches)}")
    for line in mismatches:
        print(f"  {line}")
    return ok and not mismatches


Outcome = tuple[bool, float | None, float]
"""(solved, cost, wall seconds, the limit if unsolved) of one solver on one instance."""


def _compare(args: PlannersBenchArgs, map_name: str, scen: str, ks: tuple[int, ...],
             ladder: bool) -> dict[tuple[int, str], Outcome]:
    """Every compared solver on the first K agents of one scenario for each K in ``ks``;
    on a ``ladder`` a solver that fails at some K counts as failing the larger K, unrun."""
    map_path = args.data / f"{map_name}.map"
    grid = load_grid(map_path)
    agents = load_scen(args.data / f"{map_name}-{scen}.scen")
    pm = _pymapf_runner(map_path) if args.pymapf else None
    names = [*args.compare, *([PYMAPF] if args.pymapf else [])]
    for name in names:  # untimed warm-up, as in the CBS section
        _attempt(name, grid, pm, np.array([a.start for a in agents[:2]]),
                 np.array([a.goal for a in agents[:2]]), args.time_limit)
    out: dict[tuple[int, str], Outcome] = {}
    failed: set[str] = set()
    for k in ks:
        starts = np.array([a.start for a in agents[:k]])
        goals = np.array([a.goal for a in agents[:k]])
        for name in names:
            if name in failed or k > len(agents):
                out[(k, name)] = (False, None, args.time_limit)
                continue
            ok, cost, took = _attempt(name, grid, pm, starts, goals, args.time_limit)
            out[(k, name)] = (ok, cost, took if ok else args.time_limit)
            if not ok and ladder:
                failed.add(name)
    return out


def _ratios(runs: dict[str, list[Outcome]], names: list[str]) -> None:
    """Print solved counts and each solver's time over the baseline (last compared)."""
    base = names[len(names) - 1 if PYMAPF not in names else len(names) - 2]
    for name in names:
        rows = runs[name]
        solved = sum(r[0] for r in rows)
        line = f"  {name:<14} solved {solved}/{len(rows)}, total {sum(r[2] for r in rows):.1f} s"
        both = [(a[2], b[2]) for a, b in zip(rows, runs[base], strict=True) if a[0] and b[0]]
        if name != base and both:
            total = sum(a for a, _ in both) / sum(b for _, b in both)
            geo = float(np.exp(np.mean([np.log(max(a, 1e-4) / max(b, 1e-4)) for a, b in both])))
            line += (f"; time / {base} on the {len(both)} both solved: total {total:.3f}, "
                     f"geometric mean {geo:.3f}")
        print(line)


def _mismatches(outcomes: dict[tuple[int, str], Outcome], label: str) -> list[str]:
    costs: dict[int, dict[str, float]] = {}
    for (k, name), (ok, cost, _) in outcomes.items():
        if ok and cost is not None:
            costs.setdefault(k, {})[name] = cost
    return [f"{label} K={k}: {c}" for k, c in costs.items() if len(set(c.values())) > 1]


def run_heldout(args: PlannersBenchArgs) -> bool:
    """The compared configurations on the held-out scenario; True if the first solves all."""
    names = [*args.compare, *([PYMAPF] if args.pymapf else [])]
    print(f"\nHeld-out {args.heldout_scen} scenarios, {args.time_limit:g} s limit: seconds "
          "per instance (-- unsolved)")
    print(f"{'map':<24}{'K':>4}" + "".join(f"{n[:13]:>15}" for n in names))
    runs: dict[str, list[Outcome]] = {n: [] for n in names}
    bad: list[str] = []
    for map_name in tqdm(args.heldout_maps, desc="held-out", unit="map", file=sys.stderr):
        out = _compare(args, map_name, args.heldout_scen, args.heldout_agents, ladder=False)
        bad += _mismatches(out, map_name)
        for k in args.heldout_agents:
            cells = [f"{out[(k, n)][2]:.2f}" if out[(k, n)][0] else "--" for n in names]
            print(f"{map_name:<24}{k:>4}" + "".join(f"{c:>15}" for c in cells))
            for n in names:
                runs[n].append(out[(k, n)])
    _ratios(runs, names)
    print(f"cost mismatches between optimal solvers: {len(bad)}")
    for line in bad:
        print(f"  {line}")
    ok = all(r[0] for r in runs[names[0]]) and not bad
    print(f"  target: {names[0]} solves all {len(runs[names[0]])} within "
          f"{args.time_limit:g} s: {'met' if ok else 'MISSED'}")
    return ok


def run_ladder(args: PlannersBenchArgs) -> bool:
    """Growing K on warehouse-10-20-10-2-1; True if the first solver solves all five at 60."""
    names = [*args.compare, *([PYMAPF] if args.pymapf else [])]
    by_k: dict[int, dict[str, list[Outcome]]] = {k: {n: [] for n in names}
                                                 for k in args.ladder_agents}
    bad: list[str] = []
    for scen in tqdm(args.ladder_scens, desc="ladder", unit="scen", file=sys.stderr):
        out = _compare(args, FLEET_MAP, f"random-{scen}", args.ladder_agents, ladder=True)
        bad += _mismatches(out, f"scen {scen}")
        for (k, n), outcome in out.items():
            by_k[k][n].append(outcome)
    print(f"\nCBS ladder on {FLEET_MAP} ({len(args.ladder_scens)} random scenarios, "
          f"{args.time_limit:g} s limit): solved, median / max seconds")
    print(f"{'K':>4}" + "".join(f"{n[:22]:>24}" for n in names))
    for k, runs in by_k.items():
        cells = []
        for n in names:
            rows = runs[n]
            times = [r[2] for r in rows]
            cells.append(f"{sum(r[0] for r in rows)}/{len(rows)} {statistics.median(times):6.2f}"
                         f" / {max(times):6.2f}")
        print(f"{k:>4}" + "".join(f"{c:>24}" for c in cells))
    print(f"  reference: {CBSH2_RTC_REFERENCE}")
    _ratios({n: [o for k in by_k for o in by_k[k][n]] for n in names}, names)
    print(f"cost mismatches between optimal solvers: {len(bad)}")
    ok = not bad
    if 60 in by_k:
        at60 = by_k[60][names[0]]
        met = all(r[0] for r in at60)
        print(f"  target: {names[0]} solves all {len(at60)} at K = 60 within "
              f"{args.time_limit:g} s: {'met' if met else 'MISSED'}")
        ok &= met
    return ok


def run_fleet(args: PlannersBenchArgs) -> bool:
    """Large-fleet solvers on warehouse-10-20-10-2-1; True if the 200-agent target holds."""
    grid = load_grid(args.data / f"{FLEET_MAP}.map")
    rows = []
    total = len(args.fleet_solvers) * len(args.fleet_agents) * len(args.fleet_scens)
    bar = tqdm(total=total, desc="fleet", unit="run", file=sys.stderr)
    for name in args.fleet_solvers:
        for k in args.fleet_agents:
            runs = Runs()
            for scen in args.fleet_scens:
                agents = load_scen(args.data / f"{FLEET_MAP}-random-{scen}.scen")[:k]
                starts = np.array([a.start for a in agents])
                goals = np.array([a.goal for a in agents])
                began = time.perf_counter()
                result = solve(grid, starts, goals, solver=name, time_limit=args.fleet_time_limit,
                               rng=np.random.default_rng(scen))
                took = time.perf_counter() - began
                runs.solved.append(result.status.solved)
                runs.times.append(took)
                if result.suboptimality is not None:
                    runs.ratios.append(result.suboptimality)
                bar.update(1)
            rows.append((name, k, runs))
    bar.close()
    print(f"\nLarge fleet on {FLEET_MAP} ({len(args.fleet_scens)} scenarios, "
          f"{args.fleet_time_limit:g} s limit)")
    print(f"{'solver':<8}{'K':>5}{'success':>9}{'median s':>10}{'max s':>8}"
          f"{'cost/LB med':>13}{'cost/LB max':>13}")
    ok = True
    for name, k, runs in rows:
        rate = sum(runs.solved) / len(runs.solved)
        med = statistics.median(runs.ratios) if runs.ratios else float("nan")
        top = max(runs.ratios) if runs.ratios else float("nan")
        print(f"{name:<8}{k:>5}{rate:>9.0%}{statistics.median(runs.times):>10.2f}"
              f"{max(runs.times):>8.2f}{med:>13.3f}{top:>13.3f}")
        if name == args.fleet_solvers[0] and k == FLEET_TARGET[0]:
            ok = rate == 1.0 and max(runs.times) < FLEET_TARGET[1] and top <= FLEET_TARGET[2]
            print(f"  target {k} vehicles < {FLEET_TARGET[1]:g} s within {FLEET_TARGET[2]}x LB: "
                  f"{'met' if ok else 'MISSED'}")
    return ok


def run_deadline(args: PlannersBenchArgs) -> bool:
    """Short limits with the collector paused and on; True if paused overruns stay in slack."""
    agents = load_scen(args.data / f"{FLEET_MAP}-random-1.scen")[:args.deadline_agents]
    grid = load_grid(args.data / f"{FLEET_MAP}.map")
    instance = Instance(grid, np.array([a.start for a in agents]),
                        [np.array([a.goal]) for a in agents])
    ways = {"paused": lambda f: f, "collector on": lambda f: f.__wrapped__}
    keys = [(name, way) for name in DEADLINE_SOLVERS for way in ways]
    runtimes: dict[tuple[str, str], list[float]] = {key: [] for key in keys}
    nodes: dict[tuple[str, str], list[int]] = {key: [] for key in keys}
    heap: list[list[dict]] = []
    bar = tqdm(total=args.deadline_rounds * len(keys), desc="deadline", unit="run",
               file=sys.stderr)
    for _ in range(args.deadline_rounds):
        heap.append([{"cell": (i, str(i))} for i in range(150_000)])
        for name, way in keys:
            result = ways[way](DEADLINE_SOLVERS[name])(instance, time_limit=args.deadline_limit)
            runtimes[(name, way)].append(result.runtime_s)
            nodes[(name, way)].append(result.nodes_expanded)
            bar.update(1)
    bar.close()
    heap.clear()
    gc.collect()
    print(f"\nDeadlines on {FLEET_MAP}, {len(agents)} agents, "
          f"{args.deadline_limit:g} s limit, {args.deadline_rounds} rounds")
    print(f"{'solver':<8}{'collector':>14}{'max overrun s':>15}{'mean nodes':>12}"
          f"{'nodes paused/on':>17}")
    ok = True
    for name in DEADLINE_SOLVERS:
        base = statistics.mean(nodes[(name, "collector on")])
        for way in ways:
            overrun = max(runtimes[(name, way)]) - args.deadline_limit
            mean_nodes = statistics.mean(nodes[(name, way)])
            ratio = f"{mean_nodes / base:.2f}" if base else "-"
            print(f"{name:<8}{way:>14}{overrun:>15.3f}{mean_nodes:>12.0f}{ratio:>17}")
            if way == "paused":
                ok &= overrun <= DEADLINE_SLACK
    print(f"  target: paused overrun <= {DEADLINE_SLACK:g} s: {'met' if ok else 'MISSED'}")
    return ok


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; 0 when every target was met, 1 otherwise, 2 on bad arguments."""
    args = tyro.cli(PlannersBenchArgs, args=sys.argv[1:] if argv is None else argv,
                    prog="bench.py planners", description=__doc__.split("\n\n")[0])
    empty = [f"--{f.name.replace('_', '-')}" for f in fields(args) if getattr(args, f.name) == ()]
    if empty:
        print(f"bench.py planners: error: {', '.join(empty)} needs at least one value",
              file=sys.stderr)
        return 2
    if not args.data.is_dir():
        print(f"bench.py planners: error: no benchmark data at {args.data}", file=sys.stderr)
        return 2
    ok = True
    if "cbs" in args.sections:
        table, mismatches = run_cbs(args)
        ok &= print_cbs(args, table, mismatches)
    if "heldout" in args.sections:
        ok &= run_heldout(args)
    if "ladder" in args.sections:
        ok &= run_ladder(args)
    if "fleet" in args.sections:
        ok &= run_fleet(args)
    if "deadline" in args.sections:
        ok &= run_deadline(args)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
