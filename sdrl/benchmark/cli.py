"""``python -m sdrl.benchmark``: score a checkpoint, a planner or the random baseline on
held-out instances (see :mod:`sdrl.benchmark` and docs/benchmark.md)."""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, cast

import torch
import tyro

from planners.lifelong import LIFELONG_PLANNERS
from planners.registry import planner_names
from planners.shield import ShieldName
from sdrl.benchmark.lifelong import LifelongMethod, benchmark_lifelong, planner_method
from sdrl.benchmark.lifelong_report import (
    format_lifelong_tables,
    lifelong_files,
    write_lifelong_out,
    write_lifelong_recordings,
)
from sdrl.benchmark.mapf import MapfInstance, benchmark_mapf, format_mapf_table, write_mapf_out
from sdrl.benchmark.methods import Method, PlannerName, benchmark
from sdrl.benchmark.report import format_tables, write_out, write_recordings
from sdrl.benchmark.suites import (
    DEFAULT_SEED,
    LIFELONG_EPISODES,
    LIFELONG_HORIZON,
    LIFELONG_SUITES,
    InstanceGroup,
    LifelongGroup,
    LifelongSuiteName,
    SuiteName,
    layout_group,
    lifelong_file_group,
    lifelong_groups,
    observation_options,
    suite_groups,
    with_lifelong_options,
    with_options,
)
from sdrl.common.commands import check_output_dir, run_cli
from sdrl.deploy.policy import Policy
from sdrl.errors import TrainConfigError
from sdrl.experts.spec import lattice_planners
from sdrl.training.checkpoint import load_checkpoint
from sdrl.training.config import MAX_EPISODES, check_seed
from warehouse.config import Assignment

PROG = "python -m sdrl.benchmark"
BenchmarkTask = Literal["collect", "lifelong", "mapf"]
"""What the benchmark scores: the cargo tasks (its suites and tour planners), lifelong
tasks (:mod:`sdrl.benchmark.lifelong`) or one-shot MAPF instances (:mod:`.mapf`)."""
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")


def planner_choices() -> Any:
    """``--planner``'s choices: the lattice tour planners registered when flags are parsed,
    and the lifelong planners (``--task lifelong``)."""
    tours = lattice_planners()
    others = [n for n in (*LIFELONG_PLANNERS, *planner_names("fleet")) if n not in tours]
    return Literal[(*tours, *dict.fromkeys(others))] | None


def reference_choices() -> Any:
    """``--reference-planner``'s choices (the same planners, never None)."""
    return Literal[lattice_planners()]


