"""Training benchmark: the learning targets of issue #5 and end-to-end throughput.

Learning runs: ``python -m sdrl.train`` for every algorithm x scenario x seed (each in its
own process, ``--jobs`` at a time, one torch thread each), then, from each run's
``metrics.csv``, the env steps and wall-clock seconds until the mean completion rate of the
last ``--window`` finished training episodes first reaches the target (and, on
``complex-fixed``, their mean collisions drop below 0.5), plus the final evaluation.
Finished runs are reused, so an interrupted benchmark resumes.

Throughput runs (``--throughput``): PPO on ``dynamic`` alone on the machine, ours and
Stable-Baselines3's with the same hyperparameters, network and reward scale (SB3 through a
thin ``VecEnv`` adapter of the same vector env), timed to the completion target.

    python tools/bench.py train --algos sdrl ppo --scenarios simple-fixed dynamic --seeds 3
    python tools/bench.py train --throughput --sb3 --algos --scenarios
"""

from __future__ import annotations

import csv
import json
import math
import os
import shlex
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tyro
from tqdm import tqdm

from sdrl.common.runfiles import write_atomic
from sdrl.deploy.sb3 import WarehouseSB3VecEnv
from sdrl.learners.variants import check_labels, parse_config
from sdrl.training.config import to_dict
from warehouse.vector import WarehouseVectorEnv

TARGETS = {
    "simple-fixed": {"budget": 200_000, "completion": 0.95, "collisions": None},
    "dynamic": {"budget": 1_000_000, "completion": 0.9, "collisions": None},
    "complex-fixed": {"budget": 3_000_000, "completion": 0.9, "collisions": 0.5},
}
"""Per scenario: env-step budget, completion target and collisions-per-episode cap."""
THROUGHPUT_TARGET = 10_000
"""Env steps/s PPO must reach end to end on ``dynamic``."""
BenchScenario = Literal["simple-fixed", "dynamic", "complex-fixed"]


@dataclass(frozen=True)
class TrainBenchArgs:
    """Training benchmark: learning targets per algorithm and scenario, and throughput."""

    algos: tuple[str, ...] = ("sdrl", "ppo")
    """Benchmark rows, as run labels (``sdrl``: Algorithm 1; ``sdrl+bc``, ``ppo+bc``: after
    the BC warm start; see sdrl.learners.variants)."""
    scenarios: tuple[BenchScenario, ...] = ("simple-fixed", "dynamic")
    """Scenarios of the learning runs."""
    seeds: int = 3
    """Seeds per row: 1, 2, ..., seeds (as in ``python -m sdrl.compare``)."""
    total_steps: int | None = None
    """Override every scenario's env-step budget."""
    jobs: int = 2
    """Training runs at a time."""
    window: int = 50
    """Episodes in the rolling mean of the targets."""
    out: Path = Path("runs/bench")
    """Directory of the runs and of results.json / results.md."""
    throughput: bool = False
    """Also time PPO alone on the machine (``dynamic``)."""
    throughput_steps: int = 300_000
    """Env steps of each throughput run."""
    throughput_envs: tuple[int, ...] = (10,)
    """Vector-env sizes of the throughput runs."""
    sb3: bool = False
    """Also time Stable-Baselines3's PPO in the throughput runs."""
    train_args: str = ""
    """Further ``python -m sdrl.train`` flags for every run, quoted as one shell word."""

    @property
    def seed_list(self) -> list[int]:
        return list(range(1, self.seeds + 1))


def first_reach(metrics: Path, completion: float, collisions: float | None,
                window: int) -> tuple[int | None, float | None]:
    """The (global_step, wall_time) at which the rolling targets are first met."""
    recent: deque[tuple[float, float]] = deque(maxlen=window)
    with metrics.open() as handle:
        for row in csv.DictReader(handle):
            recent.append((float(row["completion_rate"]), float(row["collisions"])))
            if len(recent) < window:
                continue
            comp = sum(c for c, _ in recent) / window
            coll = sum(k for _, k in recent) / window
            if comp >= completion and (collisions is None or coll < collisions):
                return int(row["global_step"]), float(row["wall_time"])
    return None, None


def final_window(metrics: Path, window: int) -> dict[str, float]:
    """Mean completion and collisions of the last ``window`` training episodes."""
    with metrics.open() as handle:
        rows = list(csv.DictReader(handle))[-window:]
    return {"train_completion": float(np.mean([float(r["completion_rate"]) for r in rows])),
            "train_collisions": float(np.mean([float(r["collisions"]) for r in rows]))}


def last_sps(losses: Path) -> float:
    with losses.open() as handle:
        rows = list(csv.DictReader(handle))
    return float(rows[-1]["charts/SPS"])


