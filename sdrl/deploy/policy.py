"""A trained policy for inference: ``sdrl.load_policy(CHECKPOINT).act(obs)``.

:func:`load_policy` reads a checkpoint of ``python -m sdrl.train`` (``weights_only``, so no
pickled code runs) and returns a :class:`Policy`: the run's actor, the shared-parameter
network over per-vehicle observations, and the env it was trained on. ``act`` takes the
observations of any env face as numpy arrays and returns int64 actions
(:mod:`warehouse.actions`) of the matching shape:

================================== ============================== ==================
observation                        from                           actions
================================== ============================== ==================
``(obs_dim,)``                     one vehicle                    ``()``
``(n, obs_dim)``                   the gymnasium or PettingZoo env ``(n,)``
``(B, n, obs_dim)``                the vector env                 ``(B, n)``
================================== ============================== ==================

Greedy actions (the default) are the argmax of the logits. ``greedy=False`` samples from
the softmax with the ``torch.Generator`` given, exactly as :mod:`sdrl.evaluate` does: the
same generator state and observations give the same actions there and here. ::

    policy = sdrl.load_policy("runs/x/checkpoints/best.pt")
    env = policy.env.make()                        # the env of the run (a warehouse.EnvSpec)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(policy.act(obs))
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import torch

from sdrl.errors import CheckpointError, SdrlError
from sdrl.nn.networks import Actor, sample_actions
from sdrl.training.checkpoint import load_checkpoint
from warehouse.spec import EnvSpec


@dataclass(frozen=True)
class Policy:
    """A trained policy: per-vehicle observations to actions (see the module doc)."""

    actor: Actor
    """The network: ``(N, obs_dim)`` float32 observations to ``(N, 5)`` logits."""
    env: EnvSpec
    """The env the policy was trained on (the run's ``config.env``)."""

    def __post_init__(self) -> None:
        self.actor.eval()

    @property
    def obs_dim(self) -> int:
        """Width of one vehicle's observation."""
        return self.actor.obs_dim

    def logits(self, obs: npt.ArrayLike) -> np.ndarray:
        """float32 logits, shaped ``obs.shape[:-1] + (5,)``, of observations as :meth:`act`
        takes them."""
        rows, lead = self._rows(obs)
        with torch.inference_mode():
            return self.actor(rows).numpy().reshape(*lead, -1)

    def act(
        self, obs: npt.ArrayLike, greedy: bool = True, *, generator: torch.Generator | None = None
    ) -> np.ndarray:
        """int64 actions, shaped ``obs.shape[:-1]``.

        Args:
            obs: ``(obs_dim,)``, ``(n, obs_dim)`` or ``(B, n, obs_dim)`` observations.
            greedy: take the most likely action; False samples one with ``generator``.
            generator: the source of the samples (required when ``greedy`` is False); keep
                one generator for a whole rollout, e.g. ``torch.Generator().manual_seed(0)``.

        Raises:
            CheckpointError: the observations' last axis is not :attr:`obs_dim`.
        """
        if not greedy and generator is None:
            raise SdrlError(
                "act(obs, greedy=False) samples: pass generator=torch.Generator().manual_seed(s)"
            )
        rows, lead = self._rows(obs)
        with torch.inference_mode():
            logits = self.actor(rows)
            if greedy or generator is None:
                actions = logits.argmax(-1)
            else:
                actions = sample_actions(logits, generator)
        return actions.numpy().reshape(lead)

    def _rows(self, obs: npt.ArrayLike) -> tuple[torch.Tensor, tuple[int, ...]]:
        """The observations as ``(N, obs_dim)`` rows, and their leading shape."""
        array = np.asarray(obs, dtype=np.float32)
        if array.ndim not in (1, 2, 3):
            raise SdrlError(
                f"observations must be (obs_dim,), (n, obs_dim) or (B, n, obs_dim); got shape "
                f"{array.shape}"
            )
        if array.shape[-1] != self.obs_dim:
            raise CheckpointError(
                f"the policy takes observations of size {self.obs_dim} (trained on "
                f"{self.env.name}), got size {array.shape[-1]} (shape {array.shape}); use the "
                "env it was trained on (policy.env)"
            )
        return torch.from_numpy(array.reshape(-1, self.obs_dim)), array.shape[:-1]


def load_policy(path: str | Path) -> Policy:
    """The policy of a checkpoint written by ``python -m sdrl.train`` (e.g.
    ``RUN/checkpoints/best.pt``).

    Raises:
        CheckpointError: no checkpoint there, or not a readable sdrl checkpoint.
    """
    checkpoint = load_checkpoint(Path(path))
    return Policy(actor=checkpoint.actor(), env=checkpoint.config.env)