@dataclass(frozen=True)
class BenchmarkArgs:
    """Score a checkpoint, a planner or a random policy on instances it was not trained on.

    Give one method (--checkpoint, --planner or --policy random) and one set of instances
    (--suite, or --layout / --map with --vehicles, --cargo, --episodes, --seed). With --task
    lifelong the instances are never-ending pickup-and-drop tasks over --horizon steps,
    scored by throughput (docs/lifelong.md).
    """

    task: BenchmarkTask = "collect"
    """collect (collect the cargo on the floor, scored by success and cost), lifelong
    (a never-ending stream of pickup-and-drop tasks for --horizon steps, scored by
    throughput; default suite lifelong; docs/lifelong.md) or mapf (the first --vehicles
    agents of a MovingAI --scen on its --map, one goal each, scored by CSR, ISR and sum of
    costs; any fleet planner of planners.registry, e.g. cbs or lacam)."""

    checkpoint: Path | None = None
    """A checkpoint of ``python -m sdrl.train`` (RUN/checkpoints/best.pt); it runs with its
    own observation options on the suite's layouts and fleets."""
    planner: Annotated[PlannerName | None, tyro.conf.arg(constructor_factory=planner_choices)] = (
        None)
    """A tour planner of planners.registry (docs/planners.md), e.g. pp (prioritized SIPP),
    lacam, auto (CBS up to 32 vehicles, then prioritized, then LaCAM); with --task lifelong a
    lifelong planner of planners.lifelong: rhcr (windowed prioritized planning, --window,
    --period) or pibt."""
    policy: Literal["random", "shortest"] | None = None
    """A baseline policy: random (uniform over the five actions) or shortest (each vehicle
    proposes a move along a shortest path to its target; under --shield pibt this is PIBT
    itself, a planner)."""
    suite: SuiteName | LifelongSuiteName | None = None
    """Built-in instances (default procedural-32, or lifelong with --task lifelong, unless
    --layout or --map is given): small, procedural-32, procedural-64, movingai, fleet,
    scale-64, scale-128, scale-movingai, paper; lifelong (--task lifelong only)."""
    layout: Path | None = None
    """A layout file (YAML/JSON) instead of a suite."""
    scen: Path | None = None
    """--task mapf: the MovingAI .scen file of the instance (with --map and --vehicles)."""
    map: Path | None = None
    """A MovingAI .map file instead of a suite (needs --vehicles and --cargo; with --task
    lifelong, --vehicles, and pickups beside the racks, drops in the side columns)."""
    vehicles: int | None = None
    """With --layout / --map: vehicles per instance, drawn from the start zone."""
    cargo: int | None = None
    """With --layout / --map: cargoes per instance, drawn from the cargo zone."""
    tasks: int | None = None
    """--task lifelong with --layout / --map: tasks open at every step (default
    --vehicles)."""
    task_rate: float | None = None
    """--task lifelong: new tasks arrive at this mean rate (tasks per step, Poisson) and
    wait for a free slot of the --tasks (default: each delivery is replaced at once); the
    suite is named SUITE-rateR."""
    max_steps: int | None = None
    """With --layout / --map: the step limit (default 4 x (rows + cols))."""
    horizon: int | None = None
    """--task lifelong: steps per episode (default 500); --task mapf: the step limit
    (default 4 x (rows + cols))."""
    episodes: int | None = None
    """Instances per group (default: the suite's; 10 for --layout / --map, 5 for --task
    lifelong)."""
    seed: int = DEFAULT_SEED
    """First env seed of every group: instance i is the env reset with seed + i."""
    data: Path | None = None
    """MovingAI folder of the movingai suite (default $MAPF_BENCHMARK_DIR, else
    shared/data/mapf-benchmark beside the repository)."""
    reference: bool = True
    """Also plan every instance with --reference-planner for the cost ratio."""
    reference_planner: Annotated[PlannerName, tyro.conf.arg(
        constructor_factory=reference_choices)] = "pp"
    """The planner whose sum of costs divides the method's (cost_ratio)."""
    time_limit: float | None = None
    """Planning seconds: per instance for a tour planner (default 10), per replan for
    --planner rhcr (default 1)."""
    window: int | None = None
    """--planner rhcr: steps within which conflicts are resolved (default 10)."""
    period: int | None = None
    """--planner rhcr: steps executed between replans (default 5)."""
    greedy: bool = False
    """A checkpoint's most likely action instead of sampling (seeded by --seed)."""
    assignment: Assignment | None = None
    """A policy's cargo assignment (the target its observation points at): nearest,
    greedy or tours (the tour planner's assignment, planned per episode); default the
    checkpoint's own (nearest unless it was trained otherwise). The method is named
    LABEL+ASSIGNMENT when it differs."""
    shield: ShieldName = "none"
    """The collision shield over a policy's actions (a checkpoint's or the random one's):
    none (the policy's own actions), naive (a move that would collide waits) or pibt
    (CS-PIBT with the swap operation and the planner fallback; docs/hybrid.md). The method
    is named LABEL+SHIELD."""
    name: str | None = None
    """The method's label (default: the planner, random, or the checkpoint's run label)."""
    json: bool = False
    """Print exactly one JSON object to stdout (no progress bar, no table)."""
    out: Path | None = None
    """Write results/<method>.json, the tables, plots and recordings here; results of
    earlier invocations of the same suite are kept and drawn too."""
    record: int = 1
    """With --out: instances per group recorded to DIR/rrd (0: none); lifelong recordings
    hold the vehicles, the throughput curve and the congestion heat maps."""
    torch_threads: int = 1
    """Torch intra-op threads."""


