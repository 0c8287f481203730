"""``python -m sdrl.compare``: several algorithms x seeds on one scenario, side by side.

An algorithm is given by its run label (:mod:`sdrl.learners.variants`: ``sdrl`` is Algorithm 1,
``sdrl+bc`` and ``ppo+bc`` add the BC warm start). Every run's config (``--train-args``
parsed as trainer flags, the label's learner and additions, the scenario, seed and budget)
is written to ``DIR/configs/LABEL-seedk.json`` and trained by ``python -m sdrl.train
--config FILE`` in its own subprocess, started in ``DIR`` (``--workers`` at a time; its
output goes to ``DIR/logs/LABEL-seedk.log``), so its records name ``runs/LABEL-seedk``.
A run that already has ``summary.json`` is finished and reused; one with a checkpoint but no
summary is resumed (``--resume``); any other leftover is started afresh. With ``--backend
ray`` every run is a Ray task (one CPU) that trains in a scratch directory on its node and
returns the run's files; the driver writes them into ``DIR/runs/A-seedk`` atomically (a
leftover unfinished run is trained afresh there). Then::

    DIR/summary.md        per run label (as the runs record it), mean +- std over seeds
                          of the final evaluation (return, steps, completion, collisions
                          per episode, optimality gap) and of the env steps to reach 0.9
                          completion
    DIR/figures/*.png     the paper's four metrics against env steps (sdrl.reporting.figures)
    DIR/compare.rrd       every run's curves under curves/<scenario>/<label>/seed<k>/...

Example::

    python -m sdrl.compare --scenario dynamic --algos sdrl ppo gail bc sac --seeds 3 \\
        --total-steps 100000 --out runs/compare-dynamic --workers 2
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sdrl.common.commands import run_cli
from sdrl.common.progress import bar_disabled
from sdrl.common.runfiles import read_losses, read_metrics, write_atomic
from sdrl.errors import SdrlError, TrainConfigError
from sdrl.experts.backends import BackendName, check_backend, ordered, ray_session
from sdrl.learners.variants import check_labels, parse_config
from sdrl.reporting import viz
from sdrl.reporting.figures import steps_to_completion, write_figures
from sdrl.training.config import TrainConfig, to_dict
from warehouse.errors import ConfigError
from warehouse.worlds import ScenarioName, world


@dataclass(frozen=True)
class CompareConfig:
    """A grid of training runs on one scenario."""

    scenario: ScenarioName = "dynamic"
    """Built-in scenario every run trains on."""
    algos: tuple[str, ...] = ("sdrl", "ppo", "gail", "bc", "sac")
    """Run labels to compare: sdrl, ppo, gail, bc, sac, and the warm-started sdrl+bc,
    ppo+bc, gail+bc (see sdrl.learners.variants)."""
    seeds: int = 3
    """Seeds per algorithm: 1, 2, ..., seeds."""
    total_steps: int | None = None
    """Env-step budget of every run (default: the trainer's for the scenario)."""
    out: Path = Path("runs/compare")
    """Output directory (runs, summary.md, figures, compare.rrd)."""
    workers: int = 1
    """Runs trained at the same time."""
    train_args: str = ""
    """Further ``python -m sdrl.train`` flags for every run, quoted as one shell word
    (e.g. ``--train-args '--eval.episodes 5'``)."""
    window: int = 20
    """Episodes in the rolling completion mean of "steps to 0.9"."""
    backend: BackendName = "local"
    """``local`` subprocesses (``workers`` at a time) or ``ray`` tasks."""
    ray_address: str | None = None
    """Ray cluster address (``auto``, ``ray://HOST:10001``); default: a local instance."""
    show_progress: bool = True
    """Show a progress bar over the runs."""

    def __post_init__(self) -> None:
        try:
            world(self.scenario)
        except ConfigError as exc:
            raise TrainConfigError(f"--scenario: {exc}") from None
        check_labels(self.algos, "--algos")
        for name in ("seeds", "workers", "window"):
            if getattr(self, name) < 1:
                raise TrainConfigError(f"--{name} must be >= 1, got {getattr(self, name)}")
        if self.total_steps is not None and self.total_steps < 1:
            raise TrainConfigError(f"--total-steps must be >= 1, got {self.total_steps}")
        try:
            shlex.split(self.train_args)
        except ValueError as exc:  # an unbalanced quote
            raise TrainConfigError(f"--train-args {self.train_args!r} does not split into "
                                   f"flags ({exc}); balance its quotes") from None
        check_backend(self.backend, self.ray_address)

    def run_dir(self, algo: str, seed: int) -> Path:
        """``OUT/runs/<algo>-seed<k>``."""
        return self.out / "runs" / f"{algo}-seed{seed}"

    def grid(self) -> list[tuple[str, int]]:
        """Every (algorithm, seed) pair, algorithm-major."""
        return [(algo, seed) for algo in self.algos for seed in range(1, self.seeds + 1)]


def ran_as(config: CompareConfig, algo: str) -> str:
    """The label the runs of ``algo`` actually carry (``--train-args`` may add to it, e.g.
    ``--bc-warm-start`` turns ``sdrl`` into ``sdrl+bc``), read from their summaries."""
    labels = {json.loads((config.run_dir(algo, s) / "summary.json").read_text()).get("label",
                                                                                     algo)
              for s in range(1, config.seeds + 1)}
    if len(labels) != 1:
        raise SdrlError(f"the runs of {algo} under {config.out / 'runs'} ran as "
                        f"{', '.join(sorted(labels))}: rerun them into a fresh --out")
    return labels.pop()


def is_finished(run_dir: Path) -> bool:
    """A run is finished once its evaluation ``summary.json`` is written."""
    return (run_dir / "summary.json").is_file()


PATH_FLAGS = ("layout", "experts", "rrd", "tensorboard")
"""Path flags of a run, made absolute before it trains in another working directory."""


def run_config(config: CompareConfig, label: str, seed: int) -> TrainConfig:
    """The config of one run: ``--train-args`` parsed as ``python -m sdrl.train`` flags, the
    label's learner and additions on top, the scenario, seed and budget of the grid, and
    ``out`` relative to ``OUT`` (every run trains with ``OUT`` as its working directory, so
    its records name ``runs/LABEL-seedk`` wherever it ran). Relative paths among the flags
    are resolved first; runs trained side by side update on one thread each unless
    ``--update-threads`` is among the flags."""
    flags = [*shlex.split(config.train_args), "--scenario", config.scenario, "--seed", str(seed)]
    if config.total_steps is not None:
        flags += ["--total-steps", str(config.total_steps)]
    run = parse_config(flags, label, "--train-args")
    absolute = {name: getattr(run, name).resolve() for name in PATH_FLAGS
                if getattr(run, name) is not None}
    if run.update_threads is None and (config.workers > 1 or config.backend == "ray"):
        absolute["update_threads"] = 1  # runs side by side: one core each
    return replace(run, **absolute, out=config.run_dir(label, seed).relative_to(config.out))


def config_file(config: CompareConfig, label: str, seed: int) -> Path:
    """``OUT/configs/LABEL-seedk.json``: the config a fresh run of the grid trains."""
    return config.out / "configs" / f"{label}-seed{seed}.json"


def train_command(config: CompareConfig, label: str, seed: int) -> list[str]:
    """The trainer's command line for one run, from ``OUT`` (resuming it when a checkpoint
    exists); a fresh run's config is written to :func:`config_file` first."""
    run_dir = config.run_dir(label, seed).relative_to(config.out)
    command = [sys.executable, "-m", "sdrl.train", "--out", str(run_dir)]
    if (config.out / run_dir / "checkpoints" / "latest.pt").is_file():
        return [*command, "--resume"]
    path = config_file(config, label, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(to_dict(run_config(config, label, seed)), indent=2))
    return [*command, "--config", str(path.relative_to(config.out))]


def train_elsewhere(values: dict[str, Any]) -> dict[str, Any]:
    """Train the run of a saved config (:func:`to_dict` output) in a scratch directory and
    return its exit code, log and files (the body of a Ray task: the node need not share a
    file system with the driver)."""
    with tempfile.TemporaryDirectory(prefix="sdrl-run-") as scratch:
        write_atomic(Path(scratch) / "config.json", json.dumps(values))
        done = subprocess.run([sys.executable, "-m", "sdrl.train", "--config", "config.json"],
                              capture_output=True, text=True, cwd=scratch)
        run_dir = Path(scratch) / values["out"]
        files = {str(p.relative_to(run_dir)): p.read_bytes()
                 for p in sorted(run_dir.rglob("*")) if p.is_file()}
    return {"code": done.returncode, "log": done.stdout + done.stderr, "files": files}


def _store_run(config: CompareConfig, label: str, seed: int, result: dict[str, Any]) -> int:
    """Write a returned run into ``OUT/runs`` atomically (built beside it, then renamed)."""
    run_dir = config.run_dir(label, seed)
    log = config.out / "logs" / f"{label}-seed{seed}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_text(result["log"])
    if result["code"] != 0:
        return int(result["code"])
    staging = run_dir.with_name(f".{run_dir.name}.incoming")
    shutil.rmtree(staging, ignore_errors=True)
    for name, data in result["files"].items():
        target = staging / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    if run_dir.exists():
        shutil.rmtree(run_dir)
    os.replace(staging, run_dir)
    return 0


def _train(config: CompareConfig, label: str, seed: int,
           command: list[str]) -> tuple[str, int, int]:
    run_dir = config.run_dir(label, seed)
    if "--resume" not in command and run_dir.exists():
        shutil.rmtree(run_dir)
    log = config.out / "logs" / f"{label}-seed{seed}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("w") as handle:
        code = subprocess.run(command, stdout=handle, stderr=subprocess.STDOUT,
                              cwd=config.out).returncode
    return label, seed, code


def _finished_runs(config: CompareConfig,
                   todo: list[tuple[str, int]]) -> Iterator[tuple[str, int, int]]:
    """Train ``todo`` on the configured backend; yields ``(algo, seed, exit code)``."""
    if config.backend == "ray" and todo:
        with ray_session(config.ray_address) as ray:
            jobs = ((to_dict(run_config(config, algo, seed)),) for algo, seed in todo)
            for (algo, seed), result in zip(todo, ordered(ray, train_elsewhere, jobs),
                                            strict=False):
                yield algo, seed, _store_run(config, algo, seed, result)
        return
    # The configs are parsed here, not in the workers: CPython 3.11's ast.parse (which tyro
    # uses to read field docstrings) is not safe to run in two threads at once.
    commands = [(algo, seed, train_command(config, algo, seed)) for algo, seed in todo]
    with ThreadPoolExecutor(max_workers=config.workers) as pool:
        futures = [pool.submit(_train, config, *job) for job in commands]
        for future in as_completed(futures):
            yield future.result()


def run_grid(config: CompareConfig) -> list[tuple[str, int]]:
    """Train the unfinished runs of the grid; returns the (algo, seed) pairs trained.

    Raises:
        SdrlError: a run failed (the message names its log).
    """
    todo = [(a, s) for a, s in config.grid() if not is_finished(config.run_dir(a, s))]
    failed: list[str] = []
    with tqdm(total=len(todo), desc=f"compare {config.scenario}", unit="run",
              disable=bar_disabled(config.show_progress) or not todo) as bar:
        for algo, seed, code in _finished_runs(config, todo):
            if code != 0:
                failed.append(f"{algo}-seed{seed} (exit {code}, see "
                              f"{config.out / 'logs' / f'{algo}-seed{seed}.log'})")
            bar.update()
    if failed:
        raise SdrlError(f"{len(failed)} run(s) failed: {'; '.join(failed)}")
    return todo


def mean_std(values: list[float], of: int | None = None) -> str:
    """``mean ± s`` with the sample standard deviation over seeds (the mean alone for one),
    and ``(k/n seeds)`` when only ``k`` of ``of`` seeds have a value."""
    if not values:
        return "n/a"
    cell = f"{np.mean(values):.2f}" + (f" ± {np.std(values, ddof=1):.2f}" if len(values) > 1
                                       else "")
    return cell + (f" ({len(values)}/{of} seeds)" if of is not None and len(values) < of
                   else "")


def summary_rows(config: CompareConfig) -> list[dict[str, Any]]:
    """Per run label: the mean ± std cells of summary.md."""
    table = []
    for algo in config.algos:
        runs = [config.run_dir(algo, s) for s in range(1, config.seeds + 1)]
        summaries = [json.loads((r / "summary.json").read_text()) for r in runs]
        reach = [steps_to_completion(read_metrics(r), window=config.window) for r in runs]
        reached = [float(s) for s in reach if s is not None]
        gaps = [float(s["optimality_gap"]) for s in summaries if s["optimality_gap"] is not None]
        table.append({
            "run": ran_as(config, algo),
            **{key: mean_std([float(s[key]) for s in summaries]) for key in
               ("return", "steps", "completion_rate", "collisions_per_episode")},
            "optimality_gap": mean_std(gaps, len(runs)),
            "steps_to_0.9": mean_std(reached, len(runs)) if reached else "not reached",
        })
    return table


def write_summary(config: CompareConfig) -> Path:
    """Write ``OUT/summary.md`` (see the module doc)."""
    header = ["run", "return", "steps", "completion rate", "collisions / episode",
              "optimality gap", "env steps to 0.9 completion"]
    lines = [f"# {config.scenario}: {len(config.algos)} algorithms x {config.seeds} seeds",
             "", f"Final evaluation of each run's final policy (mean ± sample std over seeds; "
             f"k/n seeds where only k have a value); budget "
             f"{config.total_steps or 'trainer default'} env steps; 0.9 completion is the "
             f"rolling mean of the last {config.window} training episodes.", "",
             "| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in summary_rows(config):
        lines.append("| " + " | ".join(str(v) for v in row.values()) + " |")
    path = config.out / "summary.md"
    write_atomic(path, "\n".join(lines) + "\n")
    return path


def compare(config: CompareConfig) -> dict[str, Path]:
    """Train the grid (reusing finished runs), then write the summary, figures and .rrd."""
    try:
        config.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file there or on the way, no permission
        raise TrainConfigError(f"--out {config.out}: cannot create the directory "
                               f"({exc.strerror}); give another --out") from None
    run_grid(config)
    label = {algo: ran_as(config, algo) for algo in config.algos}
    curves: dict[str, list[list[dict[str, float]]]] = {
        label[algo]: [read_metrics(config.run_dir(algo, s)) for s in range(1, config.seeds + 1)]
        for algo in config.algos}
    written = {"summary": write_summary(config)}
    figures = write_figures(curves, config.out / "figures", config.scenario)
    written.update({f"figure_{k}": v for k, v in figures.items()})
    losses = {(label[algo], seed): read_losses(config.run_dir(algo, seed))
              for algo, seed in config.grid()}
    loss_keys = tuple(dict.fromkeys(key for keys, _ in losses.values() for key in keys))
    recording = viz.open_recording(config.out / "compare.rrd", [
        (config.scenario, name, seed) for name, seed in losses], timeline="global_step",
        loss_keys=loss_keys)
    for name, runs in curves.items():
        for seed, rows in enumerate(runs, start=1):
            viz.log_curves(recording, config.scenario, name, seed, rows)
            keys, loss_rows = losses[name, seed]
            viz.log_curves(recording, config.scenario, name, seed, loss_rows, keys)
    viz.close_recording(recording)
    written["rrd"] = config.out / "compare.rrd"
    return written


def main(argv: list[str] | None = None) -> int:
    """Run the comparison; 2 on bad flags or a failed run."""

    def body(config: CompareConfig) -> int:
        written = compare(config)
        print(Path(written["summary"]).read_text())
        print(f"figures in {written['figure_all'].parent}; curves: rerun {written['rrd']}")
        return 0

    return run_cli(CompareConfig, sys.argv[1:] if argv is None else argv,
                   "python -m sdrl.compare", body)


if __name__ == "__main__":
    raise SystemExit(main())
