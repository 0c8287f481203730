"""Training benchmark: the learning targets of issue #5 and end-to-end throughput.

Learning runs: ``python -m sdrl.train`` for every algorithm x scenario x seed (each in its
own process, ``--jobs`` at a time, one torch thread each), then, from each run's
``metrics.csv``, the env steps and wall-clock seconds until the mean completion rate of the
last ``--window`` finished training episodes first reaches the target (and, on
``complex-fixed``, their mean collisions drop below 0.5), plus the final evaluation.
Finished runs are reused, so an interrupted benchmark resumes.

Throughput runs (``--throughput``), alone on the machine, on procedural worlds with 16
vehicles and 32 cargoes: PPO as shipped, PPO as it was before the speed work (one update
thread: the baseline measured in the same run), PPO with the shared trunk, SDRL, and
Stable-Baselines3's PPO with the same hyperparameters, network and reward scale (through a
thin ``VecEnv`` adapter of the same vector env); agent-steps/s and the time to a completion
target.

    python tools/bench.py train --algos sdrl ppo --scenarios simple-fixed dynamic --seeds 3
    python tools/bench.py train --throughput --sb3 --algos --scenarios --seeds 1
    python tools/bench.py train --speed-check --algos --scenarios --jobs 2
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

from sdrl.deploy.sb3 import WarehouseSB3VecEnv
from sdrl.learners.variants import check_labels, parse_config
from sdrl.training.config import to_dict
from warehouse.atomic import write_atomic
from warehouse.vector import WarehouseVectorEnv

TARGETS = {
    "simple-fixed": {"budget": 200_000, "completion": 0.95, "collisions": None},
    "dynamic": {"budget": 1_000_000, "completion": 0.9, "collisions": None},
    "complex-fixed": {"budget": 3_000_000, "completion": 0.9, "collisions": 0.5},
}
"""Per scenario: env-step budget, completion target and collisions-per-episode cap."""
THROUGHPUT_VEHICLES, THROUGHPUT_CARGO = 16, 32
"""Vehicles and cargoes of the procedural worlds of the throughput runs (issue #23's)."""
THROUGHPUT_FLAGS = ["--n-vehicles", str(THROUGHPUT_VEHICLES), "--n-cargo", str(THROUGHPUT_CARGO)]
THROUGHPUT_TARGET = 50_000
"""Agent-steps/s (env steps x vehicles) PPO must reach end to end on that world."""
SB3_TARGET = 5.0
"""Stable-Baselines3's wall clock to the completion target over ours, to reach."""
SPEED_CHECK_STEPS = 500_000
"""The speed check's budget: the trainer's default on procedural worlds."""
SPEED_CHECK_ROWS = ("ppo", "ppo shared trunk")
"""The speed check's rows: the shipped update against the faster shared trunk."""
THROUGHPUT_ROWS = {
    "ppo": ("ppo", []),
    "ppo before": ("ppo", ["--update-threads", "1"]),
    "ppo shared trunk": ("ppo", ["--ppo.shared-trunk"]),
    "sdrl": ("sdrl", []),
}
"""Throughput rows: run label and extra flags. ``ppo before`` is the update as it was before
the speed work (on one thread): the baseline of the same run."""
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
    """Also time PPO, PPO as before, SDRL (and with ``--sb3`` SB3's PPO) alone on the
    machine, on procedural worlds with 16 vehicles and 32 cargoes."""
    throughput_steps: int = 300_000
    """Env steps of each throughput run."""
    throughput_completion: float = 0.9
    """Rolling training completion the throughput runs are timed to."""
    speed_check: bool = False
    """Also train PPO as shipped and with the shared trunk on the throughput world at the
    default budget (or ``--total-steps``), ``--seeds`` each, and score each on
    procedural-32."""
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
              extra: list[str], update_threads: int | None = 1) -> Path:
    """Run (or reuse) one training run of a run label; its directory. A fresh run's config
    (``extra`` flags, then the label) is written beside it and trained as it stands; it acts
    on one torch thread and updates on ``update_threads`` (None: every core)."""
    if (out / "summary.json").exists():
        return out
    cmd = [sys.executable, "-m", "sdrl.train", "--out", str(out), "--resume"]
    if not (out / "checkpoints" / "latest.pt").exists():
        threads = [] if update_threads is None else ["--update-threads", str(update_threads)]
        config = parse_config(["--scenario", scenario, "--seed", str(seed), "--total-steps",
                               str(steps), "--torch-threads", "1", *threads, *extra], algo)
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


