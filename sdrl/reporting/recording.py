"""A trained policy beside the planners' expert, recorded for Rerun (``python -m sdrl.replay``).

Each episode is played twice on the same instance (the env reset with the same seed): by
the checkpoint's policy (actions sampled with a torch generator seeded by the episode's
seed, as in :mod:`sdrl.evaluate`) and by the planners' expert (cargo tours planned with CBS
on the lattice, with the OMPL planners in the continuous model, replayed as env actions).
Both are recorded by :class:`TraceRecorder`, an observer fed the env's ``info`` after every
step, and logged afterwards by :mod:`sdrl.reporting.viz` (in metres) under
``world/expert/episode<k>`` and ``world/policy/episode<k>`` on one ``step`` timeline, the
episodes one after another. When the checkpoint sits in a run directory
(``RUN/checkpoints/*.pt``), the run's training curves (``metrics.csv`` and ``losses.csv``)
are logged too::

    python -m sdrl.replay runs/x/checkpoints/best.pt --episodes 3 --rrd replay.rrd
    python -m sdrl.replay runs/x/checkpoints/best.pt --rrd replay.rrd --web   # loopback only

:func:`record_training_run` is the same for a finished run directory (curves and replay).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sdrl.common.runfiles import read_losses, read_metrics
from sdrl.errors import CheckpointError, TrainConfigError
from sdrl.experts.episode import plan_episode
from sdrl.experts.spec import Planner, default_planner
from sdrl.nn.networks import Actor, sample_actions
from sdrl.reporting import viz
from sdrl.training.checkpoint import load_checkpoint
from warehouse.collide import point_segment_distance
from warehouse.env import WarehouseEnv
from warehouse.layout import Layout

COLLISION_TERMS = ("obstacle", "wall", "agent")


@dataclass(frozen=True)
class EpisodeTrace:
    """One played episode.

    Attributes:
        layout: the episode's instance (vehicle starts and cargo of this reset).
        positions: ``(T + 1, n, 2)`` vehicle centres in metres.
        cargo: ``(T + 1, k, 2)`` cargo positions in metres, ``nan`` rows once collected.
        events: ``(step, text)`` pickups and collisions.
        metrics: the env's ``info["metrics"]`` at the end (empty if the plan ran out first).
        planned: the planner's paths in metres (expert episodes only).
    """

    layout: Layout
    positions: np.ndarray
    cargo: np.ndarray
    events: tuple[tuple[int, str], ...]
    metrics: dict[str, float]
    planned: tuple[np.ndarray, ...] | None = None

    @property
    def steps(self) -> int:
        """Number of env steps played."""
        return len(self.positions) - 1


class TraceRecorder:
    """Observer of one episode: fed the reset and every step's ``info``, builds a trace."""

    def __init__(self, layout: Layout, info: dict[str, Any], continuous: bool = False):
        self.layout, self.continuous = layout, continuous
        self._cargo = np.array(layout.cargo, dtype=np.float64).reshape(-1, 2)
        self._positions = [self._metres(info["positions"])]
        self._cargo_frames = [self._cargo.copy()]
        self._events: list[tuple[int, str]] = []
        self.metrics: dict[str, float] = {}

    def _metres(self, positions: Any) -> np.ndarray:
        """Vehicle centres in metres (the lattice reports cells)."""
        points = np.asarray(positions, dtype=np.float64)
        return points.copy() if self.continuous else (points + 0.5) * self.layout.cell_size

    def observe(self, info: dict[str, Any]) -> None:
        """Record the state after a step: positions, pickups, collisions, end metrics."""
        step = len(self._positions)
        before, positions = self._positions[-1], self._metres(info["positions"])
        terms = info["reward_terms"]
        for vehicle in np.flatnonzero(terms["pick"] > 0):
            # The cargo nearest to the vehicle's move (on the lattice: the cell it entered).
            reach = point_segment_distance(self._cargo, before[vehicle], positions[vehicle])
            self._cargo[int(np.nanargmin(reach))] = np.nan
            x, y = positions[vehicle]
            self._events.append((step, f"vehicle {vehicle} picked cargo at ({x:.1f}, {y:.1f})"))
        for kind in COLLISION_TERMS:
            for vehicle in np.flatnonzero(terms[kind] < 0):
                self._events.append((step, f"vehicle {vehicle} collided ({kind})"))
        self._positions.append(positions)
        self._cargo_frames.append(self._cargo.copy())
        if "metrics" in info:
            self.metrics = {key: float(value) for key, value in info["metrics"].items()}

    def trace(self, planned: tuple[np.ndarray, ...] | None = None) -> EpisodeTrace:
        """The recorded episode."""
        return EpisodeTrace(self.layout, np.stack(self._positions), np.stack(self._cargo_frames),
                            tuple(self._events), self.metrics, planned)


def _continuous(env: WarehouseEnv) -> bool:
    return env.config.motion == "continuous"


