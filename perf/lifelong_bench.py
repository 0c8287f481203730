"""Lifelong tasks: env agent-steps/s against the cargo-collection engine, and large fleets.

Part 1 times random-action rollouts (observations and autoresets included) of
``warehouse/Lifelong-v0`` and, as the baseline in the same run, ``warehouse/Procedural-v0``
at the same batch B, vehicles K, cargo/tasks C and layout sizes; the target is a ratio of
at least ``TARGET_RATIO``. Part 2 runs one lifelong env of K vehicles on a generated
``side x side`` rack warehouse (vehicles start on any free cell, pickups at the rack faces,
deliveries at the stations) and times, per step, the env step and the PIBT shield driving
every vehicle by its shortest-path ranking (what a shielded policy adds besides its forward
pass), beside the env step of the cargo engine on the same layout and fleet.

Both parts time the reference grid world of :mod:`perf.reference` in the same run: part 1 at
the same B and K, in turns with the two engines; part 2 one world of K agents on a
``side x side`` grid, whose step time the fleet target is a multiple of.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import tyro
from tqdm import tqdm

from perf.reference import GridWorld, interleaved_rates, ratio_line
from planners.shield import PIBTShield
from planners.shield.fallback import planner_preferences
from planners.shield.frame import Frame, GoalDistances
from warehouse.generate import RackParams, generate_world
from warehouse.geometry import FREE
from warehouse.goals import EngineGoals
from warehouse.vector import WarehouseVectorEnv

TARGET_RATIO = 0.5
"""Lifelong agent-steps/s must be at least this times the cargo engine's at the same B, K."""
TARGET_VS_REFERENCE = 26.0
"""Env step plus shield for a fleet of ``TARGET_FLEET`` vehicles, in reference grid-world
steps of as many agents on the same side. It was 50 ms, 1.5x the 33 ms measured then; the
fleet took 17.6 reference steps when the reference came in: 1.5 x 17.6."""
TARGET_FLEET = 1000


@dataclass(frozen=True)
class LifelongBenchArgs:
    """Flags of ``bench.py lifelong``."""

    batches: tuple[int, ...] = (64, 256)
    """Batch sizes B of part 1."""
    vehicles: int = 8
    """Vehicles K per env in part 1."""
    tasks: int = 8
    """Open tasks (lifelong) and cargo (collect) C per env in part 1."""
    seconds: float = 2.0
    """Time per measurement of part 1."""
    fleets: tuple[int, ...] = (256, 1000)
    """Vehicles of part 2 (one env each)."""
    side: int = 128
    """Side of part 2's generated warehouse, cells."""
    steps: int = 30
    """Steps timed per fleet in part 2."""


def _stepper(envs: WarehouseVectorEnv, agents: int) -> Callable[[], object]:
    """A step of random actions in ``envs``, reset and three steps taken."""
    envs.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 5, size=(32, envs.num_envs, agents))
    steps = iter(range(1 << 62))
    for _ in range(3):
        envs.step(actions[next(steps) % 32])
    return lambda: envs.step(actions[next(steps) % 32])


def engine_rates(args: LifelongBenchArgs) -> list[tuple[int, float, float, float]]:
    """``(B, lifelong rate, collect rate, reference rate)`` per batch size."""
    rows = []
    options: dict[str, Any] = {"n_vehicles": args.vehicles, "n_cargo": args.tasks, "min_size": 16,
               "max_size": 32}
    k = args.vehicles
    for batch in tqdm(args.batches, desc="engine rates", unit="B"):
        world = GridWorld(batch, k, 32)
        lifelong, collect, reference = interleaved_rates(
            [_stepper(WarehouseVectorEnv(batch, scenario="lifelong", **options), k),
             _stepper(WarehouseVectorEnv(batch, scenario="procedural", **options), k),
             world.step], [batch * k, batch * k, world.agent_steps], 3 * args.seconds)
        rows.append((batch, lifelong, collect, reference))
    return rows