def sb3_ppo(seed: int, steps: int, window: int, num_envs: int,
            completion: float) -> dict[str, Any]:
    """SB3 PPO on the throughput world with our default hyperparameters and network (separate
    actor and critic MLPs); its agent-steps/s and the env steps and seconds until its rolling
    training completion reaches ``completion`` (each env's episode counted once, as in our
    metrics.csv)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from sdrl.learners.ppo import PPOConfig

    torch.set_num_threads(1)
    config = PPOConfig()
    vehicles = THROUGHPUT_VEHICLES

    class Target(BaseCallback):
        def __init__(self):
            super().__init__()
            self.recent: deque[float] = deque(maxlen=window)
            self.reached: tuple[int, float] | None = None
            self.started = time.perf_counter()

        def _on_step(self) -> bool:
            for k, info in enumerate(self.locals["infos"]):
                if "metrics" in info and k % vehicles == 0:
                    self.recent.append(info["metrics"]["completion_rate"])
            if len(self.recent) == window and np.mean(self.recent) >= completion:
                self.reached = (self.num_timesteps // vehicles,
                                time.perf_counter() - self.started)
                return False
            return True

    env = WarehouseSB3VecEnv(WarehouseVectorEnv(num_envs=num_envs, scenario="procedural",
                                                n_vehicles=vehicles, n_cargo=THROUGHPUT_CARGO),
                             reward_scale=config.reward_scale)
    env.seed(seed)
    agents = num_envs * vehicles
    model = PPO("MlpPolicy", env, n_steps=config.num_steps,
                batch_size=config.num_steps * agents // config.num_minibatches,
                n_epochs=config.update_epochs,
                learning_rate=lambda f: config.learning_rate * f, gamma=config.gamma,
                gae_lambda=config.gae_lambda, clip_range=config.clip_coef,
                ent_coef=config.ent_coef, vf_coef=config.vf_coef,
                max_grad_norm=config.max_grad_norm, seed=seed, device="cpu",
                policy_kwargs={"net_arch": {"pi": list(config.hidden_sizes),
                                            "vf": list(config.hidden_sizes)},
                               "activation_fn": torch.nn.Tanh})
    callback = Target()
    model.learn(total_timesteps=steps * vehicles, callback=callback)
    elapsed = time.perf_counter() - callback.started
    reached = callback.reached or (None, None)
    return {"steps_to_target": reached[0], "seconds_to_target": reached[1],
            "agent_sps": model.num_timesteps / elapsed}


def throughput(args: TrainBenchArgs) -> tuple[dict[str, Any], list[str]]:
    """Runs alone on the machine on the throughput world: the :data:`THROUGHPUT_ROWS` (PPO as
    shipped, as before the speed work, the baseline of this run, and with the shared trunk;
    SDRL) and (``--sb3``) SB3's PPO."""
    world = f"--scenario procedural {' '.join(THROUGHPUT_FLAGS)}"
    lines = [f"Alone on the machine, `{world}`, {args.throughput_steps:,} env steps, seeds "
             f"{args.seed_list}; C = rolling training completion {args.throughput_completion}.",
             "",
             "| learner | envs | agent-steps/s | x before | env steps to C | seconds to C |",
             "| --- | --- | --- | --- | --- | --- |"]
    verdicts = []
    results: dict[str, Any] = {}
    for num_envs in args.throughput_envs:
        rows: dict[str, list[dict[str, Any]]] = {}
        for name, (algo, extra) in THROUGHPUT_ROWS.items():
            runs = []
            for seed in tqdm(args.seed_list, desc=f"throughput: {name}, {num_envs} envs",
                             unit="run"):
                out = train_run(algo, "procedural", seed, args.throughput_steps,
                                args.out / f"solo-{name.replace(' ', '-')}-e{num_envs}-s{seed}",
                                ["--eval.no-optimality-gap", "--num-envs", str(num_envs),
                                 *THROUGHPUT_FLAGS, *extra], update_threads=None)
                step, wall = first_reach(out / "metrics.csv", args.throughput_completion,
                                         None, args.window)
                runs.append({"steps_to_target": step, "seconds_to_target": wall,
                             "agent_sps": last_sps(out / "losses.csv") * THROUGHPUT_VEHICLES})
            rows[name] = runs
        if args.sb3:
            rows["stable-baselines3 ppo"] = [
                sb3_ppo(seed, args.throughput_steps, args.window, num_envs,
                        args.throughput_completion)
                for seed in tqdm(args.seed_list, desc=f"throughput: SB3, {num_envs} envs",
                                 unit="run")]
        results.update({f"throughput/{name}/e{num_envs}": runs for name, runs in rows.items()})
        rate = {name: float(np.mean([r["agent_sps"] for r in runs]))
                for name, runs in rows.items()}
        for name, runs in rows.items():
            lines.append(f"| {name} | {num_envs} | {spread([r['agent_sps'] for r in runs])} | "
                         f"{rate[name] / rate['ppo before']:.2f} | "
                         f"{spread([r['steps_to_target'] for r in runs])} | "
                         f"{spread([r['seconds_to_target'] for r in runs])} |")
        verdicts.append(f"ppo >= {THROUGHPUT_TARGET:,} agent-steps/s at {num_envs} envs: "
                        f"{'met' if rate['ppo'] >= THROUGHPUT_TARGET else 'NOT met'} "
                        f"({rate['ppo']:,.0f}, {rate['ppo'] / rate['ppo before']:.2f}x before)")
        verdicts.append(f"sdrl at >= 0.5x ppo's rate: "
                        f"{'met' if rate['sdrl'] >= 0.5 * rate['ppo'] else 'NOT met'} "
                        f"({rate['sdrl'] / rate['ppo']:.2f}x)")
        if args.sb3:
            theirs = [r["seconds_to_target"] for r in rows["stable-baselines3 ppo"]]
            ours = [r["seconds_to_target"] for r in rows["ppo"]]
            if None in theirs or None in ours:
                verdicts.append("sb3 wall clock to C: not compared (a run did not reach C)")
            else:
                ratio = float(np.mean(theirs)) / float(np.mean(ours))
                verdicts.append(f"sb3's seconds to C over ours >= {SB3_TARGET:g}: "
                                f"{'met' if ratio >= SB3_TARGET else 'NOT met'} ({ratio:.2f}x)")
    return results, [*lines, "", *verdicts]


