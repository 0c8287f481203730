"""Rerun logging: the scene, episodes (expert beside policy) and training curves.

This is the only module that imports rerun. Entity paths:

* ``world/map/...``: the layout, logged once as static (walls, obstacles, blocked cells).
* ``world/<tree>/episode<k>/{vehicles,trails,cargo,events}``: an episode on the ``step``
  timeline, with ``<tree>`` ``expert`` (the planner) or ``policy`` (the learned policy).
* lifelong episodes (``--task lifelong`` of the benchmark, :func:`log_lifelong_episode`):
  ``world/vehicles``, ``world/items``, ``world/congestion``, ``stats/{deliveries,throughput}``
  and ``congestion/{waits,visits}``.
* ``curves/<scenario>/<algo>/seed<k>/<key>``: scalars on the ``global_step`` timeline, the
  four episode metrics of ``metrics.csv`` and the ``losses.csv`` columns (``losses/...``,
  ``charts/...``) beside them.

A view plots against the one active timeline (Rerun has no per-view timeline), so the
default blueprint holds what the recording holds: a replay opens on ``step`` with the map
views and its event log, the curves in tabs of their own; a curves-only recording opens on
``global_step`` with the curve panels. Nothing is written unless a recording is opened with
:func:`open_recording`.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from sdrl.training.registry import label_colour
from warehouse.extras import absent_module
from warehouse.geometry import FREE, occupancy_grid, wall_boxes
from warehouse.layout import Layout

try:
    import rerun as rr
    import rerun.blueprint as rrb
except ModuleNotFoundError:  # the 'viewer' extra: sdrl runs without it, recordings refuse
    rr = rrb = absent_module("viewer", "a Rerun recording")

CURVE_METRICS = ("return", "steps", "completion_rate", "collisions")
"""The paper's four metrics, logged for every run."""
VEHICLE_COLOURS = np.array(
    [(40, 170, 80), (40, 110, 200), (220, 120, 30), (170, 60, 170), (200, 50, 50)], dtype=np.uint8
)
CARGO_COLOUR = (215, 170, 30)
TREE_COLOURS = {"expert": (30, 120, 255), "policy": (255, 140, 0)}


def close_recording(recording: rr.RecordingStream) -> None:
    """Flush a recording and finish its file (the ``.rrd`` footer is written on disconnect)."""
    recording.flush()
    recording.disconnect()


def algo_colour(label: str) -> tuple[int, int, int]:
    """The fixed colour of a run label's curves (its learner's entry in
    :mod:`sdrl.training.registry`; grey for unknown names)."""
    return label_colour(label)


CurveRun = tuple[str, str, int]
"""``(scenario, algo, seed)`` of a run whose curves a recording holds."""
Timeline = Literal["step", "global_step"]
"""The two timelines: episodes play on ``step``, curves are drawn on ``global_step``."""
EPISODE_TIMELINE: Timeline = "step"
CURVE_TIMELINE: Timeline = "global_step"


