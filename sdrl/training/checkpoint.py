"""The checkpoint schema, in one place: what ``latest.pt`` and ``best.pt`` hold.

A checkpoint is a dict of tensors and JSON-able values, so it loads with
``torch.load(..., weights_only=True)`` and no pickled code runs:

=============== ===============================================================
``format``      :data:`CHECKPOINT_FORMAT`
``config``      the :class:`~sdrl.training.config.TrainConfig` as a dict (``to_dict``)
``global_step`` env steps trained
``policy``      the actor (:meth:`~sdrl.nn.networks.Actor.payload`)
``progress``    the run directory's bookkeeping (:class:`RunProgress`)
``learner``     the learner's state, its iteration and both generators (latest only)
``env``         the vector env's engine snapshot, arrays as tensors (latest only)
``digest``      SHA-256 of everything above (:func:`state_digest`)
=============== ===============================================================

``best.pt`` is the policy for evaluation: no learner or env state. ``torch.load`` checks no
CRC, so a flipped byte in a tensor would load as a silently wrong weight; the digest finds
it. A loaded checkpoint is checked before anything uses it: the keys above
(:func:`load_checkpoint`), the policy's sizes, shapes, dtypes and finite weights
(:meth:`Checkpoint.actor`) and, for a resume, everything the run restores
(:func:`check_resumable`).
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sdrl.common.runfiles import disk_errors
from sdrl.errors import CheckpointError
from sdrl.nn.networks import Actor
from sdrl.training.config import TrainConfig, from_dict, to_dict
from warehouse.actions import NUM_ACTIONS
from warehouse.atomic import atomic_path
from warehouse.errors import WarehouseError
from warehouse.vector import WarehouseVectorEnv

CHECKPOINT_FORMAT = 2
"""Version of the schema (2: the run's bookkeeping under ``progress``)."""
REQUIRED_KEYS = ("config", "global_step", "policy", "progress")
"""Keys of every checkpoint."""
LEARNER_KEYS = ("algorithm", "iteration", "torch_rng", "numpy_rng")
"""Keys of ``learner``: the algorithm's state, the next iteration and both generators."""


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
    source: Path | None = field(default=None, compare=False)
    """The file it was loaded from (for messages)."""

    @property
    def where(self) -> str:
        return str(self.source) if self.source is not None else "the checkpoint"

    def actor(self) -> Actor:
        """The trained policy.

        Raises:
            CheckpointError: the weights do not fit the network the payload describes (in
                number, shape or dtype), or are not finite.
        """
        bad = non_finite(self.policy.get("state"))
        if bad is not None:
            raise CheckpointError(f"{self.where} has non-finite policy weights ({bad}): the run "
                                  "diverged or the file is damaged; use another checkpoint")
        try:
            self._check_policy_size()
            actor = Actor.from_payload(self.policy)
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
            raise CheckpointError(f"{self.where}: the policy does not fit its network "
                                  f"({one_line(exc)}); the file is damaged or not sdrl's"
                                  ) from None
        # load_state_dict casts silently: a float64, float16 or integer tensor would load
        for name, held in actor.state_dict().items():
            dtype = self.policy["state"][name].dtype
            if dtype != held.dtype:
                raise CheckpointError(f"{self.where}: policy tensor {name} is {dtype}, the "
                                      f"network holds {held.dtype}; the file is damaged or "
                                      "not sdrl's")
        return actor

    def _check_policy_size(self) -> None:
        """The network the payload's sizes describe has exactly as many weights as it holds,
        so that building it allocates no more than the file already did."""
        widths = [int(self.policy["obs_dim"]),
                  *(int(size) for size in self.policy["hidden_sizes"]), NUM_ACTIONS]
        described = sum((a + 1) * b for a, b in zip(widths, widths[1:], strict=False))
        held = sum(t.numel() for t in self.policy["state"].values()
                   if isinstance(t, torch.Tensor))
        if min(widths) < 1 or described != held:
            raise ValueError(f"obs_dim and hidden_sizes describe {described:,} weights, the "
                             f"state holds {held:,}")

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
            progress["recent"] = tuple((float(c), float(r)) for c, r in progress["recent"])
            progress["best_score"] = tuple(float(x) for x in progress["best_score"])
            counts = {key: int(progress[key]) for key in ("metrics_rows", "losses_rows")}
            checkpoint = cls(config=from_dict(TrainConfig, state["config"]),
                             global_step=int(state["global_step"]), policy=state["policy"],
                             progress=RunProgress(**{**progress, **counts}),
                             learner=state.get("learner"), env=state.get("env"), source=path)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise CheckpointError(f"{path} is a damaged checkpoint ({one_line(exc)})") from None
        if min(checkpoint.global_step, *counts.values()) < 0:
            raise CheckpointError(f"{path} is a damaged checkpoint (negative step or row count)")
        return checkpoint


def save_checkpoint(checkpoint: Checkpoint, path: Path) -> None:
    """Write ``checkpoint`` to ``path`` atomically (:func:`warehouse.atomic.atomic_path`).

    Raises:
        SdrlError: the disk is full or unwritable, naming ``path``.
    """
    state = checkpoint.to_state()
    # Into a file of ours: given a path, torch.save reports a full disk as an unexplained
    # RuntimeError of its zip writer, given a file object as the OSError it is.
    with disk_errors(path), atomic_path(path) as temp, temp.open("wb") as handle:
        torch.save({**state, "digest": state_digest(state)}, handle)


def _load_problem(exc: BaseException) -> str:
    """What ``torch.load`` refused, on one line: of a weights-only refusal (a paragraph of
    advice around it) only the unpickler's reason."""
    text = " ".join(str(exc).split())
    _, refused, reason = text.partition("WeightsUnpickler error: ")
    if refused:
        reason = reason.split(" Check the documentation")[0].split(" Please use")[0]
        text = f"not loadable with weights_only=True ({reason.strip().rstrip('.')})"
    return text if len(text) <= 300 else text[:297] + "..."


def load_checkpoint(path: Path) -> Checkpoint:
    """A checkpoint's contents (``weights_only``), or a :class:`CheckpointError`."""
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        with warnings.catch_warnings():  # e.g. a foreign pickle protocol: the error says enough
            warnings.simplefilter("ignore")
            state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a damaged or foreign file
        raise CheckpointError(f"cannot read checkpoint {path}: {_load_problem(exc)}") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not an sdrl checkpoint (format {CHECKPOINT_FORMAT})")
    missing = [key for key in REQUIRED_KEYS if key not in state]
    if missing:
        raise CheckpointError(f"{path} is a damaged checkpoint (no {', '.join(missing)}); "
                              "use another checkpoint of the run")
    wrong = [key for key in ("config", "policy", "progress", "learner", "env")
             if key in state and not isinstance(state[key], dict)]
    if wrong:
        raise CheckpointError(f"{path} is a damaged checkpoint ({wrong[0]} is not a dict); "
                              "use another checkpoint of the run")
    digest = state.pop("digest", None)  # checkpoints from before the digest have none
    if digest is not None and digest != state_digest(state):
        raise CheckpointError(f"{path} is damaged (its contents do not match their SHA-256 "
                              "digest); use another checkpoint of the run")
    return Checkpoint.from_state(state, path)


def check_resumable(checkpoint: Checkpoint, load_learner: Callable[[dict[str, Any]], None],
                    envs: WarehouseVectorEnv) -> None:
    """Restore everything a resume restores from ``checkpoint`` (policy, learner, generators,
    envs), so that a checkpoint that does not fit fails before the run's files are touched.

    ``load_learner`` (the learner's ``load_state_dict``) and ``envs`` receive the state; the
    loop restores the same state again when it starts.

    Raises:
        CheckpointError: naming what is missing or does not fit.
    """
    where, learner = checkpoint.where, checkpoint.learner or {}
    checkpoint.actor()
    missing = [key for key in LEARNER_KEYS if key not in learner]
    if missing:
        raise CheckpointError(f"{where} is a damaged checkpoint (no learner "
                              f"{', '.join(missing)}); resume from the run's own latest.pt")
    bad = non_finite(learner["algorithm"])
    if bad is not None:
        raise CheckpointError(f"{where} has non-finite learner state ({bad}): the run diverged "
                              "or the file is damaged; start a new run")
    try:
        load_learner(learner["algorithm"])
        torch.Generator().set_state(learner["torch_rng"])
        set_numpy_rng_state(np.random.default_rng(), learner["numpy_rng"])
        int(learner["iteration"])
    except (KeyError, TypeError, ValueError, RuntimeError, IndexError, AttributeError) as exc:
        raise CheckpointError(f"{where} does not fit this {checkpoint.config.algo} run "
                              f"({one_line(exc)}); resume from the run's own latest.pt"
                              ) from None
    restore_env(envs, checkpoint.env or {}, where)


def state_digest(state: Any) -> str:
    """SHA-256 of a checkpoint's values, tensors by dtype, shape and bytes, in stored order."""
    digest = hashlib.sha256()

    def feed(value: Any) -> None:
        if isinstance(value, torch.Tensor):
            tensor = value.detach().cpu().contiguous()
            digest.update(f"tensor {tensor.dtype} {tuple(tensor.shape)}:".encode())
            digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
        elif isinstance(value, dict):
            digest.update(f"dict {len(value)}:".encode())
            for key, item in value.items():
                feed(key)
                feed(item)
        elif isinstance(value, list | tuple):
            digest.update(f"{type(value).__name__} {len(value)}:".encode())
            for item in value:
                feed(item)
        else:
            digest.update(f"{type(value).__name__} {value!r};".encode())

    feed(state)
    return digest.hexdigest()


def non_finite(tree: Any, prefix: str = "") -> str | None:
    """The name of the first floating-point tensor or float in ``tree`` with a NaN or an
    infinity (None if all are finite)."""
    if isinstance(tree, torch.Tensor):
        finite = not tree.is_floating_point() or bool(torch.isfinite(tree).all())
        return None if finite else prefix or "tensor"
    if isinstance(tree, float):
        return None if math.isfinite(tree) else prefix or "value"
    items = tree.items() if isinstance(tree, dict) else (
        enumerate(tree) if isinstance(tree, list | tuple) else ())
    for key, value in items:
        bad = non_finite(value, f"{prefix}.{key}" if prefix else str(key))
        if bad is not None:
            return bad
    return None


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (torch's load errors span several)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 300 else text[:297] + "..."


def env_snapshot(envs: WarehouseVectorEnv) -> dict[str, Any]:
    """The engine's snapshot with its arrays as tensors (checkpoints hold no numpy)."""
    snapshot = envs.snapshot()
    return {**snapshot, "arrays": {name: torch.from_numpy(np.array(value))
                                   for name, value in snapshot["arrays"].items()}}


def restore_env(envs: WarehouseVectorEnv, state: dict[str, Any],
                where: str = "the checkpoint") -> np.ndarray:
    """Restore a snapshot taken by :func:`env_snapshot`; returns the current observations."""
    try:
        arrays = {name: tensor.numpy() for name, tensor in state["arrays"].items()}
        envs.restore({**state, "arrays": arrays})
    except (WarehouseError, KeyError, TypeError, AttributeError) as exc:
        raise CheckpointError(f"{where}: its env does not fit this run ({one_line(exc)})"
                              ) from None
    return envs.core.observe()


def numpy_rng_state(rng: np.random.Generator) -> str:
    """A generator's state as JSON (checkpoints hold no pickled objects)."""
    return json.dumps(rng.bit_generator.state)


def set_numpy_rng_state(rng: np.random.Generator, state: str) -> None:
    rng.bit_generator.state = json.loads(state)
