"""Aggregates over training seeds: the interquartile mean with a stratified bootstrap interval.

After Agarwal, Schwarzer, Castro, Courville and Bellemare, "Deep Reinforcement Learning at
the Edge of the Statistical Precipice" (NeurIPS 2021), whose library is rliable; this is a
numpy-only reimplementation of the two pieces the tables use:

* **IQM**: the mean of the middle half of the pooled per-seed-per-task scores. As in rliable
  (which calls ``scipy.stats.trim_mean(scores, 0.25)``), ``floor(n / 4)`` scores are cut
  from each end of the sorted ``n``, none of them fractionally; so with ``n`` not divisible
  by 4 the middle holds a little more than half, and below 4 scores the IQM is the mean.
* **Stratified bootstrap**: each resample draws, within every task, as many seeds as it has
  with replacement, pools them and takes the IQM; the 95% interval is the 2.5th and 97.5th
  percentiles of :data:`RESAMPLES` such IQMs from a fixed seed, so a table is reproducible.

A task here is what the runs are compared on: a scenario of the paper, an instance group of
a benchmark suite. The interval is over seeds: one seed per task gives a zero-width one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sdrl.errors import SdrlError

RESAMPLES = 2000
"""Bootstrap resamples of every interval."""
CONFIDENCE = 0.95
"""Coverage of the percentile interval."""


def trimmed_rows(samples: npt.ArrayLike) -> np.ndarray:
    """The IQM of every row of a ``(rows, n)`` array (``n`` scores each)."""
    ordered = np.sort(np.asarray(samples, dtype=np.float64), axis=-1)
    cut = ordered.shape[-1] // 4
    return ordered[..., cut:ordered.shape[-1] - cut].mean(axis=-1)


def iqm(scores: npt.ArrayLike) -> float:
    """The interquartile mean of ``scores`` pooled (any shape).

    Raises:
        SdrlError: no score, or one that is not finite.
    """
    pooled = np.asarray(scores, dtype=np.float64).ravel()
    if not pooled.size or not np.isfinite(pooled).all():
        raise SdrlError(f"the IQM needs finite scores, got {pooled.size} with "
                        f"{int((~np.isfinite(pooled)).sum())} not finite")
    return float(trimmed_rows(pooled))


@dataclass(frozen=True)
class Interval:
    """An IQM over seeds and tasks with its stratified bootstrap interval."""

    iqm: float
    """The interquartile mean of every pooled score."""
    low: float
    """Lower end of the percentile interval."""
    high: float
    """Upper end of the percentile interval."""
    seeds: int
    """The most seeds any task has (1: the interval has zero width)."""
    tasks: int
    """Tasks with at least one score."""
    scores: int
    """Scores pooled (seeds summed over tasks)."""

    def as_value(self) -> dict[str, float | list[float] | None]:
        """``{"mean": iqm, "ci95": [low, high]}`` as the benchmark's cells read it; no
        interval (``None``) with one seed, where there is no spread over seeds to show."""
        return {"mean": self.iqm, "ci95": [self.low, self.high] if self.seeds > 1 else None}


def iqm_interval(by_task: Sequence[Sequence[float]], resamples: int = RESAMPLES,
                 seed: int = 0) -> Interval | None:
    """The IQM of ``by_task`` (a task's list of per-seed scores each) and its 95% stratified
    bootstrap interval; tasks without a score are left out, None when none has one.

    Raises:
        SdrlError: a score that is not finite, or ``resamples`` below 1.
    """
    if resamples < 1:
        raise SdrlError(f"resamples must be >= 1, got {resamples}")
    tasks = [np.asarray(scores, dtype=np.float64) for scores in by_task if len(scores)]
    if not tasks:
        return None
    value = iqm(np.concatenate(tasks))
    rng = np.random.default_rng(seed)
    drawn = np.concatenate([t[rng.integers(0, len(t), (resamples, len(t)))] for t in tasks],
                           axis=1)
    tail = 50.0 * (1.0 - CONFIDENCE)
    low, high = np.percentile(trimmed_rows(drawn), [tail, 100.0 - tail])
    return Interval(value, float(low), float(high), seeds=max(len(t) for t in tasks),
                    tasks=len(tasks), scores=sum(len(t) for t in tasks))


def interval_cell(found: Interval | None, digits: int) -> str:
    """``iqm [low, high]`` to ``digits`` decimals (the IQM alone with one seed; ``-``
    without a score)."""
    if found is None:
        return "-"
    text = f"{found.iqm:.{digits}f}"
    return text if found.seeds == 1 else f"{text} [{found.low:.{digits}f}, {found.high:.{digits}f}]"
