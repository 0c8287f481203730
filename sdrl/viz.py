"""Rerun logging: the scene, episodes (expert beside policy) and training curves.

This is the only module that imports rerun. Entity paths:

* ``world/map/...``: the layout, logged once as static (walls, obstacles, blocked cells).
* ``world/<tree>/episode<k>/{vehicles,trails,cargo,events}``: an episode on the ``step``
  timeline, with ``<tree>`` ``expert`` (the planner) or ``policy`` (the learned policy).
* ``curves/<scenario>/<algo>/seed<k>/<metric>``: scalars on the ``global_step`` timeline.

Nothing is written unless a recording is opened with :func:`open_recording`.
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from warehouse.geometry import FREE, occupancy_grid, wall_boxes
from warehouse.layout import Layout

CURVE_METRICS = ("return", "steps", "completion_rate", "collisions")
"""The paper's four metrics, logged for every run."""
VEHICLE_COLOURS = np.array(
    [(40, 170, 80), (40, 110, 200), (220, 120, 30), (170, 60, 170), (200, 50, 50)], dtype=np.uint8
)
CARGO_COLOUR = (215, 170, 30)
TREE_COLOURS = {"expert": (30, 120, 255), "policy": (255, 140, 0)}
ALGO_COLOURS = {
    "sdrl": (220, 40, 40), "ppo": (40, 110, 220), "gail": (40, 170, 70), "bc": (150, 70, 200),
    "sac": (230, 150, 20), "sdrl-cold": (120, 30, 30),
}
"""Line colour of each algorithm's curves (figures and Rerun alike)."""
OTHER_COLOUR = (110, 110, 110)


def close_recording(recording: rr.RecordingStream) -> None:
    """Flush a recording and finish its file (the ``.rrd`` footer is written on disconnect)."""
    recording.flush()
    recording.disconnect()


def algo_colour(algo: str) -> tuple[int, int, int]:
    """The fixed colour of an algorithm's curves (grey for unknown names)."""
    return ALGO_COLOURS.get(algo, OTHER_COLOUR)


CurveRun = tuple[str, str, int]
"""``(scenario, algo, seed)`` of a run whose curves a recording holds."""


def open_recording(
    path: str | Path,
    curve_runs: Sequence[CurveRun] = (),
    timeline: str = "step",
    application_id: str = "sdrl-warehouse",
) -> rr.RecordingStream:
    """A recording that streams to the ``.rrd`` file at ``path`` (parents created).

    Args:
        path: the ``.rrd`` file.
        curve_runs: the runs whose curves will be logged (they fill the curve panels).
        timeline: the timeline the viewer opens on (``step`` for episodes, ``global_step``
            for curves; the viewer switches between them).
        application_id: the Rerun application id.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recording = rr.RecordingStream(application_id)
    recording.save(path, default_blueprint=default_blueprint(curve_runs, timeline))
    return recording


def default_blueprint(curve_runs: Sequence[CurveRun] = (), timeline: str = "step") -> rrb.Blueprint:
    """The expert's and the policy's map views stacked, beside the four curve panels.

    A time series view plots against the active timeline, so the map views fill on
    ``step`` and the curve panels on ``global_step``.
    """
    maps = rrb.Vertical(*[
        rrb.Spatial2DView(name=tree, origin="world",
                          contents=["world/map/**", f"world/{tree}/**"])
        for tree in TREE_COLOURS
    ])
    curves = rrb.Grid(*[
        rrb.TimeSeriesView(
            name=metric, origin="curves",
            contents=[curve_path(*run, metric) for run in curve_runs] or "$origin/**")
        for metric in CURVE_METRICS
    ])
    return rrb.Blueprint(
        rrb.Horizontal(maps, curves, column_shares=[1, 1]),
        rrb.TimePanel(timeline=timeline),
        collapse_panels=True,
    )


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
        recording.set_time("step", sequence=start)
        recording.log(f"{base}/plan", rr.LineStrips2D(
            [np.asarray(p)[:, :2] for p in planned], colors=(150, 190, 255), radii=0.05,
            draw_order=3.0))
    by_step: dict[int, list[str]] = {}
    for step, text in events:
        by_step.setdefault(step, []).append(text)
    for t in range(len(positions)):
        recording.set_time("step", sequence=start + t)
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
        recording.set_time("step", sequence=clear_at)
        recording.log(base, rr.Clear(recursive=True))


def curve_path(scenario: str, algo: str, seed: int, metric: str) -> str:
    """``curves/<scenario>/<algo>/seed<k>/<metric>``."""
    return f"curves/{scenario}/{algo}/seed{seed}/{metric}"


def log_curves(
    recording: rr.RecordingStream,
    scenario: str,
    algo: str,
    seed: int,
    rows: Sequence[Mapping[str, float]],
) -> None:
    """Episode metrics (rows of ``metrics.csv``) as scalars on the ``global_step`` timeline."""
    if not rows:
        return
    steps = np.array([int(r["global_step"]) for r in rows])
    for metric in CURVE_METRICS:
        recording.log(curve_path(scenario, algo, seed, metric), rr.SeriesLines(
            colors=algo_colour(algo), widths=2.0, names=f"{algo} seed{seed}"), static=True)
        values = np.array([float(r[metric]) for r in rows])
        recording.send_columns(
            curve_path(scenario, algo, seed, metric),
            indexes=[rr.TimeColumn("global_step", sequence=steps)],
            columns=rr.Scalars.columns(scalars=values),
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
