"""A run directory: config, episode metrics, losses, checkpoints, progress.

Layout of ``--out DIR``::

    config.json          the TrainConfig (round-trips through sdrl.training.config.from_dict)
    metrics.csv          one row per finished training episode (metric_columns)
    losses.csv           one row per update: global_step, wall_time and the algorithm's keys
    checkpoints/latest.pt everything a resume needs (networks, optimisers, generators, env)
    checkpoints/best.pt   the policy with the best recent completion (for evaluation)
    summary.json         the final deterministic evaluation

With ``--tensorboard DIR`` the same scalars also go to TensorBoard
(:mod:`sdrl.training.tensorboard`).

Crash safety: a checkpoint is written to a temporary file and renamed into place
(:mod:`warehouse.atomic`), after the CSV files have been flushed and synced; it records
how many rows each CSV had. ``--resume`` truncates both CSVs back to those counts, so a run
killed at any moment (``kill -9``) continues with no duplicated and no lost rows. It checks
everything first (the checkpoint's keys, the caller's check of what the run restores, both
CSVs' row counts), so a checkpoint that does not fit leaves every file as it was. What a
checkpoint holds is :mod:`sdrl.training.checkpoint`.

A fresh run refuses a directory that holds a run with a checkpoint, a finished run (its
``summary.json``) whose checkpoints were removed, or files that are not a run's (no
``config.json`` of ours): it never writes over someone's own files.

One writer at a time: :func:`run_locked` holds ``DIR/.lock`` (:class:`sdrl.common.locks.
FolderLock`) for as long as a command writes into the run, so a second trainer, a
``--resume`` of a running run, or an evaluation writing its summary there is refused at once;
the kernel releases the lock when its holder exits, ``kill -9`` included.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext, suppress
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sdrl.common.envs import EPISODE_KEYS, episode_keys
from sdrl.common.locks import FolderLock
from sdrl.common.progress import bar_disabled
from sdrl.errors import CheckpointError
from sdrl.training.checkpoint import Checkpoint, RunProgress, load_checkpoint, save_checkpoint
from sdrl.training.config import TrainConfig, from_dict, to_dict
from sdrl.training.tensorboard import TensorBoardLog
from warehouse.atomic import write_atomic
from warehouse.readers import read_text

METRIC_COLUMNS = ("global_step", "wall_time", *EPISODE_KEYS)
"""The columns of a collect-task run's metrics.csv (:func:`metric_columns`)."""


def metric_columns(config: TrainConfig) -> tuple[str, ...]:
    """The columns of a run's metrics.csv: :data:`METRIC_COLUMNS` and its task's metrics."""
    return ("global_step", "wall_time", *episode_keys(config.env.task))


def default_out(config: TrainConfig) -> Path:
    """``runs/<label>-<task>-seed<seed>-<YYYYmmdd-HHMMSS>`` (label: ``sdrl``, ``sdrl+bc``, ...)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{config.label}-{config.env.name}-seed{config.seed}-{stamp}"


def read_config(directory: Path) -> TrainConfig:
    """The config a run directory was started with."""
    if not (directory / "config.json").is_file():
        raise CheckpointError(f"{directory} is not a run directory (no config.json)")
    return read_config_file(directory / "config.json")


def read_config_file(path: Path) -> TrainConfig:
    """A run's ``config.json`` (or a file of the same form).

    Raises:
        CheckpointError: the file is missing or not such a config.
    """
    text = read_text(path, "config", CheckpointError)  # regular files only, size-capped
    try:
        return from_dict(TrainConfig, json.loads(text))
    except (ValueError, TypeError, AttributeError) as exc:  # JSON, or keys of another tool
        raise CheckpointError(f"{path} is not the config.json of an sdrl run ({exc}); choose "
                              "the run's own directory, or another --out") from None


RUN_LOCK = ".lock"
"""A run directory's lock file (:func:`run_locked`)."""
LOCK_FILES = frozenset({RUN_LOCK, f"{RUN_LOCK}.holder"})
"""The lock file and its holder note: what a locked, still empty run directory holds."""
WRITERS = "a trainer or another writer of this run"
"""Who holds a run's lock, in the words of the error a second writer gets."""


