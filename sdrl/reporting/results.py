"""Publish comparisons: the small files behind every figure and table, and the tables.

From ``sdrl.compare`` output directories (one per scenario) this writes, under a results
directory (``docs/results`` for the documentation):

    <scenario>/<label>-seed<k>/summary.json     the run's final evaluation
    <scenario>/<label>-seed<k>/metrics.csv.gz   its training episodes (gzip, no timestamp)
    <scenario>.png                              the four metrics (sdrl.reporting.figures)
    paper.md                                    the evaluation table, the IQM across
                                                scenarios and the claims table
    paper-headline.md                           a few headline rows of both

The tables and figures are drawn from the published files, so the committed data
regenerate them (:func:`load_published`, :func:`write_tables`).
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from sdrl.common.runfiles import read_metrics
from sdrl.reporting.aggregates import RESAMPLES, interval_cell, iqm_interval
from sdrl.reporting.claims import (
    CLAIMS,
    STATUSES,
    WINDOW,
    Results,
    RunData,
    claims_table,
    mean_reach,
    verdicts,
)
from sdrl.reporting.figures import write_figures
from sdrl.training.registry import label_rank
from warehouse.atomic import write_atomic
from warehouse.scenarios import PAPER_SCENARIOS

"""The paper's order of its scenarios (others follow by name)."""
"""The order of the rows of a scenario (other labels follow by name)."""
HEADLINE_LABELS = ("sdrl", "ppo", "sdrl+bc", "ppo+bc")
"""The runs of the headline table."""
CHECKPOINT_NOTE = ("each run's final policy, after its whole budget (the actor `sdrl.train` "
                   "evaluates into summary.json, not `best.pt`)")
"""Which policy the paper tables score."""


def _scenario_rank(name: str) -> tuple[int, str]:
    """The paper's order of its scenarios (:data:`warehouse.scenarios.PAPER_SCENARIOS`)."""
    order = PAPER_SCENARIOS
    return (order.index(name) if name in order else len(order), name)


def load_compare(out: Path, labels: Sequence[str], seeds: int) -> dict[str, list[RunData]]:
    """The finished runs of one ``sdrl.compare`` directory, by the label each ran as."""
    loaded: dict[str, list[RunData]] = {}
    for label in labels:
        for seed in range(1, seeds + 1):
            run = out / "runs" / f"{label}-seed{seed}"
            summary = json.loads((run / "summary.json").read_text())
            loaded.setdefault(summary.get("label", label), []).append(
                RunData(seed, summary, read_metrics(run)))
    return loaded


def publish(results: Results, directory: Path) -> Path:
    """Write the per-run files, the figures, ``paper.md`` and ``paper-headline.md``; returns
    ``paper.md``."""
    for scenario, labels in results.items():
        target = directory / scenario
        if target.exists():
            shutil.rmtree(target)
        for label, runs in labels.items():
            for run in runs:
                run_dir = target / f"{label}-seed{run.seed}"
                run_dir.mkdir(parents=True)
                write_atomic(run_dir / "summary.json", json.dumps(dict(run.summary), indent=2))
                write_atomic(run_dir / "metrics.csv.gz", _gzip_csv(run.metrics))
    published = load_published(directory)
    for scenario, labels in published.items():
        with tempfile.TemporaryDirectory() as scratch:
            figures = write_figures({k: [r.metrics for r in v] for k, v in labels.items()},
                                    Path(scratch), scenario)
            write_atomic(directory / f"{scenario}.png", figures["all"].read_bytes())
    return write_tables(published, directory)


def write_tables(results: Results, directory: Path) -> Path:
    """Write ``paper.md`` (:func:`tables`) and ``paper-headline.md`` (:func:`headline`) into
    ``directory``; returns ``paper.md``."""
    write_atomic(directory / "paper-headline.md", "\n".join(headline(results)) + "\n")
    path = directory / "paper.md"
    write_atomic(path, "\n".join(tables(results)) + "\n")
    return path