def open_recording(
    path: str | Path,
    curve_runs: Sequence[CurveRun] = (),
    timeline: Timeline = EPISODE_TIMELINE,
    application_id: str = "sdrl-warehouse",
    loss_keys: Sequence[str] = (),
) -> rr.RecordingStream:
    """A recording that streams to the ``.rrd`` file at ``path`` (parents created).

    Args:
        path: the ``.rrd`` file.
        curve_runs: the runs whose curves will be logged (no curve panels without any).
        timeline: ``step`` for a replay (episodes, with any curves in tabs beside them) or
            ``global_step`` for curves alone; the viewer opens on it.
        application_id: the Rerun application id.
        loss_keys: the ``losses.csv`` columns that will be logged for ``curve_runs``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recording = rr.RecordingStream(application_id)
    recording.save(path, default_blueprint=default_blueprint(curve_runs, timeline, loss_keys))
    return recording


def _curve_panels(name: str, keys: Sequence[str], curve_runs: Sequence[CurveRun]) -> rrb.Grid:
    """One time series view per key, each plotting that key of every run."""
    return rrb.Grid(*[
        rrb.TimeSeriesView(name=key, origin="curves",
                           contents=[curve_path(*run, key) for run in curve_runs])
        for key in keys
    ], name=name)


def default_blueprint(
    curve_runs: Sequence[CurveRun] = (), timeline: Timeline = EPISODE_TIMELINE,
    loss_keys: Sequence[str] = (),
) -> rrb.Blueprint:
    """The views of what a recording holds, opening on ``timeline``.

    ``step`` (a replay): the expert's and the policy's map views stacked, beside a tab of the
    episodes' event log and, when curves are logged, tabs of the metric and loss panels
    (named with their timeline: they fill once the viewer switches to ``global_step``).
    ``global_step``: the four metric panels, and a tab of loss panels when there are losses.
    """
    curves: list[rrb.Container] = []
    if curve_runs:
        curves.append(_curve_panels(f"metrics ({CURVE_TIMELINE})", CURVE_METRICS, curve_runs))
        if loss_keys:
            curves.append(_curve_panels(f"losses ({CURVE_TIMELINE})", loss_keys, curve_runs))
    if timeline == CURVE_TIMELINE:
        if not curves:
            raise ValueError("a global_step recording holds curves: give curve_runs")
        root: rrb.Container = curves[0] if len(curves) == 1 else rrb.Tabs(*curves)
    else:
        maps = rrb.Vertical(*[
            rrb.Spatial2DView(name=tree, origin="world",
                              contents=["world/map/**", f"world/{tree}/**"])
            for tree in TREE_COLOURS
        ])
        events = rrb.TextLogView(name="events", origin="world")
        root = rrb.Horizontal(maps, rrb.Tabs(events, *curves, active_tab=0), column_shares=[1, 1])
    return rrb.Blueprint(root, rrb.TimePanel(timeline=timeline), collapse_panels=True)


def _polygon(corners: np.ndarray) -> np.ndarray:
    return np.vstack([corners, corners[:1]])


def log_layout(recording: rr.RecordingStream, layout: Layout, root: str = "world/map") -> None:
    """The static scene: blocked cells, obstacle outlines, walls and the world border."""
    grid = occupancy_grid(layout)
    rows, cols = np.nonzero(grid != FREE)
    cs = layout.cell_size
    recording.log(
        f"{root}/blocked",
        rr.Boxes2D(centers=np.stack([(cols + 0.5) * cs, (rows + 0.5) * cs], axis=1),
                   half_sizes=np.full((len(rows), 2), cs / 2), colors=(170, 170, 180, 120),
                   draw_order=1.0),
        static=True,
    )
    recording.log(
        f"{root}/obstacles",
        rr.LineStrips2D([_polygon(b.corners()) for b in layout.obstacles], colors=(60, 60, 70),
                        radii=0.04, draw_order=2.0),
        static=True,
    )
    recording.log(
        f"{root}/walls",
        rr.LineStrips2D([_polygon(b.corners()) for b in wall_boxes(layout)],
                        colors=(120, 90, 60), radii=0.04, draw_order=2.0),
        static=True,
    )


def log_episode(
    recording: rr.RecordingStream,
    layout: Layout,
    positions: np.ndarray,
    cargo: np.ndarray,
    *,
    tree: str,
    episode: int,
    events: Sequence[tuple[int, str]] = (),
    planned: Sequence[np.ndarray] | None = None,
    start: int = 0,
    clear_at: int | None = None,
) -> None:
    """One episode on the ``step`` timeline under ``world/<tree>/episode<k>``.

    Episodes played one after another start at ``start`` and are cleared at ``clear_at``
    (where the next one begins), so the views show one episode at a time.

    Args:
        positions: ``(T + 1, n, 2)`` centres of every vehicle at every step, metres.
        cargo: ``(T + 1, k, 2)`` cargo positions in metres, ``nan`` rows once collected.
        tree: ``expert`` or ``policy``.
        episode: index used in the entity path.
        events: ``(step, text)`` pairs (pickups, collisions) logged as text.
        planned: the planner's paths, drawn from ``start`` on (expert tree).
        start: the ``step`` time of the episode's first state.
        clear_at: the ``step`` time at which the episode is removed from the view.
    """
    base = f"world/{tree}/episode{episode}"
    n = positions.shape[1]
    colours = VEHICLE_COLOURS[np.arange(n) % len(VEHICLE_COLOURS)]
    if planned is not None:
        recording.set_time(EPISODE_TIMELINE, sequence=start)
        recording.log(f"{base}/plan", rr.LineStrips2D(
            [np.asarray(p)[:, :2] for p in planned], colors=(150, 190, 255), radii=0.05,
            draw_order=3.0))
    by_step: dict[int, list[str]] = {}
    for step, text in events:
        by_step.setdefault(step, []).append(text)
    for t in range(len(positions)):
        recording.set_time(EPISODE_TIMELINE, sequence=start + t)
        here = positions[t]
        recording.log(f"{base}/vehicles", rr.Points2D(
            here, radii=layout.vehicle_radius, colors=colours,
            labels=[f"{tree} {i}" for i in range(n)], draw_order=5.0))
        recording.log(f"{base}/trails", rr.LineStrips2D(
            [positions[: t + 1, i] for i in range(n)],
            colors=TREE_COLOURS[tree], radii=0.06, draw_order=4.0))
        left = cargo[t][~np.isnan(cargo[t]).any(axis=1)]
        recording.log(f"{base}/cargo", rr.Points2D(
            left, radii=0.2 * layout.cell_size, colors=CARGO_COLOUR,
            draw_order=4.5))
        for text in by_step.get(t, ()):
            recording.log(f"{base}/events", rr.TextLog(text))
    if clear_at is not None:
        recording.set_time(EPISODE_TIMELINE, sequence=clear_at)
        recording.log(base, rr.Clear(recursive=True))


def curve_path(scenario: str, algo: str, seed: int, key: str) -> str:
    """``curves/<scenario>/<algo>/seed<k>/<key>`` (a loss key such as ``losses/entropy``
    nests one level deeper)."""
    return f"curves/{scenario}/{algo}/seed{seed}/{key}"


def log_curves(
    recording: rr.RecordingStream,
    scenario: str,
    algo: str,
    seed: int,
    rows: Sequence[Mapping[str, float]],
    keys: Sequence[str] = CURVE_METRICS,
) -> None:
    """Columns of CSV rows as scalars on the ``global_step`` timeline, one entity per key.

    Args:
        rows: rows of ``metrics.csv`` or ``losses.csv``, with ``global_step``; a row without
            a key, or with NaN there, has no point on that key's curve.
        keys: the columns to draw (default: the four episode metrics).
    """
    for key in keys:
        points = [r for r in rows if not math.isnan(r.get(key, math.nan))]
        if not points:
            continue
        path = curve_path(scenario, algo, seed, key)
        recording.log(path, rr.SeriesLines(colors=algo_colour(algo), widths=2.0,
                                           names=f"{algo} seed{seed}"), static=True)
        recording.send_columns(
            path,
            indexes=[rr.TimeColumn(CURVE_TIMELINE,
                                   sequence=np.array([int(r["global_step"]) for r in points]))],
            columns=rr.Scalars.columns(scalars=np.array([float(r[key]) for r in points])),
        )


_CHUNK_LINE = re.compile(r"^Chunk\(.*?\) with (\d+) rows .*? - (/\S*) - data columns: \[(.*)\]$")


def rrd_contents(path: str | Path) -> dict[str, dict[str, int]]:
    """Entity path to archetype to logged rows in an ``.rrd`` file (via ``rerun rrd print``).

    Rows of a component count once per time point (a static log is one row).
    """
    rerun = Path(sys.executable).with_name("rerun")
    printed = subprocess.run([str(rerun) if rerun.exists() else "rerun", "rrd", "print",
                              str(path)], capture_output=True, text=True, check=True).stdout
    contents: dict[str, dict[str, int]] = {}
    for line in printed.splitlines():
        match = _CHUNK_LINE.match(line)
        if match is None:
            continue
        rows, entity, columns = int(match[1]), match[2], match[3].split()
        archetypes = contents.setdefault(entity, {})
        for archetype in {column.split(":")[0] for column in columns}:
            archetypes[archetype] = archetypes.get(archetype, 0) + rows
    return contents


# ---------------------------------------------------------------------- lifelong episodes
VEHICLE_STATE_COLOURS = np.array([(40, 170, 80), (235, 120, 20)], dtype=np.uint8)
"""A lifelong recording's vehicles: free, carrying."""


