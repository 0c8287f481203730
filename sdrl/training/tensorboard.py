"""TensorBoard event files of a run (``python -m sdrl.train --tensorboard DIR``).

The tags are CleanRL's, against ``global_step``: each finished episode adds
``charts/episodic_return``, ``charts/episodic_length`` and ``charts/completion_rate`` at the
step it ended (and its task's own metrics, ``charts/throughput`` ...), and each losses.csv
row adds its other columns under their own names
(``charts/SPS``, ``losses/...``, ``gail/...``, ``eval/...``). The row's
``charts/episodic_return`` and ``charts/completion_rate`` are means of the same episodes, so
they are not written a second time under those tags.

Each session writes a new event file into the directory whose ``purge_step`` is the first
step it logs (the step after the checkpoint of a resumed run, 0 for a fresh one): TensorBoard
drops what a killed session wrote past its checkpoint, so every step shows once, as in the
CSV files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from torch.utils.tensorboard import SummaryWriter

from warehouse.config import TASK_METRICS

EPISODE_TAGS = {
    "charts/episodic_return": "return",
    "charts/episodic_length": "steps",
    "charts/completion_rate": "completion_rate",
}
"""Tag of each per-episode scalar and the metrics.csv column it comes from."""
TASK_TAGS = frozenset().union(*TASK_METRICS.values())
"""A task's own episode metrics, each logged as ``charts/<name>`` where episodes have it (a
lifelong run's ``charts/throughput``; NaN values, e.g. no delivery, have no point)."""


class TensorBoardLog:
    """Writes a run's scalars to TensorBoard event files in ``directory``.

    Args:
        directory: the log directory (created if missing; a resumed run appends to it).
        first_step: the first ``global_step`` this session logs: events of earlier sessions
            at or after it (written past the checkpoint the run resumes from, or by a run
            killed before its first checkpoint) are dropped by TensorBoard.
    """

    def __init__(self, directory: Path, first_step: int = 0):
        self.writer = SummaryWriter(str(directory), purge_step=first_step)

    def log_episodes(self, episodes: Sequence[Mapping[str, float]], global_step: int) -> None:
        """The per-episode charts of the episodes that ended at ``global_step``."""
        for episode in episodes:
            for tag, key in EPISODE_TAGS.items():
                self.writer.add_scalar(tag, episode[key], global_step)
            for key in TASK_TAGS.intersection(episode):
                if not math.isnan(episode[key]):
                    self.writer.add_scalar(f"charts/{key}", episode[key], global_step)

    def log_row(self, global_step: int, values: Mapping[str, float]) -> None:
        """One losses.csv row (NaN values, e.g. no episode ended, have no point)."""
        for tag, value in values.items():
            if tag not in EPISODE_TAGS and not math.isnan(value):
                self.writer.add_scalar(tag, value, global_step)

    def flush(self) -> None:
        """Write the pending events to disk (at every checkpoint)."""
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()
