"""SDRL, the paper's Algorithm 1: PPO on the mixed reward of a GAIL supervision module.

Each iteration (one ``episode i`` of Algorithm 1):

1. roll out the shared policy for ``num_steps`` in every env, recording each vehicle's
   observation, action, log-probability, value and external reward w_ex;
2. update the discriminator D on the rollout against the expert samples (Ho & Ermon 2016;
   absorbing states and gradient penalty as in Kostrikov et al. 2019, :mod:`sdrl.learners.gail`);
3. compute the internal reward w_in from D and mix (equation 4 of the paper)
   ``w = eta * w_in + (1 - eta) * reward_scale * w_ex``, with w_in normalised by its
   running statistics and w_ex scaled (Table 1's terms reach +60 in a step);
4. estimate advantages with GAE on w and update the actor-critic with PPO
   (Schulman et al. 2017, :mod:`sdrl.learners.ppo`).

The baselines are special cases: PPO is ``eta = 0`` (no discriminator) and GAIL is
``eta = 1`` (the internal reward only). Metrics stay in the paper's raw units.

With ``--oracle planner`` the planners also label some of the states each rollout visited
(:mod:`sdrl.learners.dagger`, DAgger-style): the labels join D's expert side in step 2 and,
with ``--oracle.bc-coef``, a BC term of the PPO loss in step 4.
"""

from __future__ import annotations

import math
import os
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import torch

from sdrl.common.envs import obs_dim_of
from sdrl.errors import DataError, TrainConfigError
from sdrl.experts.data import ExpertTransitions
from sdrl.learners.bc import BCConfig, clone
from sdrl.learners.dagger import Dagger, OracleConfig
from sdrl.learners.gail import GAIL, GAIL_LOG_KEYS, GAILConfig
from sdrl.learners.ppo import PPO, PPO_LOG_KEYS, PPOConfig, compute_gae, next_values
from sdrl.nn.buffers import RolloutBuffer
from sdrl.nn.networks import Actor
from sdrl.training.config import (
    LearnerConfig,
    TrainConfig,
    check_finite,
    check_memory,
    flag_name,
    network_bytes,
)
from sdrl.training.session import Session
from warehouse.actions import NUM_ACTIONS
from warehouse.vector import WarehouseVectorEnv

PARALLEL_MINIBATCH = 2048
"""PPO minibatches of at least this many samples update on every core by default: two
threads run the 5120-sample minibatches of 10 envs x 16 vehicles 1.4-1.7x faster, and were
slower than one on the 320-sample minibatches of the single-vehicle scenarios (measured)."""


@dataclass(frozen=True)
class OnPolicyConfig(LearnerConfig, ABC):
    """What SDRL, PPO and GAIL share: PPO as the policy module, the optional BC warm start
    and the planner oracle. eta of equation 4 is each learner's own."""

    takes: ClassVar[tuple[str, ...]] = ("bc", "oracle")

    bc_warm_start: bool = False
    """Pretrain the actor by behaviour cloning before PPO (the run is then labelled
    ``sdrl+bc``, ``ppo+bc``, ``gail+bc``). Off: ``--algo sdrl`` is Algorithm 1."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO settings."""
    bc: BCConfig = field(default_factory=BCConfig)
    """Behaviour cloning settings of the warm start."""
    oracle: OracleConfig = field(default_factory=OracleConfig)
    """The planner oracle (``--oracle planner``)."""

    @abstractmethod
    def eta_at(self, progress: float) -> float:
        """eta after ``progress`` (0 to 1) of the run (each learner fixes or schedules it)."""

    @property
    def discriminator(self) -> GAILConfig | None:
        """The discriminator's settings, None for a learner without one."""
        return None

    @property
    def supervised(self) -> bool:
        """Whether the discriminator's reward enters equation 4 at some point of the run."""
        return self.discriminator is not None and max(self.eta_at(0.0), self.eta_at(1.0)) > 0

    @property
    def needs_experts(self) -> bool:
        return self.bc_warm_start or self.supervised

    def additions(self) -> tuple[str, ...]:
        return (("bc",) if self.bc_warm_start else ()) + (
            ("oracle",) if self.oracle.kind == "planner" else ())

    def with_addition(self, addition: str) -> LearnerConfig:
        if addition == "bc":
            return replace(self, bc_warm_start=True)
        if addition == "oracle":
            return replace(self, oracle=replace(self.oracle, kind="planner"))
        return super().with_addition(addition)

    def check_run(self, run: TrainConfig) -> None:
        if self.oracle.kind == "none":
            return
        if run.motion != "lattice":
            raise TrainConfigError("--oracle planner labels lattice moves; it does not work "
                                   f"with --motion {run.motion}")
        if not self.supervised and self.oracle.bc_coef == 0.0:
            raise TrainConfigError("--oracle planner with eta = 0 has no discriminator to "
                                   "feed: give --oracle.bc-coef > 0 (e.g. 0.5) for a BC term")


