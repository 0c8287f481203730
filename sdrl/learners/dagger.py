"""DAgger with the planner oracle, on the learner's side (Ross et al. 2011).

Each iteration of an on-policy learner with ``--oracle planner``:

1. before the rollout, :meth:`Dagger.schedule` draws which ``(step, env)`` states of the
   coming rollout to label: ``rate`` of its ``num_steps x num_envs`` env states, uniformly
   without replacement, from the session's numpy generator;
2. during the rollout, :meth:`Dagger.capture` copies those envs' engine state (vehicle
   cells, uncollected cargo, the layout) just before the policy acts there: a few small
   arrays, nothing for the other steps;
3. after it, :meth:`Dagger.label` asks the planners (:mod:`sdrl.experts.oracle`) for the
   next action of every vehicle from each captured state and adds the (observation the
   policy acted on, label) pairs to a FIFO :class:`OracleBuffer`; a state the planner
   does not solve within ``budget`` is skipped and counted;
4. the discriminator draws its expert minibatches uniformly from the fixed experts and the
   buffer together (:meth:`sdrl.learners.gail.GAIL.update`), and with ``bc_coef > 0`` every
   PPO minibatch's loss gains ``bc_coef`` times the cross-entropy of the actor on a batch of
   labelled pairs (:meth:`Dagger.bc_loss`).

The buffer is part of the learner's state (tensors only), so a resumed run continues with
the same labels.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import torch
import torch.nn.functional as F
import tyro

from planners.registry import from_saved
from sdrl.errors import TrainConfigError
from sdrl.experts.oracle import PlannerOracle, VisitedState, visited_state
from sdrl.experts.spec import lattice_planners
from sdrl.nn.buffers import RolloutBuffer
from sdrl.nn.networks import Actor
from sdrl.training.config import (
    MAX_BUFFER,
    check_above_zero,
    check_at_least_zero,
    check_at_most,
    check_finite,
    check_positive,
    check_unit,
    flag_name,
)
from warehouse.core import WarehouseCore

OracleKind = Literal["none", "planner"]
"""Who labels the states the policy visits: nobody, or the planners (``--oracle``)."""
if TYPE_CHECKING:
    OraclePlanner = str
else:
    OraclePlanner = Literal[lattice_planners()]
"""The lattice tour planners the oracle can call (the expert generator's choices, read from
:mod:`planners.registry` when this module loads; command-line choices)."""


@dataclass(frozen=True)
class OracleConfig:
    """The planners as an online oracle, DAgger-style (Ross et al. 2011): after every rollout
    they label some of the states the policy visited with their next action for every vehicle
    (:mod:`sdrl.experts.oracle`); the labels join the discriminator's expert samples and,
    with ``bc_coef``, a behaviour-cloning term of the PPO loss (sdrl, gail, ppo)."""

    kind: Annotated[OracleKind, tyro.conf.arg(name="oracle", prefix_name=False)] = "none"
    """``planner``: label visited states with the planners (the run's label gains
    ``+oracle``); ``none``: the fixed experts only."""
    rate: float = 0.01
    """Fraction of each rollout's env states (num_steps x num_envs) labelled, drawn
    uniformly without replacement; at least one per rollout."""
    budget: float = 0.25
    """Planner seconds per labelled state; a state without a plan by then is skipped and
    counted (``oracle/timeouts``)."""
    planner: OraclePlanner = "auto"
    """Tour planner of the labels; ``auto`` is the expert generator's default (CBS, then
    prioritized SIPP, then LaCAM as the budget runs out)."""
    bc_coef: float = 0.5
    """Weight of a cross-entropy term on the labels added to every PPO minibatch's loss
    (0: off, the labels then only reach the discriminator, which measured no faster on
    ``dynamic``; docs/training.md). Must be > 0 when eta = 0 (``--algo ppo``)."""
    buffer_size: int = 10_000
    """Labelled (observation, action) pairs kept, one per vehicle; the oldest go first."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "planner", from_saved(self.planner))  # a saved "cbs" is auto
        if self.planner not in lattice_planners():
            raise TrainConfigError(f"--oracle.planner must be one of "
                                   f"{', '.join(lattice_planners())}, got {self.planner!r}")
        check_finite(self, prefix="oracle.")
        check_unit(self, "rate", prefix="oracle.")
        check_above_zero(self, "budget", prefix="oracle.")
        check_at_least_zero(self, "bc_coef", prefix="oracle.")
        check_positive(self, "buffer_size", prefix="oracle.")
        check_at_most(self, MAX_BUFFER, "buffer_size", prefix="oracle.")
        if self.kind == "none":
            changed = [f.name for f in dataclasses.fields(self)
                       if f.name != "kind" and getattr(self, f.name) != f.default]
            if changed:
                raise TrainConfigError(f"{flag_name('oracle.', changed[0])} applies with "
                                       "--oracle planner; add that or drop the flag")


