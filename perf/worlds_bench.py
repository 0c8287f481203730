"""Generated worlds on one engine: agent-steps/s of Procedural-v0 against one fixed layout
(and with the observation's planner guidance), and memory per env.

For each fleet (K vehicles, C cargoes, layout sides) and batch size B it times random-action
rollouts (observations included, autoresets with new layouts included) of
``warehouse/Procedural-v0``, and as the baseline in the same run the same engine on one fixed
generated layout of the fleet's largest size, with the same K and C drawn per episode and the
same step-limit rule; and the reference grid world (:mod:`perf.reference`) at the same B and K,
to which the rate target is a ratio. The four take turns in short slices, so that a change of
the machine's load falls on all of them. It also reports one reset with a new layout, and
the engine's memory per env (every per-env array, distance fields included) on the MovingAI
map ``warehouse-10-20-10-2-1`` and on 256 x 256 generated layouts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

from perf.reference import GridWorld, interleaved_rates, ratio_line
from warehouse.core import WarehouseCore
from warehouse.generate import RackParams, generate_world
from warehouse.vector import WarehouseVectorEnv

MAPS = Path(__file__).resolve().parents[2] / "shared" / "data" / "mapf-benchmark"
TARGET_VS_REFERENCE = 0.65
"""Procedural-v0's agent-steps/s at B = 256 x 8 vehicles over the reference grid world's at the
same B and K (was 500,000 agent-steps/s on one core of the machine of the earlier figures)."""
TARGET_VS_FIXED = 0.6
"""Procedural-v0's rate over the fixed layout's at B = 256 x 8 vehicles."""
FLEETS = {8: (24, 16, 32, 2), 32: (64, 32, 48, 2), 128: (256, 64, 72, 3)}
"""Vehicles K: (cargo C, smallest side, largest side, loading-area depth) of the worlds."""
STEPS_PER_CELL = 4.0
"""The procedural step-limit rule (``WorldParams.steps_per_cell``), kept for the baseline."""


@dataclass(frozen=True)
class WorldsBenchArgs:
    """Flags of ``bench.py worlds``."""

    fleets: tuple[int, ...] = (8, 32, 128)
    """Vehicles per env (each with its cargo count and layout sizes, ``FLEETS``)."""
    batches: tuple[int, ...] = (64, 256)
    """Batch sizes B."""
    seconds: float = 3.0
    """Time per rate measured (long enough for many resets; the four of a row interleaved)."""
    memory: bool = True
    """Also report memory per env on the large maps."""


def procedural(k: int, b: int, guidance: bool = False) -> WarehouseVectorEnv:
    """Procedural-v0 with fleet ``k`` at batch ``b`` (with the observation's guidance)."""
    cargo, low, high, depth = FLEETS[k]
    return WarehouseVectorEnv(num_envs=b, scenario="procedural", n_vehicles=k, n_cargo=cargo,
                              min_size=low, max_size=high, steps_per_cell=STEPS_PER_CELL,
                              generator=(("station_depth", depth),), guidance=guidance)


def fixed(k: int, b: int) -> WarehouseVectorEnv:
    """The baseline: one generated layout of the fleet's largest size for every episode."""
    cargo, _, high, depth = FLEETS[k]
    world = generate_world(1, RackParams(width=high, height=high, station_depth=depth))
    return WarehouseVectorEnv(num_envs=b, scenario=None, layout=world.layout, n_vehicles=k,
                              n_cargo=cargo, randomize=True,
                              max_steps=round(STEPS_PER_CELL * 2 * high))


def rollout(envs: WarehouseVectorEnv, ended: list[int]) -> Callable[[], None]:
    """A step of random actions in ``envs`` (reset, three steps taken), adding the episodes
    that end to ``ended[0]``."""
    actions = np.random.default_rng(0).integers(0, 5, size=(32, envs.num_envs, envs.n_vehicles))
    envs.reset(seed=0)
    steps = iter(range(1 << 62))

    def step() -> None:
        *_, info = envs.step(actions[next(steps) % 32])
        ended[0] += int(np.count_nonzero(info.get("_metrics", ())))

    for _ in range(3):
        step()
    ended[0] = 0
    return step


def reset_ms(envs: WarehouseVectorEnv, resets: int = 20) -> float:
    """Milliseconds of one env's reset (a new layout, its draws and distance fields)."""
    envs.reset(seed=0)
    start = time.perf_counter()
    for _ in range(resets):
        envs.core.reset(np.zeros(1, dtype=np.int64))
    return (time.perf_counter() - start) / resets * 1e3


def memory_per_env(core: WarehouseCore) -> float:
    """MB of the engine's per-env arrays (the distance fields included), per env."""
    total = 0
    for value in vars(core).values():
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == core.num_envs:
            total += value.nbytes
    if core.per_env_fields:
        total += core.table.nbytes
    return total / core.num_envs / 1e6


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(WorldsBenchArgs, args=argv, prog="bench.py worlds")
    print(f"\n{'K x C':<10}{'sides':>8}{'B':>6}{'procedural':>13}{'fixed':>12}{'ratio':>8}"
          f"{'guided':>12}{'episodes':>10}{'reset ms':>10}{'reference':>12}{'vs ref':>8}")
    verdict = None
    for k in args.fleets:
        cargo, low, high, _ = FLEETS[k]
        for b in args.batches:
            ended = [0]
            world = GridWorld(b, k, side=high)
            ours, base, guided, reference = interleaved_rates(
                [rollout(procedural(k, b), ended), rollout(fixed(k, b), [0]),
                 rollout(procedural(k, b, guidance=True), [0]), world.step],
                [b * k, b * k, b * k, world.agent_steps], 4 * args.seconds)
            reset = reset_ms(procedural(k, 1))
            print(f"{f'{k} x {cargo}':<10}{f'{low}-{high}':>8}{b:>6}{ours:>13,.0f}{base:>12,.0f}"
                  f"{ours / base:>7.2f}x{guided:>12,.0f}{ended[0]:>10}{reset:>10.1f}"
                  f"{reference:>12,.0f}{ours / reference:>7.2f}x")
            if (k, b) == (8, 256):
                print(ratio_line(f"numpy grid world, B = {b} x {k}, {high} x {high}", reference,
                                 "agent-steps/s"))
                verdict = (ours >= TARGET_VS_REFERENCE * reference
                           and ours >= TARGET_VS_FIXED * base)
    if verdict is not None:
        print(f"target at B = 256 x 8: >= {TARGET_VS_REFERENCE:.2f}x the reference and >= "
              f"{TARGET_VS_FIXED:.2f}x the fixed layout's rate: {'met' if verdict else 'NOT met'}")
    if args.memory:
        print(f"\n{'world':<44}{'K x C':>10}{'MB / env':>10}")
        worlds = [
            ("warehouse-10-20-10-2-1.map (161 x 63)",
             WarehouseVectorEnv(num_envs=4, scenario=None, randomize=True, n_vehicles=32,
                                n_cargo=64, layout=MAPS / "warehouse-10-20-10-2-1.map")),
            ("procedural 256 x 256 racks",
             WarehouseVectorEnv(num_envs=2, scenario="procedural", min_size=256,
                                max_size=256)),
            ("procedural 16-32 racks (the default)",
             WarehouseVectorEnv(num_envs=8, scenario="procedural")),
        ]
        for name, envs in worlds:
            envs.reset(seed=0)
            core = envs.core
            print(f"{name:<44}{f'{core.n_vehicles} x {core.n_cargo}':>10}"
                  f"{memory_per_env(core):>10.2f}")
    return 0