def _gzip_csv(rows: Sequence[Mapping[str, float]]) -> bytes:
    text = io.StringIO()
    if rows:
        writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: _cell(v) for k, v in row.items()} for row in rows)
    return gzip.compress(text.getvalue().encode(), mtime=0)


def _cell(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.6g}"


def load_published(directory: Path) -> dict[str, dict[str, list[RunData]]]:
    """The runs of a results directory, scenario to label to seeds (in seed order)."""
    results: dict[str, dict[str, list[RunData]]] = {}
    for summary_path in sorted(directory.glob("*/*/summary.json")):
        summary = json.loads(summary_path.read_text())
        with gzip.open(summary_path.parent / "metrics.csv.gz", "rt") as handle:
            metrics = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]
        scenario = summary_path.parent.parent.name
        results.setdefault(scenario, {}).setdefault(summary["label"], []).append(
            RunData(int(summary_path.parent.name.rsplit("-seed", 1)[1]), summary, metrics))
    for labels in results.values():
        for runs in labels.values():
            runs.sort(key=lambda r: r.seed)
    return {scenario: {label: results[scenario][label]
                       for label in sorted(results[scenario], key=label_rank)}
            for scenario in sorted(results, key=_scenario_rank)}


def spread(values: Sequence[float], digits: int = 2, runs: int | None = None) -> str:
    """``mean ± sample standard deviation`` (ddof=1) of ``values``; one value alone; with
    ``runs``, ``(k/runs seeds)`` when fewer values than runs; ``n/a`` without values."""
    if not len(values):
        return "n/a"
    cell = (f"{values[0]:.{digits}f}" if len(values) == 1 else
            f"{np.mean(values):.{digits}f} ± {np.std(values, ddof=1):.{digits}f}")
    return cell + (f" ({len(values)}/{runs} seeds)" if runs and len(values) < runs else "")


def _reached(runs: Sequence[RunData]) -> str:
    steps, reached = mean_reach(runs)
    return "not reached" if not reached else f"{steps:,.0f}" + (
        f" ({reached}/{len(runs)} seeds)" if reached < len(runs) else "")


def _gaps(runs: Sequence[RunData]) -> list[float]:
    return [float(r.summary["optimality_gap"]) for r in runs
            if r.summary.get("optimality_gap") is not None]


def _completions(runs: Sequence[RunData]) -> list[float]:
    return [float(r.summary["completion_rate"]) for r in runs]