ORACLE_LOG_KEYS = (
    "oracle/labels",
    "oracle/timeouts",
    "oracle/fallbacks",
    "oracle/seconds",
    "oracle/agreement",
    "oracle/buffer",
)
"""losses.csv columns of the oracle: states labelled and skipped (no plan within the budget)
this iteration, labels made by a fallback planner (prioritized SIPP or LaCAM, not CBS),
seconds spent labelling, the fraction of labelled vehicles whose greedy action under the
policy that visited the state equals the label, and the pairs in the buffer."""
BC_LOG_KEY = "oracle/bc_loss"
"""Mean cross-entropy of the BC term on the labels (logged when ``bc_coef > 0``)."""


class OracleBuffer:
    """A FIFO ring of labelled per-vehicle ``(observation, action)`` pairs.

    Args:
        capacity: pairs kept; the oldest are overwritten first.
        obs_dim: per-vehicle observation width.
    """

    def __init__(self, capacity: int, obs_dim: int):
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.capacity, self.size, self.head = capacity, 0, 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, actions: np.ndarray) -> None:
        """Append ``(m, obs_dim)`` observations and their ``(m,)`` actions."""
        obs, actions = obs[-self.capacity :], actions[-self.capacity :]
        slots = (self.head + np.arange(len(actions))) % self.capacity
        self.obs[slots], self.actions[slots] = obs, actions
        self.head = int((self.head + len(actions)) % self.capacity)
        self.size = min(self.size + len(actions), self.capacity)

    def contents(self) -> tuple[np.ndarray, np.ndarray]:
        """The stored observations and actions (views, in slot order)."""
        return self.obs[: self.size], self.actions[: self.size]

    def state_dict(self) -> dict[str, Any]:
        obs, actions = self.contents()
        return {"obs": torch.from_numpy(obs.copy()), "actions": torch.from_numpy(actions.copy()),
                "head": self.head}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        obs, actions = state["obs"].numpy(), state["actions"].numpy()
        size, head = len(actions), int(state["head"])
        if obs.shape != (size, self.obs.shape[1]) or size > self.capacity or not (
                0 <= head < self.capacity):
            raise ValueError(f"an oracle buffer of {tuple(obs.shape)} observations (head "
                             f"{head}) does not fit {self.capacity} x {self.obs.shape[1]}")
        self.obs[:size], self.actions[:size] = obs, actions
        self.size, self.head = size, head


