"""Lifelong benchmark output (``--task lifelong``): tables, fleet-size plots, recordings.

Lifelong results are drawn from the lifelong results of their suite only
(``DIR/results/<method>.json``, the label made a file name: ``rhcr(w10,h5)`` is
``rhcr-w10-h5``): ``table.md``, ``table.csv`` and ``instances.csv`` with throughput, service
time, collisions, idle share and decision time; with several fleet sizes
``throughput_vs_fleet.png`` and ``time_per_step_ms_vs_fleet.png`` (a panel per world); and per
recorded episode ``rrd/<method>-<group>-<seed>.rrd`` with the vehicles, the throughput curve
and the congestion heat maps (:func:`sdrl.reporting.viz.log_lifelong_episode`). ``table.md``
also has one row per label over its seeds (the IQM, :func:`sdrl.benchmark.report.seed_rows`);
a file there that is not a lifelong result is named in a warning and left out.
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sdrl.benchmark.lifelong import LIFELONG_AGGREGATES
from sdrl.benchmark.metrics import GROUP_FIELDS
from sdrl.benchmark.report import (
    SEED_NOTE,
    checkpoint_cell,
    colour,
    csv_text,
    fleet_lines,
    instances_csv,
    markdown_table,
    method_label,
    read_results,
    seed_rows,
)
from sdrl.reporting import viz
from sdrl.reporting.figures import plt, save_figure
from sdrl.reporting.viz import LifelongTrace
from warehouse.atomic import write_atomic

LIFELONG_LABELS = {"throughput": "throughput", "throughput_per_vehicle": "throughput / vehicle",
                   "service_time": "service time", "collisions_per_vehicle": "collisions / vehicle",
                   "idle_fraction": "idle", "time_per_step_ms": "ms / step"}
"""Column titles of the lifelong aggregates (:data:`~.lifelong.LIFELONG_AGGREGATES`)."""
LIFELONG_AXES = {"throughput": "throughput (deliveries / step)",
                 "time_per_step_ms": "decision time (ms / step)"}
"""Axis titles of the lifelong fleet-size plots."""
LIFELONG_PLOTS = tuple(LIFELONG_AXES)
"""Lifelong aggregates drawn against fleet size (``KEY_vs_fleet.png``, a panel per world)."""
LIFELONG_COLOURS = {"rhcr": (20, 20, 20), "pibt": (140, 140, 140)}
"""Line colours of the lifelong planners (whatever their options); a policy's line takes its
learner's colour (:func:`sdrl.reporting.viz.algo_colour`)."""
LIFELONG_GROUP_FIELDS = {**GROUP_FIELDS, "world": (str,), "vehicles": (int,)}
"""What the lifelong tables and plots read of every group of a result."""
_UNSAFE = re.compile(r"[^A-Za-z0-9_.+-]+")


def file_stem(method: str) -> str:
    """A method's label as a file name (``rhcr(w10,h5)`` is ``rhcr-w10-h5``)."""
    return _UNSAFE.sub("-", method).strip("-") or "method"


def lifelong_colour(method: str) -> np.ndarray:
    """A lifelong method's line colour: a planner's whatever its options, a policy's its
    learner's (``ppo+pibt`` and ``sdrl-collect+pibt`` as ``ppo`` and ``sdrl``)."""
    base = method_label(method).split("(")[0]
    if base in LIFELONG_COLOURS:
        return np.array(LIFELONG_COLOURS[base]) / 255
    learner = base.split("+")[0].split("-")[0]
    found = viz.algo_colour(learner)
    return np.array(found) / 255 if found != viz.algo_colour("") else colour(method)


def lifelong_style(method: str) -> str:
    """A lifelong line's style: solid for planners and shielded policies, dashed for a
    policy on its own, dotted for a policy trained on another task (``-collect``)."""
    label = method_label(method)
    if "-collect" in label:
        return ":"
    planner = label.split("(")[0] in LIFELONG_COLOURS
    return "-" if planner or "+pibt" in label or "+naive" in label else "--"