@dataclass(frozen=True)
class LifelongTrace:
    """One recorded episode.

    Attributes:
        group: the group's name.
        seed: the env seed.
        layout: the layout.
        cells: ``(T + 1, K, 2)`` ``(col, row)`` of every vehicle at every step.
        carrying: ``(T + 1, K)`` whether each vehicle carries an item.
        items: ``T + 1`` arrays ``(m, 2)``: the cells of the waiting items.
        deliveries: ``(T + 1,)`` deliveries so far.
        visits: ``(rows, cols)`` vehicle-steps spent on each cell after a step.
        waits: ``(rows, cols)`` steps in which a vehicle with a task stayed on the cell.
    """

    group: str
    seed: int
    layout: Layout
    cells: np.ndarray
    carrying: np.ndarray
    items: list[np.ndarray]
    deliveries: np.ndarray
    visits: np.ndarray
    waits: np.ndarray


def lifelong_blueprint() -> rrb.Blueprint:
    """The map with the vehicles and items beside the throughput curves and the two
    congestion heat maps, on the ``step`` timeline."""
    side = rrb.Vertical(
        rrb.TimeSeriesView(name="deliveries and throughput", origin="stats"),
        rrb.Tabs(rrb.TensorView(name="waits per cell", origin="congestion/waits"),
                 rrb.TensorView(name="visits per cell", origin="congestion/visits")),
    )
    root = rrb.Horizontal(rrb.Spatial2DView(name="warehouse", origin="world"), side,
                          column_shares=[3, 2])
    return rrb.Blueprint(root, rrb.TimePanel(timeline=EPISODE_TIMELINE),
                         collapse_panels=True)


