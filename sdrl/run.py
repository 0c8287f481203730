"""A run directory: config, episode metrics, losses, checkpoints, progress.

Layout of ``--out DIR``::

    config.json          the TrainConfig (round-trips through sdrl.config.from_dict)
    metrics.csv          one row per finished training episode (METRIC_COLUMNS)
    losses.csv           one row per update: global_step, wall_time and the algorithm's keys
    checkpoints/latest.pt everything a resume needs (networks, optimisers, generators, env)
    checkpoints/best.pt   the policy with the best recent completion (for evaluation)
    summary.json         the final deterministic evaluation

Crash safety: a checkpoint is written to a temporary file and renamed into place
(``os.replace`` is atomic), after the CSV files have been flushed and synced; it records
how many rows each CSV had. ``--resume`` truncates both CSVs back to those counts, so a run
killed at any moment (``kill -9``) continues with no duplicated and no lost rows. What a
checkpoint holds is :mod:`sdrl.checkpoint`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sdrl.checkpoint import Checkpoint, RunProgress, load_checkpoint, save_checkpoint
from sdrl.config import TrainConfig, from_dict, to_dict
from sdrl.envs import EPISODE_KEYS
from sdrl.errors import CheckpointError

METRIC_COLUMNS = ("global_step", "wall_time", *EPISODE_KEYS)


def default_out(config: TrainConfig) -> Path:
    """``runs/<algo>-<task>-seed<seed>-<YYYYmmdd-HHMMSS>``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{config.algo}-{config.env.name}-seed{config.seed}-{stamp}"


def read_config(directory: Path) -> TrainConfig:
    """The config a run directory was started with."""
    path = directory / "config.json"
    if not path.is_file():
        raise CheckpointError(f"{directory} is not a run directory (no config.json)")
    return from_dict(TrainConfig, json.loads(path.read_text()))


def _truncate_csv(path: Path, rows: int) -> None:
    """Keep the header and the first ``rows`` complete data rows of a CSV file."""
    with path.open("rb") as handle:
        lines = handle.read().split(b"\n")
    if len(lines) - 1 < rows + 1:
        raise CheckpointError(f"{path} has fewer rows than its checkpoint recorded")
    with path.open("wb") as handle:
        handle.write(b"\n".join(lines[: rows + 1]) + b"\n")