def significant_cell(value: Mapping[str, Any] | None) -> str:
    """``mean [lo, hi]`` with three significant digits of the mean (throughput per vehicle is
    in thousandths); the mean alone without an interval, ``-`` without a value."""
    if value is None or value["mean"] is None:
        return "-"
    mean = value["mean"]
    digits = 2 - math.floor(math.log10(abs(mean))) if mean else 3
    digits = min(max(digits, 0), 6)
    if value.get("ci95") is None:
        return f"{mean:.{digits}f}"
    low, high = value["ci95"]
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def lifelong_rows(results: Sequence[Mapping[str, Any]], by_group: bool) -> list[list[str]]:
    """Table rows of lifelong results: per method (all episodes), or per method and group."""
    rows = []
    for result in results:
        parts = result["groups"] if by_group else [result]
        for part in parts:
            n = str(part["episodes"] if by_group else len(result["instances"]))
            lead = ([result["method"], part["group"], str(part["vehicles"])] if by_group
                    else [result["method"], checkpoint_cell(result)])
            rows.append([*lead, n, *(significant_cell(part.get(key))
                                     for key in LIFELONG_AGGREGATES)])
    return rows


def format_lifelong_tables(results: Sequence[Mapping[str, Any]]) -> str:
    """The markdown tables of lifelong ``results`` (one suite): overall, per label over its
    seeds, then per group."""
    titles = [LIFELONG_LABELS[k] for k in LIFELONG_AGGREGATES]
    suite = results[0]["suite"] if results else "?"
    horizon = results[0].get("horizon") if results else None
    note = (f"suite {suite} (lifelong, horizon {horizon} steps): mean [95% bootstrap interval "
            "over episodes]; throughput in deliveries per step, service time in steps")
    return "\n\n".join([
        note, markdown_table(["method", "checkpoint", "episodes", *titles],
                             lifelong_rows(results, False)),
        SEED_NOTE[0].upper() + SEED_NOTE[1:] + ":",
        markdown_table(["label", "checkpoint", "seeds", "groups", *titles],
                       seed_rows(results, LIFELONG_AGGREGATES, significant_cell)),
        markdown_table(["method", "group", "vehicles", "episodes", *titles],
                       lifelong_rows(results, True)),
    ])


def lifelong_table_csv(results: Sequence[Mapping[str, Any]]) -> str:
    """One row per method and group (group ``all``: every episode), mean and interval of
    every lifelong aggregate."""
    header = ["method", "suite", "group", "world", "vehicles", "episodes"]
    for key in LIFELONG_AGGREGATES:
        header += [f"{key}_mean", f"{key}_ci95_low", f"{key}_ci95_high"]
    rows = []
    for result in results:
        parts = [{**result, "group": "all", "world": "", "vehicles": "",
                  "episodes": len(result["instances"])}, *result["groups"]]
        for part in parts:
            row: list[Any] = [result["method"], result["suite"], part["group"], part["world"],
                              part["vehicles"], part["episodes"]]
            for key in LIFELONG_AGGREGATES:
                value = part.get(key) or {"mean": None, "ci95": None}
                row += [value["mean"], *(value["ci95"] or ("", ""))]
            rows.append(["" if v is None else v for v in row])
    return csv_text(header, rows)


def plot_lifelong(results: Sequence[Mapping[str, Any]], key: str, path: Path) -> None:
    """``key`` against fleet size, a panel per world and a line per method label, to
    ``path`` (PNG) through a temporary file."""
    worlds = sorted({g["world"] for r in results for g in r["groups"]})
    fig, axes = plt.subplots(1, len(worlds), figsize=(5.5 * len(worlds) + 2, 4), dpi=100,
                             squeeze=False)
    for ax, name in zip(axes[0], worlds, strict=True):
        here = [{**r, "groups": [g for g in r["groups"] if g["world"] == name]}
                for r in results]
        for line in fleet_lines(here, key):
            ax.errorbar(np.array(line.sizes, dtype=float), line.mean,
                        yerr=np.abs(np.stack([line.low, line.high]) - line.mean),
                        color=lifelong_colour(line.label), marker="o", capsize=3, linewidth=2,
                        linestyle=lifelong_style(line.label), label=line.name)
        sizes = sorted({g["vehicles"] for r in here for g in r["groups"]})
        ax.set_xscale("log", base=2)
        ax.set_xticks(sizes, [str(k) for k in sizes])
        ax.minorticks_off()
        ax.set_xlabel("fleet size (vehicles)")
        ax.set_ylabel(LIFELONG_AXES.get(key, LIFELONG_LABELS[key]))
        ax.set_title(name, fontsize="medium")
        ax.grid(alpha=0.3)
    if axes[0][-1].lines:
        axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    suite = results[0]["suite"] if results else ""
    fig.suptitle(f"{LIFELONG_LABELS[key]} ({suite}; bars: seeds' range, or one seed's 95% "
                 "interval over episodes)", fontsize="medium")
    fig.tight_layout()
    save_figure(fig, path)