def log_lifelong_episode(recording: rr.RecordingStream, trace: LifelongTrace) -> None:
    """One lifelong episode: ``world/vehicles`` (green free, orange carrying) and
    ``world/items`` (waiting items) per step, ``stats/deliveries`` (cumulative) and
    ``stats/throughput`` (deliveries so far per step) as time series, and the congestion
    heat maps ``congestion/waits`` and ``congestion/visits`` (tensors, rows x cols; the waits
    also drawn over the map as ``world/congestion``)."""
    layout = trace.layout
    log_layout(recording, layout)
    size = layout.cell_size
    centres = (trace.cells + 0.5) * size
    for t in range(len(centres)):
        recording.set_time(EPISODE_TIMELINE, sequence=t)
        recording.log("world/vehicles", rr.Points2D(
            centres[t], radii=layout.vehicle_radius,
            colors=VEHICLE_STATE_COLOURS[trace.carrying[t].astype(np.int64)], draw_order=5.0))
        recording.log("world/items", rr.Points2D(
            (trace.items[t] + 0.5) * size, radii=0.2 * size, colors=CARGO_COLOUR,
            draw_order=4.5))
    steps = np.arange(len(trace.deliveries))
    running = trace.deliveries / np.maximum(steps, 1)
    for name, values in (("deliveries", trace.deliveries), ("throughput", running)):
        recording.log(f"stats/{name}", rr.SeriesLines(names=name, widths=2.0), static=True)
        recording.send_columns(
            f"stats/{name}", indexes=[rr.TimeColumn(EPISODE_TIMELINE, sequence=steps)],
            columns=rr.Scalars.columns(scalars=values.astype(np.float64)))
    for name in ("waits", "visits"):
        recording.log(f"congestion/{name}", rr.Tensor(getattr(trace, name).astype(np.float32),
                                                      dim_names=("row", "col")), static=True)
    peak = max(int(trace.waits.max()), 1)
    heat = np.zeros((*trace.waits.shape, 4), dtype=np.uint8)
    heat[..., 0] = 255
    heat[..., 3] = np.round(200 * trace.waits / peak).astype(np.uint8)
    recording.log("world/congestion", rr.Transform3D(scale=size), static=True)
    recording.log("world/congestion", rr.Image(heat, color_model="RGBA", draw_order=3.0),
                  static=True)


def open_lifelong_recording(path: str | Path) -> rr.RecordingStream:
    """A recording to the ``.rrd`` at ``path`` (parents created) with the lifelong
    blueprint."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recording = rr.RecordingStream("sdrl-warehouse")
    recording.save(path, default_blueprint=lifelong_blueprint())
    return recording