@dataclass(frozen=True)
class SDRLConfig(OnPolicyConfig):
    """SDRL, the paper's Algorithm 1: PPO on eta * w_in + (1 - eta) * w_ex (equation 4)."""

    algo: ClassVar[str] = "sdrl"
    takes: ClassVar[tuple[str, ...]] = ("bc", "oracle", "anneal")

    eta: float = 0.5
    """Weight of the internal reward w_in in equation 4."""
    eta_final: float | None = None
    """Anneal eta linearly from ``--eta`` to this over the run (the label gains ``+anneal``;
    None: constant)."""
    gail: GAILConfig = field(default_factory=GAILConfig)
    """Discriminator settings."""

    def __post_init__(self) -> None:
        check_finite(self)
        for name in ("eta", "eta_final"):
            value = getattr(self, name)
            if value is not None and not 0.0 <= value <= 1.0:
                raise TrainConfigError(f"{flag_name('', name)} must be in [0, 1], got {value}")

    def eta_at(self, progress: float) -> float:
        """eta after ``progress`` (0 to 1) of the run: constant, or annealed linearly to
        ``eta_final``."""
        if self.eta_final is None:
            return self.eta
        return self.eta + (self.eta_final - self.eta) * progress

    @property
    def discriminator(self) -> GAILConfig | None:
        return self.gail

    def additions(self) -> tuple[str, ...]:
        return super().additions() + (("anneal",) if self.eta_final is not None else ())

    def with_addition(self, addition: str) -> LearnerConfig:
        if addition == "anneal":  # supervision handed over to the env reward alone
            return replace(self, eta_final=0.0)
        return super().with_addition(addition)


@dataclass(frozen=True)
class PPOBaselineConfig(OnPolicyConfig):
    """The PPO baseline: SDRL with eta = 0, the env reward alone."""

    algo: ClassVar[str] = "ppo"

    def eta_at(self, progress: float) -> float:
        return 0.0


@dataclass(frozen=True)
class GAILBaselineConfig(OnPolicyConfig):
    """The GAIL baseline: SDRL with eta = 1, the discriminator's reward alone."""

    algo: ClassVar[str] = "gail"

    gail: GAILConfig = field(default_factory=GAILConfig)
    """Discriminator settings."""

    def eta_at(self, progress: float) -> float:
        return 1.0

    @property
    def discriminator(self) -> GAILConfig | None:
        return self.gail


