"""The checkpoint schema, in one place: what ``latest.pt`` and ``best.pt`` hold.

A checkpoint is a dict of tensors and JSON-able values, so it loads with
``torch.load(..., weights_only=True)`` and no pickled code runs:

=============== ===============================================================
``format``      :data:`CHECKPOINT_FORMAT`
``config``      the :class:`~sdrl.config.TrainConfig` as a dict (``to_dict``)
``global_step`` env steps trained
``policy``      the actor (:meth:`~sdrl.algos.nets.Actor.payload`)
``progress``    the run directory's bookkeeping (:class:`RunProgress`)
``learner``     the learner's state, its iteration and both generators (latest only)
``env``         the vector env's engine snapshot, arrays as tensors (latest only)
=============== ===============================================================

``best.pt`` is the policy for evaluation: no learner or env state.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sdrl.algos.nets import Actor
from sdrl.config import TrainConfig, from_dict, to_dict
from sdrl.errors import CheckpointError
from warehouse.errors import WarehouseError
from warehouse.vector import WarehouseVectorEnv

CHECKPOINT_FORMAT = 2
"""Version of the schema (2: the run's bookkeeping under ``progress``)."""


@dataclass(frozen=True)
class RunProgress:
    """What the run directory needs to continue its files exactly.

    Attributes:
        metrics_rows: rows of metrics.csv covered by the checkpoint.
        losses_rows: rows of losses.csv covered by the checkpoint.
        elapsed: training seconds so far, over every session of the run.
        recent: the recent (completion, return) window, oldest first.
        best_score: the best recent (completion, return) so far.
    """

    metrics_rows: int = 0
    losses_rows: int = 0
    elapsed: float = 0.0
    recent: tuple[tuple[float, float], ...] = ()
    best_score: tuple[float, float] = (-float("inf"), -float("inf"))


@dataclass(frozen=True)
class Checkpoint:
    """One checkpoint (see the module doc for the on-disk keys)."""

    config: TrainConfig
    global_step: int
    policy: dict[str, Any]
    progress: RunProgress
    learner: dict[str, Any] | None = None
    env: dict[str, Any] | None = None

    def actor(self) -> Actor:
        """The trained policy."""
        return Actor.from_payload(self.policy)

    def for_evaluation(self) -> Checkpoint:
        """The checkpoint without the learner and env state (``best.pt``)."""
        return replace(self, learner=None, env=None)

    def to_state(self) -> dict[str, Any]:
        progress = asdict(self.progress)
        progress["recent"] = [list(x) for x in self.progress.recent]
        progress["best_score"] = list(self.progress.best_score)
        state = {"format": CHECKPOINT_FORMAT, "config": to_dict(self.config),
                 "global_step": self.global_step, "policy": self.policy, "progress": progress}
        if self.learner is not None:
            state["learner"] = self.learner
        if self.env is not None:
            state["env"] = self.env
        return state

    @classmethod
    def from_state(cls, state: dict[str, Any], path: Path) -> Checkpoint:
        try:
            progress = dict(state["progress"])
            progress["recent"] = tuple(tuple(x) for x in progress["recent"])
            progress["best_score"] = tuple(progress["best_score"])
            return cls(config=from_dict(TrainConfig, state["config"]),
                       global_step=int(state["global_step"]), policy=state["policy"],
                       progress=RunProgress(**progress), learner=state.get("learner"),
                       env=state.get("env"))
        except (KeyError, TypeError) as exc:
            raise CheckpointError(f"{path} is a damaged checkpoint ({exc})") from None


def save_checkpoint(checkpoint: Checkpoint, path: Path) -> None:
    """Write ``checkpoint`` to ``path`` atomically (temporary file, fsync, rename)."""
    temp = path.with_name(path.name + ".tmp")
    torch.save(checkpoint.to_state(), temp)
    with temp.open("rb") as handle:
        os.fsync(handle.fileno())
    os.replace(temp, path)


def load_checkpoint(path: Path) -> Checkpoint:
    """A checkpoint's contents (``weights_only``), or a :class:`CheckpointError`."""
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a damaged or foreign file
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not an sdrl checkpoint (format {CHECKPOINT_FORMAT})")
    return Checkpoint.from_state(state, path)


def env_snapshot(envs: WarehouseVectorEnv) -> dict[str, Any]:
    """The engine's snapshot with its arrays as tensors (checkpoints hold no numpy)."""
    snapshot = envs.snapshot()
    return {**snapshot, "arrays": {name: torch.from_numpy(np.array(value))
                                   for name, value in snapshot["arrays"].items()}}


def restore_env(envs: WarehouseVectorEnv, state: dict[str, Any]) -> np.ndarray:
    """Restore a snapshot taken by :func:`env_snapshot`; returns the current observations."""
    arrays = {name: tensor.numpy() for name, tensor in state["arrays"].items()}
    try:
        envs.restore({**state, "arrays": arrays})
    except WarehouseError as exc:
        raise CheckpointError(f"the checkpoint's env does not fit this run: {exc}") from None
    return envs.core.observe()


def numpy_rng_state(rng: np.random.Generator) -> str:
    """A generator's state as JSON (checkpoints hold no pickled objects)."""
    return json.dumps(rng.bit_generator.state)


def set_numpy_rng_state(rng: np.random.Generator, state: str) -> None:
    rng.bit_generator.state = json.loads(state)