def speed_check(args: TrainBenchArgs) -> tuple[dict[str, Any], list[str]]:
    """Learning at the default budget on the throughput world: PPO as shipped against PPO with
    the shared trunk (the faster update), each seed scored by its env steps to a rolling
    training completion of ``--throughput-completion`` and at its final ``latest.pt`` on the
    held-out training split and on the ``procedural-32`` benchmark suite."""
    steps = args.total_steps or SPEED_CHECK_STEPS
    jobs = [(name, "procedural", seed) for name in SPEED_CHECK_ROWS for seed in args.seed_list]

    def one(name: str, scenario: str, seed: int) -> dict[str, Any]:
        algo, extra = THROUGHPUT_ROWS[name]
        out = train_run(algo, scenario, seed, steps,
                        args.out / f"speed-{name.replace(' ', '-')}-s{seed}",
                        [*THROUGHPUT_FLAGS, *extra], update_threads=1 if args.jobs > 1 else None)
        scored = out / "procedural-32"
        if not (scored / "results" / "ppo.json").exists():
            subprocess.run([sys.executable, "-m", "sdrl.benchmark", "--suite", "procedural-32",
                            "--checkpoint", str(out / "checkpoints" / "latest.pt"), "--out",
                            str(scored), "--record", "0"], check=True, capture_output=True)
        suite = json.loads((scored / "results" / "ppo.json").read_text())
        summary = json.loads((out / "summary.json").read_text())
        reached, _ = first_reach(out / "metrics.csv", args.throughput_completion, None,
                                 args.window)
        return {"steps_to_target": reached, **final_window(out / "metrics.csv", args.window),
                "eval_completion": summary["completion_rate"],
                "eval_collisions": summary["collisions_per_episode"],
                **{f"p32_{key}": suite[key]["mean"] for key in
                   ("success_rate", "completion_rate", "collisions_per_vehicle", "steps")}}

    results = run_jobs(jobs, one, args.jobs, "speed check runs")
    columns = {"steps_to_target": f"env steps to {args.throughput_completion}",
               "train_completion": "training completion", "eval_completion":
               "held-out completion", "eval_collisions": "held-out collisions / episode",
               "p32_success_rate": "procedural-32 success", "p32_completion_rate":
               "procedural-32 completion", "p32_collisions_per_vehicle":
               "procedural-32 collisions / vehicle", "p32_steps": "procedural-32 steps"}
    lines = [f"PPO as shipped against its shared trunk, `--scenario procedural "
             f"{' '.join(THROUGHPUT_FLAGS)}`, {steps:,} env steps, latest.pt of seeds "
             f"{args.seed_list} (mean ± std over seeds):", "",
             "| learner | " + " | ".join(columns.values()) + " |",
             "| --- |" + " --- |" * len(columns)]
    for name in SPEED_CHECK_ROWS:
        runs = [results[f"{name}/procedural/{seed}"] for seed in args.seed_list]
        lines.append(f"| {name} | " + " | ".join(spread([r[key] for r in runs])
                                                   for key in columns) + " |")
    return results, lines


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
    if args.speed_check:
        checked, table = speed_check(args)
        results.update(checked)
        lines += ["", *table]
    if args.throughput:
        timed, table = throughput(args)
        results.update(timed)
        lines += ["", *table]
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