def train_run(algo: str, scenario: str, seed: int, steps: int, out: Path,
              extra: list[str]) -> Path:
    """Run (or reuse) one training run of a run label; its directory. A fresh run's config
    (``extra`` flags, then the label) is written beside it and trained as it stands."""
    if (out / "summary.json").exists():
        return out
    cmd = [sys.executable, "-m", "sdrl.train", "--out", str(out), "--resume"]
    if not (out / "checkpoints" / "latest.pt").exists():
        config = parse_config(["--scenario", scenario, "--seed", str(seed), "--total-steps",
                               str(steps), "--torch-threads", "1", *extra], algo)
        path = out.parent / f"{out.name}.config.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, json.dumps(to_dict(replace(config, out=out)), indent=2))
        cmd = [sys.executable, "-m", "sdrl.train", "--config", str(path)]
    out.parent.mkdir(parents=True, exist_ok=True)
    with (out.parent / f"{out.name}.log").open("w") as log:
        result = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed; see {out.parent / (out.name + '.log')}")
    return out


def analyse(out: Path, scenario: str, window: int) -> dict[str, Any]:
    target = TARGETS[scenario]
    step, wall = first_reach(out / "metrics.csv", target["completion"], target["collisions"],
                             window)
    summary = json.loads((out / "summary.json").read_text())
    return {"steps_to_target": step, "seconds_to_target": wall,
            "sps": last_sps(out / "losses.csv"), **final_window(out / "metrics.csv", window),
            "eval_completion": summary["completion_rate"],
            "eval_collisions": summary["collisions_per_episode"],
            "optimality_gap": summary["optimality_gap"],
            "train_seconds": summary["train_wall_time"]}


def _num(value: float) -> str:
    return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"


def spread(values: list[float | None]) -> str:
    """``mean ± std (n/N)`` of the values that exist."""
    got = [v for v in values if v is not None]
    if not got:
        return f"not reached (0/{len(values)})"
    text = f"{_num(float(np.mean(got)))} ± {_num(float(np.std(got)))}"
    return text if len(got) == len(values) else f"{text} ({len(got)}/{len(values)})"


def run_jobs(jobs: list[tuple[str, str, int]],
             one: Callable[[str, str, int], dict[str, Any]], workers: int,
             desc: str) -> dict[str, Any]:
    """``one(row, scenario, seed)`` for every job, ``workers`` at a time, with a progress
    bar; the results keyed ``row/scenario/seed``."""
    results: dict[str, Any] = {}
    bar = tqdm(total=len(jobs), desc=desc, unit="run")

    def run(job: tuple[str, str, int]) -> None:
        results["/".join(map(str, job))] = one(*job)
        bar.update()

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(run, jobs))
    bar.close()
    return results


def learning(args: TrainBenchArgs) -> dict[str, Any]:
    jobs = [(a, s, seed) for s in args.scenarios for a in args.algos for seed in args.seed_list]

    def one(algo: str, scenario: str, seed: int) -> dict[str, Any]:
        steps = args.total_steps or TARGETS[scenario]["budget"]
        out = train_run(algo, scenario, seed, steps, args.out / f"{algo}-{scenario}-s{seed}",
                        shlex.split(args.train_args))
        return analyse(out, scenario, args.window)

    return run_jobs(jobs, one, args.jobs, "training runs")