def method_of(args: BenchmarkArgs) -> Method:
    """The method the flags name.

    Raises:
        TrainConfigError: none or several methods, a bad --name.
        CheckpointError: the checkpoint is missing or unreadable.
    """
    given = [flag for flag, value in (("--checkpoint", args.checkpoint),
                                      ("--planner", args.planner), ("--policy", args.policy))
             if value is not None]
    if len(given) != 1:
        planners = lattice_planners() if args.task == "collect" else tuple(LIFELONG_PLANNERS)
        raise TrainConfigError("give one method: --checkpoint CKPT, --planner "
                               f"{'|'.join(planners)} or --policy random|shortest" +
                               (f" (got {' and '.join(given)})" if given else ""))
    if args.name is not None and not _NAME.match(args.name):
        raise TrainConfigError(f"--name {args.name!r}: use letters, digits and _ . + - only")
    if args.assignment is not None and args.planner is not None:
        raise TrainConfigError("--assignment sets a policy's targets; a planner assigns its "
                               "own tours")
    if args.shield != "none" and args.planner is not None:
        raise TrainConfigError(f"--shield {args.shield} shields a policy (--checkpoint or "
                               "--policy random), not a planner's plan")
    if args.planner is not None:
        return Method(args.name or args.planner, planner=args.planner)
    suffix = "" if args.shield == "none" else f"+{args.shield}"
    if args.assignment not in (None, "nearest"):
        suffix += f"+{args.assignment}"
    if args.checkpoint is None:
        return Method(args.name or f"{args.policy}{suffix}", shield=args.shield,
                      baseline=args.policy or "random")
    checkpoint = load_checkpoint(args.checkpoint)
    config = checkpoint.config
    policy = Policy(actor=checkpoint.actor(), env=config.env)
    info = {"checkpoint": str(args.checkpoint), "global_step": checkpoint.global_step,
            "trained_env": config.env.to_dict(), "greedy": args.greedy, "shield": args.shield}
    return Method(args.name or config.label + suffix, policy=policy, greedy=args.greedy,
                  shield=args.shield, info=info)


LIFELONG_FLAGS = (("--horizon", "horizon"), ("--tasks", "tasks"), ("--window", "window"),
                  ("--period", "period"), ("--task-rate", "task_rate"))
"""Flags of --task lifelong only."""
COLLECT_FLAGS = (("--cargo", "cargo"), ("--max-steps", "max_steps"),
                 ("--assignment", "assignment"))
"""Flags of --task collect only (lifelong tasks are assigned by the world)."""
TOUR_TIME_LIMIT = 10.0
"""A tour planner's default planning seconds per instance."""


def check_flags(args: BenchmarkArgs) -> None:
    """Refuse what no task accepts, and flags or choices of the other task.

    Raises:
        TrainConfigError: naming the flag and the fix.
    """
    if args.episodes is not None and not 1 <= args.episodes <= MAX_EPISODES:
        raise TrainConfigError(f"--episodes must be in 1..{MAX_EPISODES:,} (a group's episodes "
                               f"run as one vector env), got {args.episodes:,}")
    check_seed(args.seed, "--seed")
    if args.time_limit is not None and not 0 < args.time_limit <= 1e6:
        raise TrainConfigError(f"--time-limit must be in (0, 1e6] seconds, got {args.time_limit}")
    if args.record < 0:
        raise TrainConfigError(f"--record must be >= 0, got {args.record}")
    if args.task == "mapf":
        check_mapf_flags(args)
        return
    if args.scen is not None:
        raise TrainConfigError("--scen goes with --task mapf")
    if args.task == "lifelong":
        other = [flag for flag, key in COLLECT_FLAGS if getattr(args, key) is not None]
        if other:
            raise TrainConfigError(f"{' and '.join(other)} go with --task collect; lifelong "
                                   "tasks are assigned by the world (use --tasks and --horizon)")
        return
    other = [flag for flag, key in LIFELONG_FLAGS if getattr(args, key) is not None]
    if other:
        raise TrainConfigError(f"{' and '.join(other)} go with --task lifelong")
    if args.planner is not None and args.planner not in lattice_planners():
        raise TrainConfigError(f"--planner {args.planner} is a lifelong planner: add --task "
                               f"lifelong, or choose a tour planner "
                               f"({'|'.join(lattice_planners())})")
    if args.suite in LIFELONG_SUITES:
        raise TrainConfigError(f"--suite {args.suite} is a suite of --task lifelong; add "
                               "--task lifelong")


MAPF_REFUSED = (("--suite", "suite"), ("--layout", "layout"), ("--cargo", "cargo"),
                ("--tasks", "tasks"), ("--max-steps", "max_steps"), ("--window", "window"),
                ("--period", "period"), ("--assignment", "assignment"),
                ("--task-rate", "task_rate"))
"""Flags --task mapf does not take (its instance is --map, --scen and --vehicles)."""


def check_mapf_flags(args: BenchmarkArgs) -> None:
    """Refuse what --task mapf does not take, and ask for its instance.

    Raises:
        TrainConfigError: naming the flag.
    """
    other = [flag for flag, key in MAPF_REFUSED if getattr(args, key) is not None]
    if other:
        raise TrainConfigError(f"{' and '.join(other)} do not go with --task mapf (its "
                               "instance is --map M.map --scen S.scen --vehicles K)")
    if args.map is None or args.scen is None or args.vehicles is None:
        raise TrainConfigError("--task mapf needs --map M.map --scen S.scen --vehicles K")
    if args.vehicles < 1:
        raise TrainConfigError(f"--vehicles must be >= 1, got {args.vehicles}")
    if args.horizon is not None and args.horizon < 1:
        raise TrainConfigError(f"--horizon must be >= 1 step, got {args.horizon}")
    if args.planner is not None and args.planner not in planner_names("fleet"):
        raise TrainConfigError(f"--planner {args.planner} does not solve MAPF instances; "
                               f"choose one of {'|'.join(planner_names('fleet'))}")


