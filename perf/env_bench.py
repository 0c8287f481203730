"""Env throughput: agent-steps/s of the single env and the batched vector engine.

For each scenario and motion model it times random-action rollouts (observations included,
autoreset on) of the single gymnasium env, the vector engine at B = 10, 256 and 1024, and,
as the baseline measured in the same run, ``gymnasium.vector.SyncVectorEnv`` over single envs
at the same B. For the continuous model it also times the swept-disc collision test of the
hot path (``warehouse.collide``, batched numpy) against the same queries through FCL
(``CollisionWorld.segment``, one at a time). Beside each vector row it times the reference
grid world (:mod:`perf.reference`) at the same B, vehicles and grid size, in the same run; the
throughput target is a ratio to it. Last, the vector env's three autoreset modes on episodes
of 20 steps (so that resets are frequent), interleaved, as ratios to ``SAME_STEP``, the mode
the trainers use; ``DISABLED`` resets the ended envs with ``reset_mask`` as a user would.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import gymnasium as gym
import numpy as np
import tyro
from tqdm import tqdm

from perf.reference import GridWorld, interleaved_rates, ratio_line
from warehouse.collide import BoxArrays, outside_world, segment_box_distance
from warehouse.env import WarehouseEnv
from warehouse.geometry import CollisionWorld
from warehouse.scenarios import MOTIONS, PAPER_SCENARIOS, Motion, PaperScenario, get_scenario
from warehouse.vector import WarehouseVectorEnv

TARGET_VS_REFERENCE = 1.35
"""The vector engine's agent-steps/s at B = 1024 on ``dynamic`` over the reference grid
world's. It was 1,000,000 agent-steps/s, 0.68 of the rate measured with it; the engine ran at
2.0x the reference when the reference was introduced, hence 0.68 x 2.0."""
TARGET_ROW = ("dynamic", "lattice", 1024)
"""The measurement the target is for: scenario, motion model, batch size."""


@dataclass(frozen=True)
class EnvBenchArgs:
    """Flags of ``bench.py env``."""

    scenarios: tuple[PaperScenario, ...] = PAPER_SCENARIOS
    """The paper's scenarios to time (generated worlds: `bench.py worlds`)."""
    motions: tuple[Motion, ...] = MOTIONS
    """Motion models to time (the collision-check table needs continuous)."""
    batches: tuple[int, ...] = (10, 256, 1024)
    """Vector-env batch sizes B (the single env is always timed too)."""
    seconds: float = 1.0
    """Time per measurement."""
    baseline: bool = True
    """Time gymnasium's SyncVectorEnv at each B as the baseline."""
    autoreset: bool = True
    """Time the three autoreset modes at B = 256 on ``dynamic`` (lattice)."""


def _rate(step: Callable[[int], object], agents_per_step: int, seconds: float) -> float:
    for i in range(3):
        step(i)
    count, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds or count < 5:
        step(count)
        count += 1
    return count * agents_per_step / elapsed


def single_env_rate(scenario: str, motion: str, seconds: float) -> float:
    env = WarehouseEnv(scenario=scenario, motion=motion)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 5, size=(4096, env.n_vehicles))

    def step(i: int) -> None:
        *_, terminated, truncated, _ = env.step(actions[i % 4096])
        if terminated or truncated:
            env.reset()

    return _rate(step, env.n_vehicles, seconds)


def vector_rate(envs: gym.vector.VectorEnv, n_vehicles: int, seconds: float) -> float:
    envs.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 5, size=(64, envs.num_envs, n_vehicles))
    return _rate(lambda i: envs.step(actions[i % 64]), envs.num_envs * n_vehicles, seconds)


def engine_and_reference(envs: WarehouseVectorEnv, seconds: float) -> tuple[float, float]:
    """Agent-steps/s of the vector engine and of the reference grid world at the same B,
    vehicles and grid size, timed in alternating slices."""
    b, n = envs.num_envs, envs.n_vehicles
    envs.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 5, size=(64, b, n))
    steps = iter(range(1 << 62))
    world = GridWorld(b, n, max(envs.core.rows, envs.core.cols))
    engine, reference = interleaved_rates(
        [lambda: envs.step(actions[next(steps) % 64]), world.step], [b * n, world.agent_steps],
        seconds)
    return engine, reference

def autoreset_rates(seconds: float, batch: int = 256,
                    max_steps: int = 20) -> dict[str, float]:
    """Agent-steps/s of the vector env on ``dynamic`` in each autoreset mode, interleaved."""
    steps = []
    for mode in gym.vector.AutoresetMode:
        envs = WarehouseVectorEnv(batch, scenario="dynamic", autoreset_mode=mode,
                                  max_steps=max_steps)
        envs.reset(seed=0)
        actions = np.random.default_rng(0).integers(0, 5, size=(64, batch, envs.n_vehicles))
        steps.append(_mode_step(envs, actions, mode is gym.vector.AutoresetMode.DISABLED))
    rates = interleaved_rates(steps, [batch * envs.n_vehicles] * len(steps), seconds)
    return {mode.name: rate for mode, rate in zip(gym.vector.AutoresetMode, rates, strict=True)}