def report(results: dict[str, Any], args: TrainBenchArgs) -> list[str]:
    lines = ["| algorithm | scenario | env steps to target | seconds to target | final train "
             "completion | collisions/ep | eval completion | optimality gap | env steps/s |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    verdicts = []
    for scenario in args.scenarios:
        for algo in args.algos:
            runs = [results[f"{algo}/{scenario}/{s}"] for s in args.seed_list]
            col = {k: [r[k] for r in runs] for k in runs[0]}
            lines.append(
                f"| {algo} | {scenario} | {spread(col['steps_to_target'])} | "
                f"{spread(col['seconds_to_target'])} | {spread(col['train_completion'])} | "
                f"{spread(col['train_collisions'])} | {spread(col['eval_completion'])} | "
                f"{spread(col['optimality_gap'])} | {spread(col['sps'])} |")
            if algo == "sdrl":
                budget = args.total_steps or TARGETS[scenario]["budget"]
                ok = all(s is not None and s <= budget for s in col["steps_to_target"])
                verdicts.append(f"sdrl {scenario}: target {TARGETS[scenario]} "
                                f"{'met' if ok else 'NOT met'} on {len(runs)} seeds")
    if {"sdrl", "ppo"} <= set(args.algos) and "dynamic" in args.scenarios:
        steps = {a: [results[f"{a}/dynamic/{s}"]["steps_to_target"] for s in args.seed_list]
                 for a in ("sdrl", "ppo")}
        if all(v is not None for v in steps["sdrl"] + steps["ppo"]):
            ratio = np.mean(steps["sdrl"]) / np.mean(steps["ppo"])
            verdicts.append(f"sdrl/ppo env steps to 0.9 on dynamic: {ratio:.3f} "
                            f"({'met' if ratio <= 0.5 else 'NOT met'}: <= 0.5)")
    return lines + [""] + verdicts


def sb3_ppo(seed: int, steps: int, window: int, num_envs: int) -> dict[str, Any]:
    """SB3 PPO on ``dynamic`` with our hyperparameters; steps and seconds to 0.9."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)

    class Target(BaseCallback):
        def __init__(self):
            super().__init__()
            self.recent: deque[float] = deque(maxlen=window)
            self.reached: tuple[int, float] | None = None
            self.started = time.perf_counter()

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "metrics" in info:
                    self.recent.append(info["metrics"]["completion_rate"])
            if len(self.recent) == window and np.mean(self.recent) >= 0.9:
                self.reached = (self.num_timesteps, time.perf_counter() - self.started)
                return False
            return True

    env = WarehouseSB3VecEnv(WarehouseVectorEnv(num_envs=num_envs, scenario="dynamic"),
                             reward_scale=0.1)
    env.seed(seed)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=128 * num_envs // 4, n_epochs=4,
                learning_rate=lambda f: 3e-4 * f, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                ent_coef=0.01, vf_coef=0.5, max_grad_norm=0.5, seed=seed, device="cpu",
                policy_kwargs={"net_arch": {"pi": [128, 128], "vf": [128, 128]},
                               "activation_fn": torch.nn.Tanh})
    callback = Target()
    model.learn(total_timesteps=steps, callback=callback)
    elapsed = time.perf_counter() - callback.started
    reached = callback.reached or (None, None)
    return {"steps_to_target": reached[0], "seconds_to_target": reached[1],
            "sps": model.num_timesteps / elapsed}


def throughput(args: TrainBenchArgs) -> list[str]:
    """Solo PPO runs on dynamic: ours and (with ``--sb3``) Stable-Baselines3's."""
    lines = ["| PPO on dynamic, alone | envs | env steps to 0.9 | seconds to 0.9 | env steps/s |",
             "| --- | --- | --- | --- | --- |"]
    verdicts = []
    for num_envs in args.throughput_envs:
        ours = []
        for seed in tqdm(args.seed_list, desc=f"throughput: ours, {num_envs} envs", unit="run"):
            out = train_run("ppo", "dynamic", seed, args.throughput_steps,
                            args.out / f"solo-ppo-dynamic-e{num_envs}-s{seed}",
                            ["--eval.no-optimality-gap", "--num-envs", str(num_envs)])
            step, wall = first_reach(out / "metrics.csv", 0.9, None, args.window)
            ours.append({"steps_to_target": step, "seconds_to_target": wall,
                         "sps": last_sps(out / "losses.csv")})
        rows = [("sdrl.learners.ppo", ours)]
        if args.sb3:
            sb3 = [sb3_ppo(seed, args.throughput_steps, args.window, num_envs)
                   for seed in tqdm(args.seed_list, desc=f"throughput: SB3, {num_envs} envs",
                                    unit="run")]
            rows.append(("stable-baselines3 PPO", sb3))
        for name, runs in rows:
            lines.append(f"| {name} | {num_envs} | "
                         f"{spread([r['steps_to_target'] for r in runs])} | "
                         f"{spread([r['seconds_to_target'] for r in runs])} | "
                         f"{spread([r['sps'] for r in runs])} |")
        sps = float(np.mean([r["sps"] for r in ours]))
        verdict = "met" if sps >= THROUGHPUT_TARGET else "NOT met"
        verdicts.append(f"throughput >= {THROUGHPUT_TARGET:,} env steps/s at {num_envs} envs: "
                        f"{verdict} ({sps:,.0f})")
    return [*lines, "", *verdicts]


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(TrainBenchArgs, args=argv, prog="bench.py train")
    if args.algos:
        try:
            check_labels(args.algos, "--algos")
        except ValueError as exc:
            print(f"bench.py train: error: {exc}", file=sys.stderr)
            return 2
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    started = time.perf_counter()
    lines: list[str] = []
    results: dict[str, Any] = {}
    if args.algos and args.scenarios:
        results = learning(args)
        lines += report(results, args)
    if args.throughput:
        lines += ["", *throughput(args)]
    return write_results(args.out, results, lines, started)


def write_results(out: Path, results: dict[str, Any], lines: list[str], started: float) -> int:
    """Write ``OUT/results.json`` and ``OUT/results.md``, print the table and the time."""
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "results.json", json.dumps(results, indent=2))
    write_atomic(out / "results.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\n({math.ceil(time.perf_counter() - started)} s; runs in {out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