def run_mapf(args: BenchmarkArgs) -> int:
    """--task mapf: score the method on the instance, print the table or the JSON, and save
    ``--out DIR/results/<method>-<instance>.json`` beside ``DIR/mapf-<instance>.md``."""
    check_flags(args)
    assert args.map is not None and args.scen is not None and args.vehicles is not None
    method = method_of(args)
    instance = MapfInstance(args.map, args.scen, args.vehicles)
    time_limit = args.time_limit if args.time_limit is not None else TOUR_TIME_LIMIT
    result = benchmark_mapf(method, instance, episodes=args.episodes or 1, seed=args.seed,
                            time_limit=time_limit, horizon=args.horizon)
    table = format_mapf_table(result)
    if args.out is not None:
        write_mapf_out(args.out, result)
    print(json.dumps(result) if args.json else table)
    return 0


def instance_files(args: BenchmarkArgs) -> list[tuple[str, Path]]:
    """The --layout or --map given (at most one, and not with --suite).

    Raises:
        TrainConfigError: several of them, or a --map that is not a .map file.
    """
    files = [(flag, path) for flag, path in (("--layout", args.layout), ("--map", args.map))
             if path is not None]
    if len(files) > 1 or (files and args.suite is not None):
        raise TrainConfigError("give --suite, --layout or --map, only one of them")
    if files and files[0][0] == "--map" and files[0][1].suffix != ".map":
        raise TrainConfigError(f"--map {files[0][1]}: not a MovingAI .map file; use --layout")
    return files


def groups_of(args: BenchmarkArgs) -> tuple[str, list[InstanceGroup]]:
    """The suite's name and its groups, or the one group of --layout / --map.

    Raises:
        TrainConfigError: conflicting or missing flags, bad counts.
    """
    check_flags(args)
    files = instance_files(args)
    if not files:
        if (args.vehicles, args.cargo, args.max_steps) != (None, None, None):
            raise TrainConfigError("--vehicles, --cargo and --max-steps go with --layout or "
                                   "--map; a suite fixes its own")
        suite = cast(SuiteName, args.suite or "procedural-32")  # check_flags refused lifelong
        return suite, suite_groups(suite, args.episodes, args.seed, args.data)
    flag, path = files[0]
    for name, value in (("--vehicles", args.vehicles), ("--cargo", args.cargo),
                        ("--max-steps", args.max_steps)):
        if value is not None and value < 1:
            raise TrainConfigError(f"{name} must be >= 1, got {value}")
    group = layout_group(path, args.vehicles, args.cargo, args.episodes or 10, args.seed,
                         args.max_steps)
    return path.stem, [group]


def lifelong_method_of(args: BenchmarkArgs) -> LifelongMethod:
    """The method of --task lifelong: a lifelong planner with its options, or a policy.

    Raises:
        TrainConfigError: none or several methods, options of another method.
        CheckpointError: the checkpoint is missing or unreadable.
    """
    planner_only = [flag for flag, value in (("--window", args.window),
                                             ("--period", args.period),
                                             ("--time-limit", args.time_limit))
                    if value is not None]
    if args.planner is None or args.checkpoint is not None or args.policy is not None:
        if planner_only:
            raise TrainConfigError(f"{' and '.join(planner_only)} go with --planner "
                                   f"{'|'.join(LIFELONG_PLANNERS)}")
        policy = method_of(args)
        return LifelongMethod(policy.name, policy=policy)
    if args.name is not None and not _NAME.match(args.name):
        raise TrainConfigError(f"--name {args.name!r}: use letters, digits and _ . + - only")
    if args.shield != "none":
        raise TrainConfigError(f"--shield {args.shield} shields a policy (--checkpoint or "
                               "--policy random), not a planner's plan")
    return planner_method(args.planner, {"window": args.window, "period": args.period,
                                         "time_limit": args.time_limit}, args.name)