def _mode_step(envs: WarehouseVectorEnv, actions: np.ndarray,
               resets_by_hand: bool) -> Callable[[], object]:
    count, ended = iter(range(1 << 62)), np.zeros(envs.num_envs, dtype=bool)

    def step() -> None:
        if resets_by_hand and ended.any():
            envs.reset(options={"reset_mask": ended.copy()})
        _, _, terminated, truncated, _ = envs.step(actions[next(count) % len(actions)])
        ended[:] = terminated | truncated

    return step


def collision_rates(
    scenario: str, count: int = 200_000, fcl_count: int = 5_000
) -> tuple[float, float]:
    """Swept-disc checks per second: batched numpy, and FCL one query at a time."""
    layout = get_scenario(scenario).layout
    rng = np.random.default_rng(0)
    start = rng.uniform((0, 0), layout.size, size=(count, 2))
    end = start + rng.normal(scale=0.5, size=(count, 2))
    boxes = BoxArrays(layout.obstacles)
    began = time.perf_counter()
    for chunk in range(0, count, 4096):
        a, b = start[chunk : chunk + 4096], end[chunk : chunk + 4096]
        hit = segment_box_distance(a, b, boxes).min(axis=1) < layout.vehicle_radius
        hit |= outside_world(b, layout.size, layout.vehicle_radius)
    numpy_rate = count / (time.perf_counter() - began)
    world = CollisionWorld(layout)
    began = time.perf_counter()
    for a, b in zip(start[:fcl_count].tolist(), end[:fcl_count].tolist(), strict=True):
        world.segment(tuple(a), tuple(b))
    return numpy_rate, fcl_count / (time.perf_counter() - began)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its tables; returns 0 (tyro exits 2 on a bad flag)."""
    args = tyro.cli(EnvBenchArgs, args=sys.argv[1:] if argv is None else argv,
                    prog="bench.py env", description=__doc__.split("\n\n")[0])

    rows: list[tuple[str, str, int, float, float | None]] = []
    references: dict[tuple[str, str, int], float] = {}
    jobs = [(s, m, b) for m in args.motions for s in args.scenarios for b in [1, *args.batches]]
    for scenario, motion, batch in tqdm(jobs, desc="env bench", unit="run"):
        n = WarehouseEnv(scenario=scenario).n_vehicles
        if batch == 1:
            rows.append((scenario, motion, 1, single_env_rate(scenario, motion, args.seconds),
                         None))
            continue
        engine, references[scenario, motion, batch] = engine_and_reference(
            WarehouseVectorEnv(batch, scenario=scenario, motion=motion), 2 * args.seconds)
        baseline = None
        if args.baseline:
            sync = gym.vector.SyncVectorEnv(
                [partial(WarehouseEnv, scenario=scenario, motion=motion) for _ in range(batch)],
                autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
            )
            baseline = vector_rate(sync, n, args.seconds)
        rows.append((scenario, motion, batch, engine, baseline))

    print(f"\n{'scenario':<15}{'motion':<12}{'B':>6}{'agent-steps/s':>16}{'SyncVectorEnv':>16}"
          f"{'ratio':>8}{'reference':>12}{'vs ref':>8}")
    for scenario, motion, batch, rate, baseline in rows:
        base = f"{baseline:>16,.0f}" if baseline else f"{'-':>16}"
        ratio = f"{rate / baseline:>7.1f}x" if baseline else f"{'-':>8}"
        label = "single env" if batch == 1 else str(batch)
        ref = references.get((scenario, motion, batch))
        versus = f"{ref:>12,.0f}{rate / ref:>7.2f}x" if ref else f"{'-':>12}{'-':>8}"
        print(f"{scenario:<15}{motion:<12}{label:>6}{rate:>16,.0f}{base}{ratio}{versus}")
    if "continuous" in args.motions:
        print(f"\n{'scenario':<15}{'numpy swept checks/s':>22}{'FCL checks/s':>14}{'ratio':>8}")
        for scenario in args.scenarios:
            fast, fcl_rate = collision_rates(scenario)
            print(f"{scenario:<15}{fast:>22,.0f}{fcl_rate:>14,.0f}{fast / fcl_rate:>7.0f}x")
    if args.autoreset:
        rates = autoreset_rates(3 * args.seconds)
        print(f"\n{'autoreset mode (B=256, dynamic, 20-step episodes)':<52}{'agent-steps/s':>15}"
              f"{'vs SAME_STEP':>14}")
        for mode, rate in rates.items():
            print(f"{mode:<52}{rate:>15,.0f}{rate / rates['SAME_STEP']:>13.2f}x")
    target = [r for r in rows if r[:3] == TARGET_ROW]
    if target:
        scenario, motion, batch = TARGET_ROW
        reference = references[TARGET_ROW]
        print(ratio_line(f"numpy grid world, B = {batch} on {scenario}'s grid", reference,
                         "agent-steps/s"))
        share = target[0][3] / reference
        verdict = "met" if share >= TARGET_VS_REFERENCE else "NOT met"
        print(f"\ntarget >= {TARGET_VS_REFERENCE:.2f}x the reference at B={batch} on {scenario} "
              f"({motion}): {verdict} ({share:.2f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
