"""``python -m sdrl.compare``: several algorithms x seeds on one scenario, side by side.

An algorithm is given by its run label (:mod:`sdrl.learners.variants`: ``sdrl`` is Algorithm 1,
``sdrl+bc`` and ``ppo+bc`` add the BC warm start). Every run's config (``--train-args``
parsed as trainer flags, the label's learner and additions, the scenario, seed and budget)
is written to ``DIR/configs/LABEL-seedk.json`` and trained by ``python -m sdrl.train
--config FILE`` in its own subprocess, started in ``DIR`` (``--workers`` at a time; its
output goes to ``DIR/logs/LABEL-seedk.log``), so its records name ``runs/LABEL-seedk``.
A run that already has ``summary.json`` is finished and reused; one with a checkpoint but no
summary is resumed (``--resume``); a leftover without a checkpoint is started afresh. An
unfinished folder is touched only when it is empty or holds this grid's own run (a
``config.json`` with the label, seed and ``out`` that compare gives it,
:func:`check_own_run`); anything else is refused before any training. With ``--backend
ray`` every run is a Ray task (one CPU) that trains in a scratch directory on its node and
returns the run's files; the driver builds them beside ``DIR/runs/A-seedk`` and swaps them
in (:func:`warehouse.atomic.replace_dir`). One driver per ``DIR``: it holds
``DIR/.compare.lock`` (its trainers lock their own run folders), so a second
``sdrl.compare`` on the same ``--out`` is refused at once. Then::

    DIR/summary.md        per run label (as the runs record it), mean +- std over seeds
                          of the final evaluation (return, steps, completion, collisions
                          per episode, optimality gap) and of the env steps to reach 0.9
                          completion
    DIR/figures/*.png     the paper's four metrics against env steps (sdrl.reporting.figures)
    DIR/compare.rrd       every run's curves under curves/<scenario>/<label>/seed<k>/...

``DIR/.compare-outputs.json`` records the SHA-256 of each of these files as compare wrote
it: compare rewrites only a file that is still what it wrote, and refuses any other (a
foreign summary.md, figures of the user's, a summary.md edited since) before any training.

Example::

    python -m sdrl.compare --scenario dynamic --algos sdrl ppo gail bc sac --seeds 3 \\
        --total-steps 100000 --out runs/compare-dynamic --workers 2
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sdrl.common.commands import run_cli
from sdrl.common.locks import FolderLock
from sdrl.common.progress import bar_disabled
from sdrl.common.runfiles import read_losses, read_metrics
from sdrl.errors import CheckpointError, SdrlError, TrainConfigError
from sdrl.experts.backends import BackendName, check_backend, ordered, ray_session
from sdrl.learners.variants import check_labels, parse_config
from sdrl.reporting import viz
from sdrl.reporting.aggregates import interval_cell, iqm_interval
from sdrl.reporting.figures import steps_to_completion, write_figures
from sdrl.training.config import TrainConfig, to_dict
from sdrl.training.rundir import LOCK_FILES, read_config
from warehouse.atomic import replace_dir, write_atomic
from warehouse.errors import ConfigError
from warehouse.worlds import ScenarioName, world

MAX_SEEDS = 1000
"""Most ``--seeds`` per algorithm."""
OUTPUTS = ".compare-outputs.json"
"""In ``OUT``: each summary, figure and recording compare wrote (relative path) to its SHA-256,
so it rewrites only what is still its own."""
WRITING = "writing"
"""An :data:`OUTPUTS` value: compare began to write the file (a driver killed while recording
leaves it half written, still its own)."""
COMPARE_LOCK = ".compare.lock"
"""The driver's lock file in ``OUT`` (not the runs' own ``.lock``: its trainers take those)."""


def max_workers() -> int:
    """Most ``--workers``: four trainers per core this process may use."""
    return 4 * len(os.sched_getaffinity(0))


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
        if self.seeds > MAX_SEEDS:
            raise TrainConfigError(f"--seeds must be <= {MAX_SEEDS}, got {self.seeds}")
        if self.workers > max_workers():
            raise TrainConfigError(f"--workers must be <= {max_workers()} (four trainers per "
                                   f"core), got {self.workers}")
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


def check_own_run(config: CompareConfig, label: str, seed: int) -> None:
    """Refuse a folder at ``OUT/runs/LABEL-seedk`` that is not this grid's run, before compare
    resumes, restarts or replaces it: it must be empty (lock files aside) or hold the
    ``config.json`` of this run (its label, seed and ``out``).

    Raises:
        SdrlError: naming the folder; nothing is deleted.
    """
    run_dir = config.run_dir(label, seed)
    if not run_dir.exists() or (
            run_dir.is_dir() and all(p.name in LOCK_FILES for p in run_dir.iterdir())):
        return
    try:
        saved = read_config(run_dir)
    except CheckpointError:
        raise SdrlError(f"{run_dir} holds files sdrl.compare did not write (no config.json of "
                        "its runs); move them away or choose another --out") from None
    expected = run_config(config, label, seed)
    if (saved.label, saved.seed, saved.out) != (expected.label, expected.seed, expected.out):
        raise SdrlError(f"{run_dir} holds another run ({saved.label} seed {saved.seed}, --out "
                        f"{saved.out}), not {label}-seed{seed} of this grid; move it away or "
                        "choose another --out")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _written(config: CompareConfig) -> dict[str, str]:
    """The :data:`OUTPUTS` record (empty when missing or unreadable: nothing is ours)."""
    try:
        record = json.loads((config.out / OUTPUTS).read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def check_own_outputs(config: CompareConfig) -> None:
    """Refuse, before any training, a ``summary.md``, ``compare.rrd`` or anything under
    ``figures/`` that is not, byte for byte, what compare recorded writing (:data:`OUTPUTS`).

    Raises:
        SdrlError: naming the first such path; nothing is touched.
    """
    figures = config.out / "figures"
    found = [config.out / "summary.md", config.out / "compare.rrd",
             *(sorted(figures.rglob("*")) if figures.is_dir() else [figures])]
    written = _written(config)
    for path in found:
        if path.is_dir() or not path.exists():
            continue
        if written.get(str(path.relative_to(config.out))) not in (WRITING, _digest(path)):
            raise SdrlError(f"{path} was not written by sdrl.compare (or was changed since); "
                            "move it away or choose another --out")


def _record(config: CompareConfig, paths: Iterable[Path], writing: bool = False) -> None:
    """Add ``paths`` to the :data:`OUTPUTS` record: their digests, just written, or
    :data:`WRITING` before a write that is not atomic."""
    written = {**_written(config), **{str(p.relative_to(config.out)): WRITING if writing
                                      else _digest(p) for p in paths}}
    write_atomic(config.out / OUTPUTS, json.dumps(written, indent=2, sort_keys=True))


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
    """Write a returned run into ``OUT/runs``: built in a hidden folder beside it (compare's
    own, one driver per ``OUT``), then swapped in for a folder :func:`check_own_run` proves
    this grid's."""
    run_dir = config.run_dir(label, seed)
    log = config.out / "logs" / f"{label}-seed{seed}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(log, result["log"])
    if result["code"] != 0:
        return int(result["code"])
    check_own_run(config, label, seed)
    staging = run_dir.with_name(f".{run_dir.name}.incoming")
    shutil.rmtree(staging, ignore_errors=True)  # a crashed driver's
    for name, data in result["files"].items():
        target = staging / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    replace_dir(staging, run_dir)
    return 0