class Run:
    """Writes one run's files; created fresh or resumed from its latest checkpoint.

    Args:
        directory: the run directory.
        config: the run's config.
        loss_keys: the algorithm's fixed loss-log columns.
        resume: continue from ``checkpoints/latest.pt`` (if there is none yet, start over).
        show_progress: draw a progress bar (steps/s and recent completion).
    """

    def __init__(
        self,
        directory: Path,
        config: TrainConfig,
        loss_keys: Sequence[str],
        resume: bool = False,
        show_progress: bool = True,
    ):
        self.directory, self.config, self.loss_keys = directory, config, tuple(loss_keys)
        self.checkpoint_dir = directory / "checkpoints"
        self.metrics_path, self.losses_path = directory / "metrics.csv", directory / "losses.csv"
        self.resumed: Checkpoint | None = None
        self.recent: deque[tuple[float, float]] = deque(maxlen=config.log_window)
        self.metrics_rows = self.losses_rows = 0
        self.elapsed_before = 0.0
        self.best_score: tuple[float, float] = (-math.inf, -math.inf)
        self.global_step = 0
        self.closed_at: float | None = None
        if resume and (self.checkpoint_dir / "latest.pt").exists():
            self._resume()
        else:  # a run killed before its first checkpoint starts over
            self._start()
        self.metrics_file = self.metrics_path.open("a", newline="")
        self.losses_file = self.losses_path.open("a", newline="")
        self.metrics_writer = csv.writer(self.metrics_file)
        self.losses_writer = csv.writer(self.losses_file)
        self.started = self.loop_started = time.perf_counter()
        self.session_start_step = self.global_step
        every = config.checkpoint_every
        self.next_checkpoint = (self.global_step // every + 1) * every
        self.bar = tqdm(
            total=config.steps, initial=self.global_step, unit="step", unit_scale=True,
            desc=f"{config.algo} {config.env.name}", disable=not show_progress,
            dynamic_ncols=True,
        )

    def _start(self) -> None:
        if (self.checkpoint_dir / "latest.pt").exists():
            raise CheckpointError(
                f"{self.directory} already holds a run; pass --resume to continue it or choose "
                "another --out"
            )
        self.checkpoint_dir.mkdir(parents=True, exist_ok=True)
        (self.directory / "config.json").write_text(json.dumps(to_dict(self.config), indent=2))
        with self.metrics_path.open("w", newline="") as handle:
            csv.writer(handle).writerow(METRIC_COLUMNS)
        with self.losses_path.open("w", newline="") as handle:
            csv.writer(handle).writerow(["global_step", "wall_time", *self.loss_keys])

    def _resume(self) -> None:
        checkpoint = load_checkpoint(self.checkpoint_dir / "latest.pt")
        self.resumed, progress = checkpoint, checkpoint.progress
        self.metrics_rows, self.losses_rows = progress.metrics_rows, progress.losses_rows
        _truncate_csv(self.metrics_path, self.metrics_rows)
        _truncate_csv(self.losses_path, self.losses_rows)
        self.elapsed_before = progress.elapsed
        self.best_score = progress.best_score
        self.recent.extend(progress.recent)
        self.global_step = checkpoint.global_step

    # ------------------------------------------------------------------ logging
    @property
    def wall_time(self) -> float:
        """Seconds of training so far, over every session of this run (frozen at close)."""
        if self.closed_at is not None:
            return self.closed_at
        return self.elapsed_before + time.perf_counter() - self.started

    def log_episodes(self, episodes: list[dict[str, float]], global_step: int) -> None:
        """Append one metrics row per finished episode."""
        wall = self.wall_time
        for ep in episodes:
            self.metrics_writer.writerow(
                [global_step, f"{wall:.3f}", *(_fmt(ep[k]) for k in METRIC_COLUMNS[2:])]
            )
            self.recent.append((ep["completion_rate"], ep["return"]))
        self.metrics_rows += len(episodes)

    def log_losses(self, global_step: int, values: dict[str, float]) -> None:
        """Append one row of the algorithm's loss keys (missing ones stay empty)."""
        row = [_fmt(values[k]) if k in values else "" for k in self.loss_keys]
        self.losses_writer.writerow([global_step, f"{self.wall_time:.3f}", *row])
        self.losses_rows += 1

    def start_clock(self) -> None:
        """Mark the start of the training loop: steps/s leave the setup out."""
        self.loop_started = time.perf_counter()

    def sps(self, global_step: int) -> float:
        """Env steps per second of the training loop in this session."""
        seconds = max(time.perf_counter() - self.loop_started, 1e-9)
        return (global_step - self.session_start_step) / seconds

    def recent_completion(self) -> float:
        """Mean completion rate of the last ``log_window`` finished episodes (NaN if none)."""
        return sum(c for c, _ in self.recent) / len(self.recent) if self.recent else math.nan

    def recent_return(self) -> float:
        return sum(r for _, r in self.recent) / len(self.recent) if self.recent else math.nan

    def progress(self, global_step: int) -> None:
        """Advance the progress bar to ``global_step``."""
        self.global_step = global_step
        self.bar.update(global_step - self.bar.n)
        self.bar.set_postfix(sps=f"{self.sps(global_step):,.0f}",
                             completion=f"{self.recent_completion():.2f}", refresh=False)

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_due(self, global_step: int, last: bool) -> bool:
        """Whether to checkpoint now: every ``checkpoint_every`` env steps, and at the end."""
        every = self.config.checkpoint_every
        if global_step >= self.next_checkpoint or last:
            self.next_checkpoint = (global_step // every + 1) * every
            return True
        return False

    def save(self, global_step: int, policy: dict[str, Any], learner: dict[str, Any],
             env: dict[str, Any]) -> None:
        """Write ``latest.pt`` (everything a resume needs) after syncing the CSV files, and
        ``best.pt`` (the policy and config) when the recent completion, then return, is the
        best so far."""
        for handle in (self.metrics_file, self.losses_file):
            handle.flush()
            os.fsync(handle.fileno())
        score = (self.recent_completion(), self.recent_return())
        improved = bool(self.recent) and score > self.best_score
        if improved:
            self.best_score = score
        progress = RunProgress(self.metrics_rows, self.losses_rows, self.wall_time,
                               tuple(self.recent), self.best_score)
        checkpoint = Checkpoint(self.config, global_step, policy, progress, learner, env)
        save_checkpoint(checkpoint, self.checkpoint_dir / "latest.pt")
        best = self.checkpoint_dir / "best.pt"
        if improved or not best.exists():
            save_checkpoint(checkpoint.for_evaluation(), best)

    def close(self) -> None:
        self.closed_at = self.wall_time
        self.bar.close()
        self.metrics_file.close()
        self.losses_file.close()


def _fmt(value: float) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.6g}"