@contextmanager
def run_locked(directory: Path) -> Iterator[None]:
    """Hold the lock of run directory ``directory`` while writing into it. A directory the
    lock had to create is removed again when nothing but the lock was written there (a run
    refused after its lock, by bad experts say, leaves no folder behind).

    Raises:
        FolderLocked: another process holds it (one line naming its pid and host).
        CheckpointError: ``directory`` cannot be created or written (a file, read-only).
    """
    created = not directory.exists()
    lock = FolderLock(directory / RUN_LOCK, WRITERS)
    try:
        lock.acquire()
    except OSError as exc:  # a read-only place, a file on the way
        raise CheckpointError(f"cannot lock the run directory {directory} ({exc.strerror}); "
                              "choose a writable --out") from None
    try:
        yield
    finally:
        if created and all(p.name in LOCK_FILES for p in directory.iterdir()):
            # Unlinked while still held: a writer that opened it meanwhile finds the folder
            # gone when it writes its holder note, and is refused.
            for name in LOCK_FILES:
                (directory / name).unlink(missing_ok=True)
            with suppress(OSError):  # another writer's file arrived meanwhile: keep it all
                directory.rmdir()
        lock.release()


def locked_if_run(path: Path) -> AbstractContextManager[None]:
    """The lock of the run directory ``path`` would be written into (:func:`run_locked`),
    or nothing when ``path``'s folder is not a run of ours."""
    folder = path.parent
    if not (folder / RUN_LOCK).is_file():
        try:
            read_config(folder)
        except CheckpointError:
            return nullcontext()
    return run_locked(folder)


def check_new_run_dir(directory: Path) -> None:
    """Refuse to start a run in ``directory`` when it holds a run with a checkpoint, a
    finished run (``summary.json``) or files that are not a run's (a run killed before its
    first checkpoint starts over). The lock files of :func:`run_locked` do not count.

    Raises:
        CheckpointError: naming the fix (``--resume``, or another ``--out``).
    """
    if (directory / "checkpoints" / "latest.pt").exists():
        raise CheckpointError(f"{directory} already holds a run; pass --resume to continue it "
                              "or choose another --out")
    if directory.exists() and not directory.is_dir():
        raise CheckpointError(f"--out {directory} is a file; choose a directory")
    if directory.is_dir() and any(p.name not in LOCK_FILES for p in directory.iterdir()):
        try:
            read_config(directory)
        except CheckpointError:
            raise CheckpointError(f"--out {directory} holds files that are not an sdrl run (no "
                                  "config.json of ours); choose an empty or new directory"
                                  ) from None
        if (directory / "summary.json").exists():
            raise CheckpointError(f"{directory} holds a finished run (summary.json) without "
                                  "its checkpoints; choose another --out, or move the run "
                                  "away to train it again")


def _kept_lines(path: Path, rows: int) -> bytes:
    """The header and the first ``rows`` complete data rows of a CSV file."""
    try:
        lines = path.read_bytes().split(b"\n")
    except OSError as exc:
        raise CheckpointError(f"cannot read {path} ({exc.strerror}); the run cannot be resumed, "
                              "start a new one with another --out") from None
    if len(lines) - 1 < rows + 1:
        raise CheckpointError(f"{path} has fewer rows than its checkpoint recorded; the run "
                              "cannot be resumed, start a new one with another --out")
    return b"\n".join(lines[: rows + 1]) + b"\n"