def evaluation_rows(results: Results) -> list[str]:
    """Markdown rows: per scenario and label, the final evaluation (with the IQM of the
    completion over seeds) and steps to 0.9."""
    lines = ["| scenario | run | seeds | budget (env steps) | completion | completion IQM "
             "[95% CI] | return | steps | collisions / ep | optimality gap | env steps to 0.9 "
             "completion |", "|" + " --- |" * 11]
    for scenario, labels in results.items():
        for label, runs in labels.items():
            cells = [scenario, label, str(len(runs)),
                     f"{int(runs[0].summary['global_step']):,}",
                     spread(_completions(runs), 2),
                     interval_cell(iqm_interval([_completions(runs)]), 2),
                     *(spread([float(r.summary[k]) for r in runs], d) for k, d in (
                         ("return", 1), ("steps", 1), ("collisions_per_episode", 2))),
                     spread(_gaps(runs), runs=len(runs)), _reached(runs)]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def across_rows(results: Results) -> list[str]:
    """Markdown rows: per label, the IQM over every scenario's seeds of the completion and
    the optimality gap, with their stratified bootstrap intervals (tasks: the scenarios)."""
    lines = ["| run | scenarios | seeds per scenario | completion IQM [95% CI] | "
             "optimality gap IQM [95% CI] |", "|" + " --- |" * 5]
    labels = sorted({label for runs in results.values() for label in runs}, key=label_rank)
    for label in labels:
        seeds = [runs[label] for runs in results.values() if runs.get(label)]
        counts = sorted({len(runs) for runs in seeds})
        gap = iqm_interval([_gaps(runs) for runs in seeds])
        total, found = sum(len(runs) for runs in seeds), gap.scores if gap else 0
        cells = [label, str(len(seeds)),
                 f"{counts[0]}" + (f"-{counts[-1]}" if len(counts) > 1 else ""),
                 interval_cell(iqm_interval([_completions(runs) for runs in seeds]), 2),
                 interval_cell(gap, 2) + (f" ({found}/{total} runs)" if 0 < found < total
                                          else "")]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def tables(results: Results) -> list[str]:
    """The generated page: the evaluation table, the IQM across scenarios, then the claims
    table."""
    return [
        f"Final evaluation of {CHECKPOINT_NOTE}: 20 held-out episodes on fixed seeds, sampled "
        "actions; mean ± sample standard deviation (ddof=1) over seeds. \"k/n seeds\": the "
        "figure is over the k seeds that have it (the optimality gap needs a completed "
        "episode). \"env steps to 0.9\": the first step at which the mean completion of the "
        f"last {WINDOW} training episodes reaches 0.9, mean over seeds, a seed that never "
        "does counted with its budget. \"completion IQM\": the interquartile mean over seeds "
        f"with a 95% bootstrap interval ({RESAMPLES} resamples of the seeds, percentiles; "
        "below 4 seeds the IQM is the mean, see `sdrl.reporting.aggregates`).", "",
        *evaluation_rows(results), "",
        f"Across the scenarios, per run label, the figures of {CHECKPOINT_NOTE}: the "
        "interquartile mean (IQM, the mean of the middle half) of the pooled "
        "per-seed-per-scenario figures, with "
        f"a 95% stratified bootstrap interval ({RESAMPLES} resamples drawing seeds with "
        "replacement within each scenario, percentiles), as Agarwal et al. 2021 recommend "
        "(`sdrl.reporting.aggregates`). Only the completion and the optimality gap, which "
        "share one scale in every scenario; \"k/n runs\": the gap needs a completed "
        "episode. The claims below still read the means:", "", *across_rows(results), "",
        "The paper's claims, judged from the same files by `sdrl.reporting.claims` (definitions "
        "and tie rules in its docstring: figures within 5% are *tied*, whichever leads, and a "
        "tie never counts as held; a run that never reaches 0.9 is *not reached* and ranks "
        "last); `sdrl` is Algorithm 1 against the baselines without a warm start, "
        "`sdrl+bc` the warm-started SDRL against `ppo+bc` (GAIL, BC and SAC have no warm "
        "start here; claims about them read the same runs in both columns). Per-scenario "
        "verdicts are in brackets:", "",
        *claims_table(results),
    ]


def headline(results: Results) -> list[str]:
    """A few rows for a front page: per scenario, completion and steps to 0.9 of the
    :data:`HEADLINE_LABELS`, then how many claims each column found held."""
    labels = [label for label in HEADLINE_LABELS
              if any(label in runs for runs in results.values())]
    lines = [f"Per scenario, completion / env steps to 0.9: the completion rate of "
             f"{CHECKPOINT_NOTE}, mean over seeds, and the env steps until the mean completion "
             f"of the last {WINDOW} training episodes reaches 0.9 (a seed that never does counted "
             "with its budget):",
             "",
             "| scenario | " + " | ".join(labels) + " |", "|" + " --- |" * (len(labels) + 1)]
    for scenario, runs in results.items():
        cells = [f"{np.mean([float(r.summary['completion_rate']) for r in runs[label]]):.2f}"
                 f" / {_reached(runs[label])}" if label in runs else "-" for label in labels]
        lines.append(f"| {scenario} | " + " | ".join(cells) + " |")
    judged = verdicts(results)
    for sdrl in ("sdrl", "sdrl+bc"):
        found = [judged[claim.key][sdrl].status for claim in CLAIMS]
        lines += ["", f"The paper's {len(CLAIMS)} claims, judged for `{sdrl}`: " + ", ".join(
            f"{found.count(status)} {status}" for status in STATUSES if status in found) + "."]
    return lines