def fleet_times(args: LifelongBenchArgs) -> list[tuple[int, float, float, float, float]]:
    """``(K, lifelong step ms, shield ms, collect step ms, reference step ms)`` per fleet."""
    world = generate_world(7, RackParams(width=args.side, height=args.side))
    layout = replace(world.layout, start_zone=None, drop_zone=world.layout.start_zone)
    rows = []
    for k in tqdm(args.fleets, desc="fleets", unit="fleet"):
        options = {"layout": layout, "randomize": True, "n_vehicles": k, "n_cargo": k,
                   "max_steps": 10_000, "guidance": True}
        env = WarehouseVectorEnv(1, task="lifelong", **options)
        env.reset(seed=0)
        core = env.core
        frame = Frame.from_padded(core.static_of(0) == FREE, core.padded_cols)
        shield, goals = PIBTShield(), EngineGoals(core)
        step_s = shield_s = 0.0
        for _ in range(args.steps):
            began = time.perf_counter()
            view = goals.view()
            distances = GoalDistances(view.table(0), view.rows[0], core.cells_per_env)
            moves = core.cell[0][:, None] + frame.moves
            prefs = planner_preferences(distances.at(moves))
            actions = shield(frame, core.cell[0], prefs, distances,
                             np.zeros(k, dtype=np.float64))
            shield_s += time.perf_counter() - began
            began = time.perf_counter()
            env.step(actions[None])
            step_s += time.perf_counter() - began
        collect = WarehouseVectorEnv(1, **{**options, "max_steps": 10_000})
        collect.reset(seed=0)
        actions = np.zeros((1, k), dtype=np.int64)
        began = time.perf_counter()
        for _ in range(args.steps):
            collect.step(actions)
        collect_s = time.perf_counter() - began
        reference_world = GridWorld(1, k, args.side)
        reference = interleaved_rates([reference_world.step], [1.0], 0.5, slices=1)[0]
        rows.append((k, 1e3 * step_s / args.steps, 1e3 * shield_s / args.steps,
                     1e3 * collect_s / args.steps, 1e3 / reference))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its tables; returns 0."""
    args = tyro.cli(LifelongBenchArgs, args=argv, prog="bench.py lifelong",
                    description=__doc__.split("\n\n")[0])
    rates = engine_rates(args)
    print(f"\nK={args.vehicles} C={args.tasks}, generated 16-32 cell worlds, random actions")
    print(f"{'B':>6}{'lifelong steps/s':>18}{'collect steps/s':>18}{'ratio':>8}"
          f"{'reference':>12}{'vs ref':>8}")
    for batch, lifelong, collect, reference in rates:
        verdict = "met" if lifelong >= TARGET_RATIO * collect else "NOT met"
        print(f"{batch:>6}{lifelong:>18,.0f}{collect:>18,.0f}{lifelong / collect:>7.2f}x"
              f"{reference:>12,.0f}{lifelong / reference:>7.2f}x  "
              f"(target >= {TARGET_RATIO}x: {verdict})")
        print(ratio_line(f"numpy grid world, B = {batch} x {args.vehicles}", reference,
                         "agent-steps/s"))
    fleets = fleet_times(args)
    print(f"\n{args.side} x {args.side} generated warehouse, one env, C = K, {args.steps} steps")
    print(f"{'K':>6}{'env step ms':>13}{'PIBT ms':>10}{'total ms':>10}{'collect step ms':>17}"
          f"{'ratio':>8}{'reference ms':>14}{'total / ref':>13}")
    for k, step_ms, shield_ms, collect_ms, reference_ms in fleets:
        print(f"{k:>6}{step_ms:>13.2f}{shield_ms:>10.2f}{step_ms + shield_ms:>10.2f}"
              f"{collect_ms:>17.2f}{step_ms / collect_ms:>7.2f}x{reference_ms:>14.2f}"
              f"{(step_ms + shield_ms) / reference_ms:>12.2f}x")
        print(ratio_line(f"numpy grid world, {k} agents on {args.side} x {args.side}",
                         reference_ms, "ms per step"))
    target = [row for row in fleets if row[0] == TARGET_FLEET]
    if target:
        total = (target[0][1] + target[0][2]) / target[0][4]
        verdict = "met" if total <= TARGET_VS_REFERENCE else "NOT met"
        print(f"\ntarget <= {TARGET_VS_REFERENCE:.1f} reference steps per step at {TARGET_FLEET} "
              f"vehicles (env + shield, without a policy's forward pass): {total:.2f}, {verdict}")
    return 0
