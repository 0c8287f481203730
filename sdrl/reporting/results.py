"""Publish comparisons: the small files behind every figure and table, and the tables.

From ``sdrl.compare`` output directories (one per scenario) this writes, under a results
directory (``docs/results`` for the README):

    <scenario>/<label>-seed<k>/summary.json     the run's final evaluation
    <scenario>/<label>-seed<k>/metrics.csv.gz   its training episodes (gzip, no timestamp)
    <scenario>.png                              the four metrics (sdrl.reporting.figures)
    results.md                                  the evaluation table and the claims table

and can put the same tables into a README between ``<!-- results:begin -->`` and
``<!-- results:end -->`` (:func:`update_readme`, which other generated blocks use too).
The tables and figures are drawn from the published files, so the committed data
regenerate them (:func:`load_published`).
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

from sdrl.common.runfiles import read_metrics, write_atomic
from sdrl.errors import SdrlError
from sdrl.reporting.claims import WINDOW, Results, RunData, claims_table, mean_reach
from sdrl.reporting.figures import write_figures

SCENARIO_ORDER = ("dynamic", "simple-fixed", "complex-fixed")
"""The paper's order of its scenarios (others follow by name)."""
LABEL_ORDER = ("sdrl", "sdrl+bc", "sdrl+oracle", "sdrl+anneal", "ppo", "ppo+bc", "gail",
               "gail+bc", "bc", "sac")
"""The order of the rows of a scenario (other labels follow by name)."""


def _rank(order: tuple[str, ...], name: str) -> tuple[int, str]:
    return (order.index(name) if name in order else len(order), name)


def markers(block: str) -> tuple[str, str]:
    """The lines that open and close a generated block of a README."""
    return f"<!-- {block}:begin -->", f"<!-- {block}:end -->"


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
    """Write the per-run files, the figures and ``results.md``; returns ``results.md``."""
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
    path = directory / "results.md"
    write_atomic(path, "\n".join(tables(published)) + "\n")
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
                       for label in sorted(results[scenario], key=lambda n: _rank(LABEL_ORDER, n))}
            for scenario in sorted(results, key=lambda n: _rank(SCENARIO_ORDER, n))}


def _spread(values: Sequence[float], digits: int = 2) -> str:
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{np.mean(values):.{digits}f} ± {np.std(values):.{digits}f}"


def evaluation_rows(results: Results) -> list[str]:
    """Markdown rows: per scenario and label, the final evaluation and steps to 0.9."""
    lines = ["| scenario | run | seeds | budget (env steps) | completion | return | steps | "
             "collisions / ep | optimality gap | env steps to 0.9 completion |",
             "|" + " --- |" * 10]
    for scenario, labels in results.items():
        for label, runs in labels.items():
            gaps = [float(r.summary["optimality_gap"]) for r in runs
                    if r.summary.get("optimality_gap") is not None]
            steps, reached = mean_reach(runs)
            reach = ("not reached" if not reached else f"{steps:,.0f}" + (
                f" ({reached}/{len(runs)} seeds)" if reached < len(runs) else ""))
            cells = [scenario, label, str(len(runs)),
                     f"{int(runs[0].summary['global_step']):,}",
                     *(_spread([float(r.summary[k]) for r in runs], d) for k, d in (
                         ("completion_rate", 2), ("return", 1), ("steps", 1),
                         ("collisions_per_episode", 2))),
                     _spread(gaps) if gaps else "n/a", reach]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def tables(results: Results) -> list[str]:
    """The generated block: the evaluation table, then the claims table."""
    return [
        "Final evaluation (mean ± std over seeds; 20 episodes on fixed seeds, sampled "
        "actions). \"env steps to 0.9\": the first step at which the mean completion of the "
        f"last {WINDOW} training episodes reaches 0.9, mean over seeds, a seed that never "
        "does counted with its budget.", "", *evaluation_rows(results), "",
        "The paper's claims, judged from the same files by `sdrl.reporting.claims` (definitions "
        "in its docstring); `sdrl` is Algorithm 1 against the baselines without a warm start, "
        "`sdrl+bc` the warm-started SDRL against `ppo+bc` (GAIL, BC and SAC have no warm "
        "start here; claims about them read the same runs in both columns):", "",
        *claims_table(results),
    ]


def update_readme(readme: Path, results_md: Path, block: str = "results") -> None:
    """Replace the block between the ``block`` markers of ``readme`` with ``results_md``."""
    begin, end = markers(block)
    text = readme.read_text()
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise SdrlError(f"{readme}: needs one {begin} line and one {end} line after it")
    head, rest = text.split(begin)
    _, tail = rest.split(end)
    content = results_md.read_text().rstrip("\n")
    write_atomic(readme, f"{head}{begin}\n{content}\n{end}{tail}")