def check_storage(options: OnPolicyConfig, envs: WarehouseVectorEnv, obs_dim: int) -> None:
    """Refuse networks, rollouts or oracle buffers this machine's memory cannot hold, before
    any is allocated."""
    ppo, sizes = options.ppo, options.ppo.hidden_sizes
    disc = options.discriminator
    nets = 2 * network_bytes(obs_dim, sizes, NUM_ACTIONS) + (
        network_bytes(obs_dim + 1 + NUM_ACTIONS, disc.hidden_sizes, 1) if disc else 0)
    check_memory(nets, f"--ppo.hidden-sizes {' '.join(map(str, sizes))} over {obs_dim} "
                 "observation values", "use fewer or narrower layers")
    # Per sample: the observation and final observation kept, the update's shuffled copy and
    # the discriminator's inputs, the critic's activations over the whole rollout at once.
    per_sample = 4 * (4 * obs_dim + 2 * sum(sizes)) + 64
    check_memory(ppo.num_steps * envs.num_envs * envs.n_vehicles * per_sample,
                 f"--ppo.num-steps {ppo.num_steps:,} x --num-envs {envs.num_envs:,} x "
                 f"{envs.n_vehicles} vehicle(s) of {obs_dim} observation values",
                 "lower --ppo.num-steps or --num-envs")
    if options.oracle.kind == "planner":
        check_memory(options.oracle.buffer_size * (4 * obs_dim + 8),
                     f"--oracle.buffer-size {options.oracle.buffer_size:,} labels of {obs_dim} "
                     "observation values", "lower --oracle.buffer-size")