class Dagger:
    """The oracle's schedule, captures, labels and BC term for one learner.

    Args:
        config: the oracle settings.
        obs_dim: per-vehicle observation width.
        n_vehicles: vehicles per env (the rows of one env state).
        bc_batch_size: labelled pairs per BC term (capped by the buffer's size).
        device: torch device of the actor.
    """

    def __init__(self, config: OracleConfig, obs_dim: int, n_vehicles: int,
                 bc_batch_size: int, device: torch.device):
        self.config, self.n_vehicles, self.device = config, n_vehicles, device
        self.bc_batch_size = bc_batch_size
        self.oracle = PlannerOracle(config.planner, config.budget)
        self.buffer = OracleBuffer(config.buffer_size, obs_dim)
        self.log_keys = ORACLE_LOG_KEYS + ((BC_LOG_KEY,) if config.bc_coef > 0 else ())
        self._due: dict[int, list[int]] = {}
        self._captured: list[tuple[int, int, VisitedState]] = []
        self._bc_losses: list[float] = []

    def schedule(self, rng: np.random.Generator, num_steps: int, num_envs: int) -> None:
        """Draw the ``(step, env)`` states of the coming rollout to label."""
        total = num_steps * num_envs
        count = min(total, max(1, round(self.config.rate * total)))
        flat = np.sort(rng.choice(total, size=count, replace=False))
        self._due = {}
        for step, env in zip((flat // num_envs).tolist(), (flat % num_envs).tolist(),
                             strict=True):
            self._due.setdefault(step, []).append(env)
        self._captured = []

    def capture(self, core: WarehouseCore, step: int) -> None:
        """Copy the state of the envs due at rollout ``step`` (call before acting)."""
        for env in self._due.get(step, ()):
            self._captured.append((step, env, visited_state(core, env)))

    def label(self, rollout: RolloutBuffer, actor: Actor) -> dict[str, float]:
        """Label the captured states, store the pairs, and return the iteration's stats.

        ``rollout.obs[step]`` rows ``env * n .. env * n + n - 1`` are the observations the
        policy acted on in a captured state, in the order of the state's vehicles.
        """
        began = time.perf_counter()
        n, timeouts, fallbacks = self.n_vehicles, 0, 0
        obs_rows, labels = [], []
        for step, env, state in self._captured:
            label = self.oracle.label(state)
            if label.actions is None:
                timeouts += 1
                continue
            fallbacks += not label.solver.endswith("+cbs")
            obs_rows.append(rollout.obs[step, env * n : (env + 1) * n])
            labels.append(label.actions)
        self._captured = []
        agreement = math.nan
        if labels:
            obs, actions = np.concatenate(obs_rows), np.concatenate(labels)
            self.buffer.add(obs, actions)
            with torch.no_grad():
                greedy = actor(torch.as_tensor(obs, device=self.device)).argmax(-1)
            agreement = float((greedy.cpu().numpy() == actions).mean())
        return {"oracle/labels": float(len(labels)), "oracle/timeouts": float(timeouts),
                "oracle/fallbacks": float(fallbacks),
                "oracle/seconds": time.perf_counter() - began,
                "oracle/agreement": agreement, "oracle/buffer": float(len(self.buffer))}

    def bc_loss(self, actor: Actor, rng: np.random.Generator
                ) -> Callable[[], torch.Tensor] | None:
        """The BC term for this iteration's PPO update: a function called once per minibatch
        that returns ``bc_coef`` times the actor's cross-entropy on a fresh batch of labelled
        pairs (None when ``bc_coef`` is 0 or the buffer is empty)."""
        self._bc_losses = []
        if self.config.bc_coef == 0.0 or len(self.buffer) == 0:
            return None
        obs_all, actions_all = (torch.as_tensor(a, device=self.device)
                                for a in self.buffer.contents())
        batch = min(self.bc_batch_size, len(self.buffer))

        def term() -> torch.Tensor:
            pick = torch.as_tensor(rng.integers(0, len(actions_all), size=batch),
                                   device=self.device)
            loss = F.cross_entropy(actor(obs_all[pick]), actions_all[pick])
            self._bc_losses.append(float(loss.detach()))
            return self.config.bc_coef * loss

        return term

    def bc_stats(self) -> dict[str, float]:
        """The BC term's mean loss over the last update (NaN when it did not run)."""
        if self.config.bc_coef == 0.0:
            return {}
        return {BC_LOG_KEY: float(np.mean(self._bc_losses)) if self._bc_losses else math.nan}

    def state_dict(self) -> dict[str, Any]:
        return {"buffer": self.buffer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.buffer.load_state_dict(state["buffer"])