def play_policy(actor: Actor, env: WarehouseEnv, seed: int) -> EpisodeTrace:
    """The policy's episode on the instance of ``env.reset(seed=seed)`` (sampled actions)."""
    generator = torch.Generator().manual_seed(seed)
    obs, info = env.reset(seed=seed)
    recorder = TraceRecorder(env.current_layout(), info, _continuous(env))
    actor.eval()
    done = False
    while not done:
        with torch.no_grad():
            actions = sample_actions(actor(torch.as_tensor(obs)), generator)
        obs, _, terminated, truncated, info = env.step(actions.numpy())
        recorder.observe(info)
        done = terminated or truncated
    return recorder.trace()


def play_expert(env: WarehouseEnv, seed: int, time_limit: float = 10.0,
                planner: Planner | None = None) -> EpisodeTrace | None:
    """The planners' episode on the same instance, or None if the planner found no plan
    (``planner``: the motion model's default expert planner unless given)."""
    env.reset(seed=seed)
    layout = env.current_layout()
    planned = plan_episode(env, planner or default_planner(env.config.motion), time_limit)
    if planned.actions is None:
        return None
    _, info = env.reset(seed=seed)
    recorder = TraceRecorder(layout, info, _continuous(env))
    for joint in planned.actions:
        _, _, terminated, truncated, info = env.step(joint)
        recorder.observe(info)
        if terminated or truncated:
            break
    return recorder.trace(planned.paths)


def log_pairs(recording: Any, pairs: list[tuple[EpisodeTrace | None, EpisodeTrace]]) -> None:
    """Log (expert, policy) episodes one after another on the ``step`` timeline."""
    viz.log_layout(recording, pairs[0][1].layout)
    start = 0
    for k, (expert, policy) in enumerate(pairs):
        end = start + max(policy.steps, expert.steps if expert else 0) + 1
        clear_at = end if k + 1 < len(pairs) else None
        for tree, trace in (("expert", expert), ("policy", policy)):
            if trace is not None:
                viz.log_episode(recording, trace.layout, trace.positions, trace.cargo, tree=tree,
                                episode=k, events=trace.events, planned=trace.planned,
                                start=start, clear_at=clear_at)
        start = end


def record_replay(
    checkpoint: Path, rrd_path: Path, episodes: int = 3, seed: int | None = None
) -> list[tuple[EpisodeTrace | None, EpisodeTrace]]:
    """Write ``rrd_path``: the replayed episodes and the curves of the checkpoint's run (its
    metrics and losses, when the checkpoint sits in a run directory).

    Args:
        checkpoint: a checkpoint written by ``python -m sdrl.train``.
        rrd_path: the recording to write.
        episodes: episodes to play, on env seeds ``seed, seed + 1, ...``.
        seed: first env seed (default: the run's evaluation seed).

    Returns:
        The (expert, policy) traces of each episode (expert None where the planner failed).

    Raises:
        CheckpointError: the checkpoint is missing or unreadable.
        TrainConfigError: ``episodes`` is below 1.
    """
    if episodes < 1:
        raise TrainConfigError(f"--episodes must be >= 1, got {episodes}")
    if seed is not None and seed < 0:
        raise TrainConfigError(f"--seed must be >= 0 (env reset seeds are), got {seed}")
    saved = load_checkpoint(checkpoint)
    config, actor, env = saved.config, saved.actor(), saved.config.env.make()
    first = config.eval.seed if seed is None else seed
    pairs = [(play_expert(env, s), play_policy(actor, env, s))
             for s in range(first, first + episodes)]
    run_dir = checkpoint.parent.parent
    metrics, (loss_keys, losses) = read_metrics(run_dir), read_losses(run_dir)
    run = (config.env.name, config.label, config.seed)
    recording = viz.open_recording(rrd_path, [run] if metrics or losses else [],
                                   loss_keys=loss_keys)
    log_pairs(recording, pairs)
    viz.log_curves(recording, *run, metrics)
    viz.log_curves(recording, *run, losses, loss_keys)
    viz.close_recording(recording)
    return pairs


def record_training_run(run_dir: str | Path, rrd_path: str | Path, episodes: int = 1) -> Path:
    """Log a finished run (its curves and a replay of its best policy beside the expert).

    Args:
        run_dir: a run directory of ``python -m sdrl.train`` (with ``checkpoints/best.pt``).
        rrd_path: the recording to write.
        episodes: evaluation instances to replay.

    Returns:
        ``rrd_path`` as a path.
    """
    run_dir, rrd_path = Path(run_dir), Path(rrd_path)
    checkpoint = run_dir / "checkpoints" / "best.pt"
    if not checkpoint.is_file():
        raise CheckpointError(f"{run_dir} has no checkpoints/best.pt; is it a finished run?")
    record_replay(checkpoint, rrd_path, episodes)
    return rrd_path