def lifelong_groups_of(args: BenchmarkArgs) -> tuple[str, list[LifelongGroup]]:
    """The lifelong suite's name and groups, or ``lifelong-<stem>`` and the one group of
    --layout / --map.

    Raises:
        TrainConfigError: conflicting or missing flags, bad counts.
    """
    check_flags(args)
    horizon = LIFELONG_HORIZON if args.horizon is None else args.horizon
    if horizon < 1:
        raise TrainConfigError(f"--horizon must be >= 1 step, got {horizon}")
    files = instance_files(args)
    if not files:
        if (args.vehicles, args.tasks) != (None, None):
            raise TrainConfigError("--vehicles and --tasks go with --layout or --map; a suite "
                                   "fixes its own")
        suite = args.suite or "lifelong"
        if suite not in LIFELONG_SUITES:
            raise TrainConfigError(f"--suite {suite} is a collect suite; --task lifelong runs "
                                   f"{'|'.join(LIFELONG_SUITES)} or a --layout / --map")
        return suite, lifelong_groups(suite, args.episodes, args.seed, args.data, horizon)
    flag, path = files[0]
    if args.vehicles is None:
        raise TrainConfigError(f"--task lifelong on {flag} {path} needs --vehicles K (and "
                               "--tasks C, default K)")
    for name, value in (("--vehicles", args.vehicles), ("--tasks", args.tasks)):
        if value is not None and value < 1:
            raise TrainConfigError(f"{name} must be >= 1, got {value}")
    group = lifelong_file_group(path, flag == "--map", args.vehicles, args.tasks, horizon,
                                args.episodes or LIFELONG_EPISODES, args.seed)
    return f"lifelong-{path.stem}", [group]


def run_lifelong(args: BenchmarkArgs) -> int:
    """--task lifelong: benchmark, then print the JSON or the table, and write ``--out``."""
    method = lifelong_method_of(args)
    suite, groups = lifelong_groups_of(args)
    if args.task_rate is not None:
        if not 0 < args.task_rate <= 1e6:
            raise TrainConfigError(f"--task-rate must be in (0, 1e6] tasks per step, got "
                                   f"{args.task_rate}")
        suite = f"{suite}-rate{args.task_rate:g}"
        groups = [with_lifelong_options(g, {"task_rate": args.task_rate}) for g in groups]
    policy = method.policy.policy if method.policy is not None else None
    if policy is not None:
        options = observation_options(policy.env)
        options.pop("assignment", None)  # the world assigns lifelong tasks
        groups = [with_lifelong_options(g, options) for g in groups]
    record = args.record if args.out is not None else 0
    result, traces = benchmark_lifelong(method, groups, suite=suite, record=record,
                                        show_progress=not args.json)
    results = [result]
    if args.out is not None:
        results = write_lifelong_out(args.out, result)
        write_lifelong_recordings(args.out, method.name, traces)
    if args.json:
        print(json.dumps(result))
    else:
        print(format_lifelong_tables(results))
        if args.out is not None:
            print(f"\nwrote {', '.join(lifelong_files(args.out, method.name, bool(traces)))}")
    return 0


def run(args: BenchmarkArgs) -> int:
    """The command: benchmark, then print the JSON or the table, and write ``--out``."""
    if args.out is not None:  # before any instance is played
        check_output_dir(args.out, "--out")
    torch.set_num_threads(args.torch_threads)
    if args.task == "lifelong":
        return run_lifelong(args)
    if args.task == "mapf":
        return run_mapf(args)
    method = method_of(args)
    suite, groups = groups_of(args)
    time_limit = args.time_limit if args.time_limit is not None else TOUR_TIME_LIMIT
    options = observation_options(method.policy.env) if method.policy is not None else {}
    if args.assignment is not None:
        options["assignment"] = args.assignment
    groups = [with_options(g, options) for g in groups] if options else groups
    reference = args.reference_planner if args.reference else None
    record = args.record if args.out is not None else 0
    result, actions = benchmark(method, groups, suite=suite, reference=reference,
                                time_limit=time_limit, record=record,
                                show_progress=not args.json)
    results = [result]
    if args.out is not None:
        results = write_out(args.out, result)
        if record:
            write_recordings(args.out, method, groups, actions, reference, time_limit, record)
    if args.json:
        print(json.dumps(result))
    else:
        print(format_tables(results))
        if args.out is not None:
            print(f"\nwrote {args.out}/table.md, table.csv, instances.csv, "
                  f"success_vs_fleet.png, cost_ratio_vs_fleet.png, makespan_ratio_vs_fleet.png, "
                  f"time_per_step_ms_vs_fleet.png, results/{method.name}.json"
                  + (", rrd/" if record else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Parse the flags and run; 2 with a one-line message on bad input."""
    return run_cli(BenchmarkArgs, sys.argv[1:] if argv is None else argv, PROG, run)
