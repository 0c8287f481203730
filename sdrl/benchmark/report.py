"""Benchmark output: tables (terminal, markdown, CSV), the fleet-size plots, Rerun recordings.

``--out DIR`` accumulates: each method's result is saved as ``DIR/results/<method>.json``
and the tables and plots are drawn from every result there of the same suite, so several
invocations (a planner, then a checkpoint) end in one table and one plot::

    DIR/results/<method>.json      the --json object of each method
    DIR/table.md                   per method (all instances), per label over its seeds (the
                                   IQM, :mod:`sdrl.reporting.aggregates`), per method and group
    DIR/table.csv                  the same numbers, one row per method and group ("all")
    DIR/instances.csv              every method's instance rows
    DIR/success_vs_fleet.png       success rate against fleet size, a line per label
    DIR/cost_ratio_vs_fleet.png    cost over the reference planner's against fleet size
    DIR/makespan_ratio_vs_fleet.png   makespan over the reference planner's, likewise
    DIR/time_per_step_ms_vs_fleet.png decision time per env step, likewise
    DIR/rrd/<method>-<group>-<seed>.rrd   a few instances: the method beside the reference

Lifelong results (``--task lifelong``) have their own tables, plots and recordings
(:mod:`sdrl.benchmark.lifelong_report`). A file in ``DIR/results`` that is not a benchmark
result (broken JSON, another program's notes: :func:`sdrl.benchmark.metrics.result_problem`)
is named in a one-line warning and left out, so it never stops the tables after a run.

Text files are written atomically (:func:`warehouse.atomic.write_atomic`), figures through a
temporary file and a rename.
"""

from __future__ import annotations

import csv
import io
import json
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sdrl.benchmark.methods import Method, PlannerName
from sdrl.benchmark.metrics import AGGREGATES, GROUP_FIELDS, result_problem
from sdrl.benchmark.suites import InstanceGroup
from sdrl.reporting import viz
from sdrl.reporting.aggregates import RESAMPLES, iqm_interval
from sdrl.reporting.figures import plt, save_figure
from sdrl.reporting.recording import EpisodeTrace, TraceRecorder, log_pairs, play_expert
from warehouse.atomic import write_atomic

LABELS = {"success_rate": "success", "completion_rate": "completion",
          "collisions_per_vehicle": "collisions / vehicle", "steps": "steps",
          "sum_of_costs": "sum of costs", "time_per_step_ms": "ms / step",
          "cost_ratio": "cost ratio", "makespan_ratio": "makespan ratio"}
"""Column titles of the aggregates."""
FLEET_PLOTS = ("cost_ratio", "makespan_ratio", "time_per_step_ms")
"""Aggregates drawn against fleet size besides the success rate (``KEY_vs_fleet.png``)."""
METHOD_COLOURS = {"pp": (20, 20, 20), "lacam": (120, 80, 40), "auto": (0, 150, 150),
                  "random": (160, 160, 160), "random+pibt": (110, 110, 110),
                  "sdrl+pibt": (150, 30, 200), "sdrl+pibt+tours": (250, 150, 0),
                  "sdrl+naive": (200, 120, 120)}
"""Line colours of the planners, the random baseline and the shielded default policy (other
learned methods: sdrl.reporting.viz's)."""