class Run:
    """Writes one run's files; created fresh or resumed from its latest checkpoint.

    Args:
        directory: the run directory.
        config: the run's config.
        loss_keys: the algorithm's fixed loss-log columns.
        resume: continue from ``checkpoints/latest.pt`` (if there is none yet, start over).
        check: called with the checkpoint of a resume before any file is touched; raises
            :class:`CheckpointError` when it does not fit the run
            (:func:`sdrl.training.checkpoint.check_resumable`).
        show_progress: draw a progress bar (steps/s and recent completion), unless the
            ``TQDM_DISABLE`` environment variable is set (tqdm's convention: any non-empty
            value).
    """

    def __init__(
        self,
        directory: Path,
        config: TrainConfig,
        loss_keys: Sequence[str],
        resume: bool = False,
        show_progress: bool = True,
        check: Callable[[Checkpoint], None] | None = None,
    ):
        self.directory, self.config, self.loss_keys = directory, config, tuple(loss_keys)
        self.columns = metric_columns(config)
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
            self._resume(check)
        else:  # a run killed before its first checkpoint starts over
            self._start()
        self.metrics_file = self.metrics_path.open("a", newline="")
        self.losses_file = self.losses_path.open("a", newline="")
        self.metrics_writer = csv.writer(self.metrics_file)
        self.losses_writer = csv.writer(self.losses_file)
        # Rows past the checkpoint (or of a run that never reached one) are written again.
        first_step = 0 if self.resumed is None else self.global_step + 1
        self.tensorboard = None if config.tensorboard is None else TensorBoardLog(
            config.tensorboard, first_step)
        self.started = self.loop_started = time.perf_counter()
        self.session_start_step = self.global_step
        every = config.checkpoint_every
        self.next_checkpoint = (self.global_step // every + 1) * every
        # An explicit ``disable`` overrides tqdm's own reading of TQDM_DISABLE.
        self.bar = tqdm(
            total=max(config.steps, self.global_step), initial=self.global_step, unit="step",
            unit_scale=True, desc=f"{config.label} {config.env.name}",
            disable=bar_disabled(show_progress),
            dynamic_ncols=True,
        )

    def _start(self) -> None:
        check_new_run_dir(self.directory)
        self.checkpoint_dir.mkdir(parents=True, exist_ok=True)
        write_atomic(self.directory / "config.json", json.dumps(to_dict(self.config), indent=2))
        with self.metrics_path.open("w", newline="") as handle:
            csv.writer(handle).writerow(self.columns)
        with self.losses_path.open("w", newline="") as handle:
            csv.writer(handle).writerow(["global_step", "wall_time", *self.loss_keys])

    def _resume(self, check: Callable[[Checkpoint], None] | None) -> None:
        checkpoint = load_checkpoint(self.checkpoint_dir / "latest.pt")
        if checkpoint.learner is None or checkpoint.env is None:
            raise CheckpointError(f"{checkpoint.where} holds no learner or env state (best.pt "
                                  "copied over it?); put the run's own latest.pt back, or "
                                  "start a new run with another --out")
        if check is not None:
            check(checkpoint)
        progress = checkpoint.progress
        kept = {path: _kept_lines(path, rows) for path, rows in (
            (self.metrics_path, progress.metrics_rows), (self.losses_path, progress.losses_rows))}
        for path, data in kept.items():  # only now that everything fits
            write_atomic(path, data)
        self.resumed = checkpoint
        self.metrics_rows, self.losses_rows = progress.metrics_rows, progress.losses_rows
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
                [global_step, f"{wall:.3f}", *(_fmt(ep[k]) for k in self.columns[2:])]
            )
            self.recent.append((ep["completion_rate"], ep["return"]))
        self.metrics_rows += len(episodes)
        if self.tensorboard is not None:
            self.tensorboard.log_episodes(episodes, global_step)

    def log_losses(self, global_step: int, values: dict[str, float]) -> None:
        """Append one row of the algorithm's loss keys (missing ones stay empty)."""
        row = [_fmt(values[k]) if k in values else "" for k in self.loss_keys]
        self.losses_writer.writerow([global_step, f"{self.wall_time:.3f}", *row])
        self.losses_rows += 1
        if self.tensorboard is not None:
            self.tensorboard.log_row(global_step, values)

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
        # The last iteration may pass the budget (whole rollouts): the bar ends full.
        if self.bar.total is not None and global_step > self.bar.total:
            self.bar.total = global_step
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
        if self.tensorboard is not None:
            self.tensorboard.flush()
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
        if self.tensorboard is not None:
            self.tensorboard.close()


def _fmt(value: float) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.6g}"
