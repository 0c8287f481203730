"""Shield decision time: ms per env step of the PIBT and naive shields against the engine's
own step, at fleet sizes from 32 to 512 vehicles.

On the MovingAI warehouse map (and generated racks where the fleet fits), random proposals
drive one env through the shield for a fixed number of steps. Printed per fleet size: the
engine's ``step`` time (the baseline, measured in the same run), the naive and PIBT shields'
time per step, and each as a ratio of the engine step; PIBT's swap operations and the
fallback's planner-driven share are printed beside it; and the step time of the reference
grid world of :mod:`perf.reference` with as many agents on a grid of about the map's cells
(``REFERENCE_SIDE`` squared), timed in the same run, with PIBT's time over it.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
import tyro
from tqdm import tqdm

from perf.reference import GridWorld, interleaved_rates, ratio_line
from sdrl.benchmark.suites import layout_group, movingai_map
from sdrl.common.shielding import Shielder
from warehouse.vector import WarehouseVectorEnv

REFERENCE_SIDE = 101
"""Side of the reference grid world: about the 10,143 cells of warehouse-10-20-10-2-1."""


@dataclass(frozen=True)
class ShieldBenchArgs:
    """Flags of ``bench.py shield``."""

    fleets: tuple[int, ...] = (32, 128, 256, 512)
    """Vehicles per env (cargo: the same number)."""
    steps: int = 100
    """Env steps timed per fleet size."""
    seed: int = 0
    """Env reset seed and proposal seed."""


def time_fleet(vehicles: int, steps: int, seed: int) -> dict[str, float]:
    """Mean ms per env step of the engine, the naive and the PIBT shield at one fleet size."""
    group = layout_group(movingai_map(None), vehicles, vehicles, 1, seed)
    rng = np.random.default_rng(seed)
    out: dict[str, float] = {}
    for shield in ("naive", "pibt"):
        envs: WarehouseVectorEnv = group.env.make_vec(1)
        envs.reset(seed=seed)
        shielder = Shielder(envs.core, shield)
        shield_s = engine_s = 0.0
        for _ in range(steps):
            proposed = rng.integers(0, 5, (1, vehicles))
            began = time.perf_counter()
            actions = shielder(proposed)
            shield_s += time.perf_counter() - began
            began = time.perf_counter()
            envs.core.step(actions)
            engine_s += time.perf_counter() - began
            if envs.core.needs_reset.any():
                envs.core.reset(np.array([0]))
        out[shield] = 1000 * shield_s / steps
        out["engine"] = 1000 * engine_s / steps
        if shield == "pibt":
            out["swaps"] = shielder.pibt.swaps / steps
            out["planner_share"] = float(shielder.planner_share[0])
        envs.close()
    world = GridWorld(1, vehicles, REFERENCE_SIDE)
    out["reference"] = 1000 / interleaved_rates([world.step], [1.0], 0.5, slices=1)[0]
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table; returns 0 (tyro exits 2 on a bad flag)."""
    args = tyro.cli(ShieldBenchArgs, args=sys.argv[1:] if argv is None else argv,
                    prog="bench.py shield", description=__doc__.split("\n\n")[0])
    rows = [(k, time_fleet(k, args.steps, args.seed))
            for k in tqdm(args.fleets, desc="shield bench", unit="fleet")]
    print(f"\nMovingAI warehouse-10-20-10-2-1, random proposals, {args.steps} steps")
    print(f"{'vehicles':>9}{'engine ms':>11}{'naive ms':>10}{'x engine':>9}{'pibt ms':>9}"
          f"{'x engine':>9}{'swaps/step':>11}{'planner share':>14}{'ref ms':>9}{'x ref':>8}")
    for k, m in rows:
        print(f"{k:>9}{m['engine']:>11.3f}{m['naive']:>10.3f}{m['naive'] / m['engine']:>9.2f}"
              f"{m['pibt']:>9.3f}{m['pibt'] / m['engine']:>9.2f}{m['swaps']:>11.2f}"
              f"{m['planner_share']:>14.3f}{m['reference']:>9.3f}"
              f"{m['pibt'] / m['reference']:>8.2f}")
    for k, m in rows:
        print(ratio_line(f"numpy grid world, {k} agents on {REFERENCE_SIDE} x {REFERENCE_SIDE}",
                         m["reference"], "ms per step"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
