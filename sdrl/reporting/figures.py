"""The paper's figures: the four metrics against env steps, one line per algorithm.

Each run's episodes (rows of ``metrics.csv``) are averaged in equal bins of env steps; the
line of an algorithm is the mean over its seeds of those binned curves, and the band the
seeds' minimum to maximum. A bin without a finished episode repeats the previous bin's value
(an episode is reported when it ends, so long episodes leave gaps). Plots use matplotlib's
Agg backend: no display is needed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
import numpy as np  # noqa: E402

from sdrl.common.runfiles import disk_errors  # noqa: E402
from sdrl.reporting.viz import CURVE_METRICS, algo_colour  # noqa: E402
from warehouse.atomic import atomic_path  # noqa: E402

TITLES = {
    "return": "Average reward",
    "steps": "Steps per episode",
    "completion_rate": "Task completion rate",
    "collisions": "Collisions per episode",
}
"""Figure titles, in the paper's words."""
Rows = Sequence[Mapping[str, float]]


def save_figure(fig: Any, path: Path, tight: bool = True) -> None:
    """Write ``fig`` to ``path`` as PNG atomically (:func:`warehouse.atomic.atomic_path`),
    cropped to its contents when ``tight``, then close it.

    Raises:
        SdrlError: the disk is full or unwritable (:func:`sdrl.common.runfiles.disk_errors`).
    """
    try:
        with disk_errors(path), atomic_path(path) as temp:
            fig.savefig(temp, format="png", bbox_inches="tight" if tight else None)
    finally:
        plt.close(fig)


def bin_curve(rows: Rows, metric: str, edges: np.ndarray) -> np.ndarray:
    """``(len(edges) - 1,)`` mean of ``metric`` over the episodes ending in each bin.

    Empty bins take the previous bin's value (NaN before the first episode).
    """
    steps = np.array([float(r["global_step"]) for r in rows])
    values = np.array([float(r[metric]) for r in rows])
    index = np.clip(np.searchsorted(edges, steps, side="right") - 1, 0, len(edges) - 2)
    sums = np.bincount(index, weights=values, minlength=len(edges) - 1)
    counts = np.bincount(index, minlength=len(edges) - 1)
    binned = np.full(len(edges) - 1, np.nan)
    filled = counts > 0
    binned[filled] = sums[filled] / counts[filled]
    last = np.nan
    for i, value in enumerate(binned):
        if np.isnan(value):
            binned[i] = last
        else:
            last = value
    return binned


def algo_band(
    runs: Sequence[Rows], metric: str, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, minimum and maximum over seeds of the binned curves (NaN where no seed has data)."""
    curves = np.stack([bin_curve(rows, metric, edges) for rows in runs if rows])
    with np.errstate(all="ignore"):
        present = ~np.isnan(curves)
        counts = present.sum(axis=0)
        mean = np.where(counts > 0, np.nansum(curves, axis=0) / np.maximum(counts, 1), np.nan)
        low = np.where(counts > 0, np.nanmin(np.where(present, curves, np.inf), axis=0), np.nan)
        high = np.where(counts > 0, np.nanmax(np.where(present, curves, -np.inf), axis=0), np.nan)
    return mean, low, high


def common_edges(curves: Mapping[str, Sequence[Rows]], bins: int) -> np.ndarray:
    """``bins + 1`` equal bin edges from 0 to the last env step of any run."""
    last = max((float(r["global_step"]) for runs in curves.values() for rows in runs
                for r in rows), default=1.0)
    return np.linspace(0.0, max(last, 1.0), bins + 1)


def plot_metric(
    ax: plt.Axes, curves: Mapping[str, Sequence[Rows]], metric: str, edges: np.ndarray
) -> int:
    """Draw one metric on ``ax``; returns the number of algorithm lines drawn."""
    centres = (edges[:-1] + edges[1:]) / 2
    lines = 0
    for algo, runs in curves.items():
        if not any(runs):
            continue
        mean, low, high = algo_band(runs, metric, edges)
        colour = np.array(algo_colour(algo)) / 255
        ax.fill_between(centres, low, high, color=colour, alpha=0.2, linewidth=0)
        ax.plot(centres, mean, color=colour, linewidth=2, label=f"{algo} ({len(runs)} seeds)")
        lines += 1
    ax.set_title(TITLES[metric])
    ax.set_xlabel("env steps")
    ax.grid(alpha=0.3)
    if lines:
        ax.legend(loc="best", fontsize="small")
    return lines


def write_figures(
    curves: Mapping[str, Sequence[Rows]], out_dir: Path, scenario: str, bins: int = 50
) -> dict[str, Path]:
    """Write ``<metric>.png`` for the four metrics and ``all.png`` (2 x 2) into ``out_dir``.

    Args:
        curves: algorithm to the ``metrics.csv`` rows of each of its seeds.
        out_dir: directory of the PNG files (created).
        scenario: named in the titles.
        bins: number of env-step bins.

    Returns:
        Metric name (and ``all``) to the written file.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    edges = common_edges(curves, bins)
    written: dict[str, Path] = {}
    for metric in CURVE_METRICS:
        fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
        plot_metric(ax, curves, metric, edges)
        ax.set_title(f"{TITLES[metric]} ({scenario})")
        fig.tight_layout()
        written[metric] = out_dir / f"{metric}.png"
        save_figure(fig, written[metric], tight=False)
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), dpi=100)
    for ax, metric in zip(axes.flat, CURVE_METRICS, strict=True):
        plot_metric(ax, curves, metric, edges)
    fig.suptitle(scenario)
    fig.tight_layout()
    written["all"] = out_dir / "all.png"
    save_figure(fig, written["all"], tight=False)
    return written


def steps_to_completion(rows: Sequence[Mapping[str, float]], threshold: float = 0.9,
                        window: int = 20) -> int | None:
    """First env step at which the mean completion of the last ``window`` episodes reaches
    ``threshold`` (None if it never does, or the run has fewer episodes)."""
    if len(rows) < window:
        return None
    completion = np.array([r["completion_rate"] for r in rows])
    rolling = np.convolve(completion, np.ones(window) / window, mode="valid")
    hits = np.flatnonzero(rolling >= threshold - 1e-9)
    return None if not len(hits) else int(rows[hits[0] + window - 1]["global_step"])
