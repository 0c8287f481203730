"""The one training loop every learner runs in, and the learner protocol it drives.

A learner is a small object (:class:`Learner`): its iteration count for the run's budget,
one :meth:`~Learner.iterate` (collect experience through the session and update on it:
a PPO rollout and its update, a BC epoch and its monitoring episodes, a block of SAC steps
with their gradient steps), its loss-log keys and its state for checkpoints. The loop owns
everything around it, once: resume, the loss-log row, the progress bar, the callbacks
(evaluation, early stopping; Stable-Baselines3's shape), the checkpoints, and the stop of a
run whose update diverged (:func:`check_finite_update`), so no checkpoint holds NaN weights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import torch

from sdrl.errors import TrainConfigError
from sdrl.nn.networks import Actor
from sdrl.training.config import learning_rate_flags
from sdrl.training.session import Session

CHART_KEYS = ("charts/SPS", "charts/episodic_return", "charts/completion_rate")
"""Columns every learner's losses.csv starts with."""


class Learner(Protocol):
    """What the loop needs of an algorithm."""

    log_keys: tuple[str, ...]
    """The algorithm's own losses.csv columns (after :data:`CHART_KEYS`)."""
    num_iterations: int
    """Iterations in the run's env-step budget."""

    @property
    def actor(self) -> Actor:
        """The policy being trained."""
        ...

    def start(self, session: Session) -> None:
        """Prepare a fresh (not resumed) run, e.g. a behaviour-cloning warm start."""
        ...

    def iterate(self, session: Session, iteration: int) -> dict[str, float]:
        """Collect experience and update once; the log values of this iteration."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything an exact resume needs (networks, optimisers, buffers)."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class IterationEnd:
    """What a callback sees after each iteration.

    Attributes:
        iteration: the iteration just finished (0-based).
        global_step: env steps so far.
        stats: the row about to be logged; a callback may add its own keys.
        session: the training session (its run, envs and generators).
        actor: the learner's policy.
    """

    iteration: int
    global_step: int
    stats: dict[str, float]
    session: Session
    actor: Actor


class Callback(Protocol):
    """Called after every iteration, before its row is logged; ``False`` stops training."""

    log_keys: tuple[str, ...]
    """Columns the callback adds to losses.csv."""

    def __call__(self, end: IterationEnd) -> bool: ...


def loss_columns(learner_keys: Sequence[str], callbacks: Sequence[Callback]) -> tuple[str, ...]:
    """The losses.csv columns of a run: the charts, the learner's, the callbacks'."""
    keys = [*CHART_KEYS, *learner_keys]
    for callback in callbacks:
        keys += callback.log_keys
    return tuple(dict.fromkeys(keys))


def train_loop(learner: Learner, session: Session, callbacks: Sequence[Callback] = ()) -> Actor:
    """Run (or resume) ``learner`` to the end of its budget or until a callback stops it."""
    run, start = session.run, 0
    if run.resumed is not None:
        state = session.restore(run.resumed)
        learner.load_state_dict(state["algorithm"])
        start = int(state["iteration"])
    else:
        learner.start(session)
    run.start_clock()
    for iteration in range(start, learner.num_iterations):
        stats = learner.iterate(session, iteration)
        check_finite_update(stats, learner.actor, session)
        stats.update(session.charts())
        end = IterationEnd(iteration, session.global_step, stats, session, learner.actor)
        stop = not all([callback(end) for callback in callbacks])
        run.log_losses(session.global_step, stats)
        run.progress(session.global_step)
        last = stop or iteration == learner.num_iterations - 1
        if run.checkpoint_due(session.global_step, last):
            session.checkpoint(learner.actor.payload(),
                               {"algorithm": learner.state_dict(), "iteration": iteration + 1})
        if stop:
            break
    return learner.actor


def check_finite_update(stats: dict[str, float], actor: Actor, session: Session) -> None:
    """Stop a run whose update diverged, before its row is logged or its weights saved.

    Checked once per iteration: the losses of the ``losses/`` and ``gail/`` columns (an
    oracle's ``oracle/bc_loss`` is NaN when its term did not run) and every weight of the
    policy.

    Raises:
        TrainConfigError: naming the env step, the loss or the weights, and the flags.
    """
    bad = [f"{key} = {value}" for key, value in stats.items()
           if key.split("/")[0] in ("losses", "gail") and key.endswith("_loss")
           and not math.isfinite(value)]
    if not bad and all(bool(torch.isfinite(p).all()) for p in actor.parameters()):
        return
    what = bad[0] if bad else "the policy's weights are not finite"
    flags = ", ".join(learning_rate_flags(session.config.options))
    raise TrainConfigError(f"training diverged at env step {session.global_step} ({what}); "
                           f"nothing of this update was saved: lower the learning rate "
                           f"({flags}) and start a new run")