class OnPolicy:
    """SDRL, PPO or GAIL as their configs say (``eta`` of equation 4: 0.5, 0 or 1).

    Args:
        config: the run's config.
        envs: the training vector env (its shapes size the networks and the buffer).
        experts: the expert transitions (needed when eta > 0 or for the warm start).
        generator: draws the initial weights and the actions.
        device: torch device.
    """

    def __init__(self, config: TrainConfig, envs: WarehouseVectorEnv,
                 experts: ExpertTransitions | None, generator: torch.Generator,
                 device: torch.device):
        obs_dim = obs_dim_of(envs)
        options = config.options
        if not isinstance(options, OnPolicyConfig):
            raise TypeError(f"OnPolicy runs sdrl, ppo and gail, not {config.algo}")
        self.options, self.experts = options, experts
        if options.needs_experts and experts is None:
            raise DataError(f"--algo {config.algo} needs an expert dataset (--experts PATH)")
        check_storage(options, envs, obs_dim)
        self.ppo = PPO(obs_dim, options.ppo, generator, device)
        self.gail = None
        discriminator = options.discriminator
        if options.supervised and discriminator is not None and experts is not None:
            self.gail = GAIL(obs_dim, discriminator, experts, generator, device)
        self.log_keys = PPO_LOG_KEYS + (GAIL_LOG_KEYS if self.gail is not None else ())
        self.dagger = None
        if options.oracle.kind == "planner":  # the planners label visited states (DAgger)
            self.dagger = Dagger(options.oracle, obs_dim, envs.n_vehicles,
                                 options.bc.batch_size, device)
            self.log_keys += self.dagger.log_keys
        self.buffer = RolloutBuffer(options.ppo.num_steps, envs.num_envs * envs.n_vehicles,
                                    obs_dim)
        self.num_iterations = math.ceil(config.steps / (options.ppo.num_steps * config.num_envs))
        minibatch = self.buffer.actions.size // options.ppo.num_minibatches
        self.update_threads = config.update_threads or (
            len(os.sched_getaffinity(0)) if minibatch >= PARALLEL_MINIBATCH
            else config.torch_threads)

    @property
    def actor(self) -> Actor:
        return self.ppo.agent.actor

    def start(self, session: Session) -> None:
        """The BC warm start, when configured."""
        if self.options.bc_warm_start and self.experts is not None:
            clone(self.actor, self.experts, self.options.bc, session.rng, session.device)

    def iterate(self, session: Session, iteration: int) -> dict[str, float]:
        """One iteration of Algorithm 1: rollout, discriminator, mixed reward, PPO update."""
        cfg, buffer = self.options.ppo, self.buffer
        eta = self.options.eta_at(iteration / self.num_iterations)
        # 1. Rollout: every vehicle of every env is one agent of the shared policy.
        dagger = self.dagger
        if dagger is not None:
            dagger.schedule(session.rng, cfg.num_steps, session.num_envs)
        for t in range(cfg.num_steps):
            if dagger is not None:
                dagger.capture(session.envs.core, t)
            buffer.obs[t] = session.obs
            actions, logprobs = self.ppo.act(session.obs)
            buffer.actions[t], buffer.logprobs[t] = actions, logprobs
            step = session.step(actions)
            buffer.ext_rewards[t] = step.rewards
            buffer.terminations[t], buffer.truncations[t] = step.terminated, step.truncated
            buffer.dones[t] = step.terminated | step.truncated
            if step.truncated.any() and step.final_obs is not None:
                buffer.final_obs[t] = step.final_obs
        with session.updating(self.update_threads):
            return self.learn(session, iteration, eta)

    def learn(self, session: Session, iteration: int, eta: float) -> dict[str, float]:
        """Steps 2-4 of Algorithm 1 on the rollout in the buffer; the iteration's stats."""
        cfg, buffer, dagger = self.options.ppo, self.buffer, self.dagger
        last_values = self.ppo.evaluate_rollout(buffer, session.obs)
        stats: dict[str, float] = {}
        labelled = None
        if dagger is not None:  # the oracle's labels of this rollout's sampled states
            stats.update(dagger.label(buffer, self.actor))

        # 2-3. Supervision module: update D, then the mixed reward of equation 4.
        rewards = cfg.reward_scale * buffer.ext_rewards
        terminal_value = 0.0
        if self.gail is not None:
            obs_dim = buffer.obs.shape[-1]
            flat_obs = buffer.obs.reshape(-1, obs_dim)
            flat_actions = buffer.actions.reshape(-1)
            inputs = self.gail.policy_inputs(flat_obs, flat_actions,
                                             int(buffer.terminations.sum()))
            if dagger is not None and len(dagger.buffer):
                labelled = self.gail.policy_inputs(*dagger.buffer.contents(), 0)
            if iteration == 0 and self.gail.config.warmup_epochs:
                self.gail.update(inputs, session.rng, self.gail.config.warmup_epochs,
                                 labelled=labelled)
            stats.update(self.gail.update(inputs, session.rng, labelled=labelled))
            w_in, w_absorbing, reward_stats = self.gail.internal_rewards(flat_obs, flat_actions)
            stats.update(reward_stats, **{"gail/eta": eta})
            rewards = eta * w_in.reshape(buffer.ext_rewards.shape) + (1.0 - eta) * rewards
            if self.gail.config.absorbing:
                terminal_value = eta * w_absorbing / (1.0 - cfg.gamma)

        # 4. Policy module: GAE on the mixed reward, then the PPO update.
        bootstrap = next_values(
            buffer.values, last_values, buffer.terminations, buffer.dones,
            buffer.final_values, terminal_value,
        )
        advantages, targets = compute_gae(
            rewards, buffer.values, bootstrap, buffer.dones, cfg.gamma, cfg.gae_lambda
        )
        bc_term = dagger.bc_loss(self.actor, session.rng) if dagger is not None else None
        stats.update(self.ppo.update(buffer, advantages, targets,
                                     iteration / self.num_iterations, session.rng, bc_term))
        if dagger is not None:
            stats.update(dagger.bc_stats())
        return stats

    def state_dict(self) -> dict[str, Any]:
        return {"ppo": self.ppo.state_dict(),
                "gail": self.gail.state_dict() if self.gail is not None else None,
                "oracle": self.dagger.state_dict() if self.dagger is not None else None}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.ppo.load_state_dict(state["ppo"])
        if self.gail is not None:
            self.gail.load_state_dict(state["gail"])
        if self.dagger is not None:
            self.dagger.load_state_dict(state["oracle"])