def _train(config: CompareConfig, label: str, seed: int,
           command: list[str]) -> tuple[str, int, int]:
    # A leftover without a checkpoint (checked to be this grid's) is started over by the
    # trainer itself: nothing is deleted here.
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
    for algo, seed in todo:  # all of them before the first is trained
        check_own_run(config, algo, seed)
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
            "completion_iqm": interval_cell(iqm_interval(
                [[float(s["completion_rate"]) for s in summaries]]), 2),
        })
    return table


def write_summary(config: CompareConfig) -> Path:
    """Write ``OUT/summary.md`` (see the module doc)."""
    header = ["run", "return", "steps", "completion rate", "collisions / episode",
              "optimality gap", "env steps to 0.9 completion", "completion IQM [95% CI]"]
    lines = [f"# {config.scenario}: {len(config.algos)} algorithms x {config.seeds} seeds",
             "", f"Final evaluation of each run's final policy (mean ± sample std over seeds; "
             f"k/n seeds where only k have a value); budget "
             f"{config.total_steps or 'trainer default'} env steps; 0.9 completion is the "
             f"rolling mean of the last {config.window} training episodes; completion IQM: "
             "the interquartile mean over seeds with its 95% bootstrap interval "
             "(sdrl.reporting.aggregates).", "",
             "| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in summary_rows(config):
        lines.append("| " + " | ".join(str(v) for v in row.values()) + " |")
    path = config.out / "summary.md"
    write_atomic(path, "\n".join(lines) + "\n")
    return path


def compare(config: CompareConfig) -> dict[str, Path]:
    """Train the grid (reusing finished runs), then write the summary, figures and .rrd,
    holding ``OUT``'s :data:`COMPARE_LOCK` throughout.

    Raises:
        FolderLocked: another ``sdrl.compare`` is using ``OUT``.
        SdrlError: a folder or output compare did not write is in the way, or a run failed.
    """
    try:
        config.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file there or on the way, no permission
        raise TrainConfigError(f"--out {config.out}: cannot create the directory "
                               f"({exc.strerror}); give another --out") from None
    lock = FolderLock(config.out / COMPARE_LOCK, "another sdrl.compare")
    try:
        lock.acquire()
    except OSError as exc:  # a read-only folder
        raise TrainConfigError(f"--out {config.out}: cannot write there ({exc.strerror}); give "
                               "another --out") from None
    try:
        check_own_outputs(config)
        run_grid(config)
        return write_reports(config)
    finally:
        lock.release()


def write_reports(config: CompareConfig) -> dict[str, Path]:
    """The summary, figures and .rrd of a trained grid."""
    label = {algo: ran_as(config, algo) for algo in config.algos}
    curves: dict[str, list[list[dict[str, float]]]] = {
        label[algo]: [read_metrics(config.run_dir(algo, s)) for s in range(1, config.seeds + 1)]
        for algo in config.algos}
    written = {"summary": write_summary(config)}
    _record(config, [written["summary"]])
    figures = write_figures(curves, config.out / "figures", config.scenario)
    _record(config, figures.values())
    written.update({f"figure_{k}": v for k, v in figures.items()})
    losses = {(label[algo], seed): read_losses(config.run_dir(algo, seed))
              for algo, seed in config.grid()}
    loss_keys = tuple(dict.fromkeys(key for keys, _ in losses.values() for key in keys))
    written["rrd"] = config.out / "compare.rrd"
    _record(config, [written["rrd"]], writing=True)  # the recording streams into place
    recording = viz.open_recording(written["rrd"], [
        (config.scenario, name, seed) for name, seed in losses], timeline="global_step",
        loss_keys=loss_keys)
    for name, runs in curves.items():
        for seed, rows in enumerate(runs, start=1):
            viz.log_curves(recording, config.scenario, name, seed, rows)
            keys, loss_rows = losses[name, seed]
            viz.log_curves(recording, config.scenario, name, seed, loss_rows, keys)
    viz.close_recording(recording)
    _record(config, [written["rrd"]])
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