def cell(value: Mapping[str, Any] | None) -> str:
    """``mean [lo, hi]`` of an aggregate (the mean alone without an interval; ``-`` when it
    has no value, or a result written before the aggregate existed has none)."""
    if value is None or value["mean"] is None:
        return "-"
    mean = value["mean"]
    digits = 3 if abs(mean) < 10 else 1
    if value.get("ci95") is None:
        return f"{mean:.{digits}f}"
    low, high = value["ci95"]
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def shown(results: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> list[str]:
    """The ``keys`` some result has (a column older results all lack is left out)."""
    return [key for key in keys if any(key in r for r in results)] or list(keys)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    return "\n".join([*lines, *("| " + " | ".join(r) + " |" for r in rows)])


def checkpoint_cell(result: Mapping[str, Any]) -> str:
    """The checkpoint a policy was scored at (``best.pt @ 400,640``: file and env step);
    ``-`` for a planner or the random policy."""
    if not result.get("checkpoint"):
        return "-"
    step = result.get("global_step")
    return Path(result["checkpoint"]).name + (f" @ {step:,}" if step is not None else "")


def summary_rows(results: Sequence[Mapping[str, Any]], by_group: bool) -> list[list[str]]:
    """Table rows: per method (all instances, and the checkpoint scored), or per method and
    group."""
    rows, keys = [], shown(results, AGGREGATES)
    for result in results:
        parts = result["groups"] if by_group else [result]
        for part in parts:
            n = str(part["episodes"] if by_group else len(result["instances"]))
            lead = ([result["method"], part["group"]] if by_group else
                    [result["method"], checkpoint_cell(result)])
            rows.append([*lead, n, *(cell(part.get(key)) for key in keys)])
    return rows


def seed_rows(results: Sequence[Mapping[str, Any]], keys: Sequence[str],
              format_cell: Callable[[Mapping[str, Any] | None], str]) -> list[list[str]]:
    """Table rows per label (:func:`method_label`) over its seeds: the checkpoint files, the
    seeds and groups, and of every key the IQM of the seeds' group means with its stratified
    bootstrap interval (seeds resampled within each group; :mod:`sdrl.reporting.aggregates`)."""
    by_label: dict[str, list[Mapping[str, Any]]] = {}
    for result in results:
        by_label.setdefault(method_label(result["method"]), []).append(result)
    rows = []
    for label, runs in by_label.items():
        files = sorted({Path(r["checkpoint"]).name for r in runs if r.get("checkpoint")})
        groups = sorted({g["group"] for r in runs for g in r["groups"]})
        cells = []
        for key in keys:
            by_group = {name: [g[key]["mean"] for r in runs for g in r["groups"]
                               if g["group"] == name and (g.get(key) or {}).get("mean")
                               is not None] for name in groups}
            found = iqm_interval(list(by_group.values()))
            cells.append(format_cell(None if found is None else found.as_value()))
        rows.append([label, ", ".join(files) or "-", str(len(runs)), str(len(groups)), *cells])
    return rows


SEED_NOTE = (f"per label over its seeds (the `-seed<k>` methods pooled): the interquartile mean "
             "(IQM) of every seed's group means [95% stratified bootstrap interval: seeds "
             f"drawn with replacement within each group, {RESAMPLES} resamples, percentiles; "
             "Agarwal et al. 2021]; a label of one seed, such as a planner, has the IQM alone")
"""The caption of the table of :func:`seed_rows`."""


def table_note(results: Sequence[Mapping[str, Any]]) -> str:
    """What the tables of ``results`` (one suite) show: intervals, the cost reference and the
    checkpoints scored."""
    reference = next((r["reference"] for r in results if r.get("reference")), None)
    note = f"cost ratio: sum of costs over {reference}'s" if reference else "no reference"
    files = sorted({Path(r["checkpoint"]).name for r in results if r.get("checkpoint")})
    scored = ""
    if files:
        scored = f"; policies scored at {' and '.join(files)} (the checkpoint column)"
        if "best.pt" in files:
            scored += (", best.pt being the policy saved when the recent training completion, "
                       "then return, was highest, not the final policy")
    return f"mean [95% bootstrap interval over instances]; {note}{scored}"


def method_table(results: Sequence[Mapping[str, Any]]) -> str:
    """One row per method over all the suite's instances, then (:data:`SEED_NOTE`) one per
    label over its seeds."""
    keys = shown(results, AGGREGATES)
    titles = [LABELS[k] for k in keys]
    return "\n\n".join([
        markdown_table(["method", "checkpoint", "instances", *titles],
                       summary_rows(results, False)),
        SEED_NOTE[0].upper() + SEED_NOTE[1:] + ":",
        markdown_table(["label", "checkpoint", "seeds", "groups", *titles],
                       seed_rows(results, keys, cell))])


def label_values(results: Sequence[Mapping[str, Any]], key: str) -> dict[str, list[float]]:
    """Label to the overall mean of ``key`` of each of its seeds (results without a value left
    out)."""
    found: dict[str, list[float]] = {}
    for result in results:
        if result[key]["mean"] is not None:
            found.setdefault(method_label(result["method"]), []).append(result[key]["mean"])
    return found


def format_tables(results: Sequence[Mapping[str, Any]]) -> str:
    """The markdown tables of ``results`` (one suite): overall and per label over its seeds
    (:func:`method_table`), then per group. Intervals are 95% percentile-bootstrap intervals
    of the mean over instances, and of the IQM over seeds."""
    titles = [LABELS[k] for k in shown(results, AGGREGATES)]
    suite = results[0]["suite"] if results else "?"
    return "\n\n".join([
        f"suite {suite}: {table_note(results)}", method_table(results),
        markdown_table(["method", "group", "instances", *titles], summary_rows(results, True)),
    ])


def csv_text(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return out.getvalue()


def table_csv(results: Sequence[Mapping[str, Any]]) -> str:
    """One row per method and group (group ``all``: every instance), mean and interval of
    every aggregate."""
    header = ["method", "suite", "group", "vehicles", "instances"]
    for key in AGGREGATES:
        header += [f"{key}_mean", f"{key}_ci95_low", f"{key}_ci95_high"]
    rows = []
    for result in results:
        parts = [{**result, "group": "all", "vehicles": "",
                  "episodes": len(result["instances"])}, *result["groups"]]
        for part in parts:
            row: list[Any] = [result["method"], result["suite"], part["group"],
                              part["vehicles"], part["episodes"]]
            for key in AGGREGATES:
                value = part.get(key) or {"mean": None, "ci95": None}
                row += [value["mean"], *(value["ci95"] or ("", ""))]
            rows.append(["" if v is None else v for v in row])
    return csv_text(header, rows)


def instances_csv(results: Sequence[Mapping[str, Any]]) -> str:
    """Every instance row of every method, with a ``method`` column first."""
    keys: list[str] = []
    for result in results:
        for row in result["instances"]:
            keys += [k for k in row if k not in keys]
    rows = [[result["method"], *("" if row.get(k) is None else row[k] for k in keys)]
            for result in results for row in result["instances"]]
    return csv_text(["method", *keys], rows)


SEED_SUFFIX = re.compile(r"-seed\d+$")
"""How the benchmark names a checkpoint's seed (``sdrl-seed2``)."""


def method_label(method: str) -> str:
    """A method's name without its ``-seed<k>``: the label its seeds share."""
    return SEED_SUFFIX.sub("", method)


def colour(method: str) -> np.ndarray:
    """The method's line colour (its label's, whichever of the run's checkpoints it scores:
    ``sdrl.best`` is drawn as ``sdrl``) as RGB fractions."""
    label = method_label(method).split(".")[0]
    return np.array(METHOD_COLOURS.get(label, viz.algo_colour(label))) / 255


@dataclass(frozen=True)
class FleetLine:
    """One label's points against fleet size: means over its seeds, and the error bars."""

    name: str
    label: str
    sizes: tuple[int, ...]
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray


def fleet_lines(results: Sequence[Mapping[str, Any]], key: str) -> list[FleetLine]:
    """``key`` against fleet size, a line per label: the mean over the label's seeds of their
    group means, from the lowest to the highest seed (one seed: its 95% interval), at the
    fleet sizes every seed has."""
    by_label: dict[str, list[Mapping[str, Any]]] = {}
    for result in results:
        by_label.setdefault(method_label(result["method"]), []).append(result)
    lines = []
    for label, runs in by_label.items():
        per_run = [{g["vehicles"]: g[key] for g in run["groups"]  # older results lack a key
                    if (g.get(key) or {}).get("mean") is not None and g["vehicles"] is not None}
                   for run in runs]
        sizes = sorted(set.intersection(*(set(groups) for groups in per_run)))
        if not sizes:
            continue
        means = np.array([[groups[k]["mean"] for k in sizes] for groups in per_run])
        if len(runs) == 1:
            low, high = np.array([per_run[0][k]["ci95"] for k in sizes]).reshape(-1, 2).T
        else:
            low, high = means.min(axis=0), means.max(axis=0)
        name = f"{label} ({len(runs)} seeds)" if len(runs) > 1 else label
        lines.append(FleetLine(name, label, tuple(sizes), means.mean(axis=0), low, high))
    return lines


def plot_against_fleet(results: Sequence[Mapping[str, Any]], key: str, path: Path) -> None:
    """:func:`fleet_lines` of ``key`` drawn to ``path`` (PNG) through a temporary file."""
    fig, ax = plt.subplots(figsize=(7.5, 4), dpi=100)
    for line in fleet_lines(results, key):
        ax.errorbar(np.array(line.sizes, dtype=float), line.mean,
                    yerr=np.abs(np.stack([line.low, line.high]) - line.mean),
                    color=colour(line.label), marker="o", capsize=3, linewidth=2,
                    label=line.name)
    ax.set_xscale("log", base=2)
    sizes = sorted({g["vehicles"] for r in results for g in r["groups"] if g["vehicles"]})
    ax.set_xticks(sizes, [str(k) for k in sizes])
    ax.minorticks_off()
    ax.set_xlabel("fleet size (vehicles)")
    ax.set_ylabel(LABELS[key])
    ax.set_title(f"{LABELS[key]} ({results[0]['suite'] if results else ''}; bars: seeds' "
                 "range, or one seed's 95% interval)", fontsize="medium")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    fig.tight_layout()
    save_figure(fig, path)


def read_results(out_dir: Path, aggregates: Sequence[str] = AGGREGATES,
                 group_fields: Mapping[str, tuple[type, ...]] = GROUP_FIELDS,
                 ) -> list[tuple[Path, dict[str, Any]]]:
    """Every benchmark result in ``out_dir/results/*.json`` with its path, by file name; a
    file that is not one (unreadable, not JSON, not shaped as a result with ``aggregates``:
    :func:`~sdrl.benchmark.metrics.result_problem`) is named in a one-line warning on stderr
    and skipped, so a stray file never stops the tables after a run."""
    found = []
    for path in sorted((out_dir / "results").glob("*.json")):
        try:
            result = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:  # ValueError: bad JSON or UTF-8
            problem: str | None = f"cannot be read as JSON ({error})"
        else:
            problem = result_problem(result, aggregates, group_fields)
        if problem is None:
            found.append((path, result))
        else:
            print(f"warning: {path} {problem}; not a benchmark result, left out of the "
                  "tables and plots", file=sys.stderr)
    return found


def saved_results(out_dir: Path, suite: str) -> list[dict[str, Any]]:
    """The results saved in ``out_dir/results`` of ``suite`` (others, and files that are not
    results, are named on stderr and left out), ordered by method name."""
    results = []
    for path, result in read_results(out_dir):
        if result["suite"] == suite:
            results.append(result)
        else:
            print(f"note: {path} is of suite {result.get('suite')!r}, not {suite!r}; left out "
                  "of the tables and plots (use one --out directory per suite)", file=sys.stderr)
    return results


def write_out(out_dir: Path, result: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Save ``result`` and redraw the tables and plots from every result of its suite in
    ``out_dir``; returns those results."""
    (out_dir / "results").mkdir(parents=True, exist_ok=True)
    write_atomic(out_dir / "results" / f"{result['method']}.json", json.dumps(result, indent=1))
    return redraw(out_dir, result["suite"])


def redraw(out_dir: Path, suite: str) -> list[dict[str, Any]]:
    """Draw the tables and plots of ``out_dir`` from every saved result of ``suite``;
    returns those results."""
    results = saved_results(out_dir, suite)
    write_atomic(out_dir / "table.md", format_tables(results) + "\n")
    write_atomic(out_dir / "table.csv", table_csv(results))
    write_atomic(out_dir / "instances.csv", instances_csv(results))
    plot_against_fleet(results, "success_rate", out_dir / "success_vs_fleet.png")
    for key in FLEET_PLOTS:
        plot_against_fleet(results, key, out_dir / f"{key}_vs_fleet.png")
    return results


def replay_actions(group: InstanceGroup, seed: int, actions: np.ndarray) -> EpisodeTrace:
    """The trace of a policy's episode: its recorded joint actions replayed in the single
    env reset with the instance's seed (step for step env ``i`` of the batched run)."""
    env = group.env.make()
    _, info = env.reset(seed=seed)
    recorder = TraceRecorder(env.current_layout(), info)
    for joint in actions:
        _, _, terminated, truncated, info = env.step(joint)
        recorder.observe(info)
        if terminated or truncated:
            break
    return recorder.trace()


def write_recordings(
    out_dir: Path, method: Method, groups: Sequence[InstanceGroup],
    actions: Mapping[str, Sequence[np.ndarray]], reference: PlannerName | None,
    time_limit: float, count: int,
) -> list[Path]:
    """``DIR/rrd/<method>-<group>-<seed>.rrd`` for the first ``count`` instances of every
    group: a policy (tree ``policy``) beside the reference planner (tree ``expert``), or a
    planner's own plan (tree ``expert``)."""
    written = []
    for group in groups:
        env = group.env.make()
        for k, seed in enumerate(list(group.seeds)[:count]):
            planner = method.planner or reference
            expert = (play_expert(env, seed, time_limit, planner)
                      if planner is not None else None)
            policy = (replay_actions(group, seed, actions[group.name][k])
                      if method.planner is None else None)
            path = out_dir / "rrd" / f"{method.name}-{group.name}-{seed}.rrd"
            recording = viz.open_recording(path)
            if policy is not None:
                log_pairs(recording, [(expert, policy)])
            elif expert is not None:
                viz.log_layout(recording, expert.layout)
                viz.log_episode(recording, expert.layout, expert.positions, expert.cargo,
                                tree="expert", episode=0, events=expert.events,
                                planned=expert.planned)
            viz.close_recording(recording)
            written.append(path)
    return written