def saved_lifelong_results(out_dir: Path, suite: str) -> list[dict[str, Any]]:
    """The lifelong results of ``suite`` saved in ``out_dir/results`` (others, and files that
    are not results, are named on stderr and left out), ordered by file name."""
    results = []
    for path, result in read_results(out_dir, LIFELONG_AGGREGATES, LIFELONG_GROUP_FIELDS):
        if result.get("task") == "lifelong" and result["suite"] == suite:
            results.append(result)
        else:
            print(f"note: {path} is not a lifelong result of suite {suite!r}; left out of the "
                  "tables and plots (use one --out directory per suite)", file=sys.stderr)
    return results


def several_fleets(results: Sequence[Mapping[str, Any]]) -> bool:
    """Whether some world of ``results`` has groups of several fleet sizes (then the
    fleet-size plots are drawn)."""
    sizes: dict[str, set[int]] = {}
    for result in results:
        for group in result["groups"]:
            sizes.setdefault(group["world"], set()).add(group["vehicles"])
    return any(len(s) > 1 for s in sizes.values())


def write_lifelong_out(out_dir: Path, result: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Save a lifelong ``result`` as ``results/<method>.json`` and redraw the tables (and,
    with several fleet sizes, the plots) from every lifelong result of its suite there."""
    (out_dir / "results").mkdir(parents=True, exist_ok=True)
    write_atomic(out_dir / "results" / f"{file_stem(result['method'])}.json",
                 json.dumps(result, indent=1))
    results = saved_lifelong_results(out_dir, result["suite"])
    write_atomic(out_dir / "table.md", format_lifelong_tables(results) + "\n")
    write_atomic(out_dir / "table.csv", lifelong_table_csv(results))
    write_atomic(out_dir / "instances.csv", instances_csv(results))
    if several_fleets(results):
        for key in LIFELONG_PLOTS:
            plot_lifelong(results, key, out_dir / f"{key}_vs_fleet.png")
    return results


def lifelong_files(out_dir: Path, method: str, recorded: bool) -> list[str]:
    """What :func:`write_lifelong_out` and the recordings wrote, for the closing line."""
    names = ["table.md", "table.csv", "instances.csv"]
    names += [f"{key}_vs_fleet.png" for key in LIFELONG_PLOTS
              if (out_dir / f"{key}_vs_fleet.png").exists()]
    names += [f"results/{file_stem(method)}.json", *(["rrd/"] if recorded else [])]
    return [f"{out_dir}/{names[0]}", *names[1:]]


def write_lifelong_recordings(out_dir: Path, method: str,
                              traces: Sequence[LifelongTrace]) -> list[Path]:
    """``DIR/rrd/<method>-<group>-<seed>.rrd`` for every recorded lifelong episode
    (:func:`sdrl.reporting.viz.log_lifelong_episode`)."""
    written = []
    for trace in traces:
        path = out_dir / "rrd" / f"{file_stem(method)}-{trace.group}-{trace.seed}.rrd"
        path.parent.mkdir(parents=True, exist_ok=True)
        recording = viz.open_lifelong_recording(path)
        viz.log_lifelong_episode(recording, trace)
        viz.close_recording(recording)
        written.append(path)
    return written
