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
from typing import Any

import torch

from sdrl.common.envs import obs_dim_of
from sdrl.errors import DataError
from sdrl.experts.data import ExpertTransitions
from sdrl.learners.bc import clone
from sdrl.learners.dagger import Dagger
from sdrl.learners.gail import GAIL, GAIL_LOG_KEYS
from sdrl.learners.ppo import PPO, PPO_LOG_KEYS, compute_gae, next_values
from sdrl.nn.buffers import RolloutBuffer
from sdrl.nn.networks import Actor
from sdrl.training.config import TrainConfig
from sdrl.training.session import Session
from warehouse.vector import WarehouseVectorEnv


class OnPolicy:
    """SDRL, PPO or GAIL as configured (``eta`` of equation 4: 0.5, 0 or 1 by default).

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
        self.config, self.experts = config, experts
        if (config.supervised or config.bc_warm_start) and experts is None:
            raise DataError(f"--algo {config.algo} needs an expert dataset (--experts PATH)")
        self.ppo = PPO(obs_dim, config.ppo, generator, device)
        self.gail = None
        if config.supervised and experts is not None:
            self.gail = GAIL(obs_dim, config.gail, experts, generator, device)
        self.log_keys = PPO_LOG_KEYS + (GAIL_LOG_KEYS if self.gail is not None else ())
        self.dagger = None
        if config.oracle.kind == "planner":  # the planners label visited states (DAgger)
            self.dagger = Dagger(config.oracle, obs_dim, envs.n_vehicles, config.bc.batch_size,
                                 device)
            self.log_keys += self.dagger.log_keys
        self.buffer = RolloutBuffer(config.ppo.num_steps, envs.num_envs * envs.n_vehicles,
                                    obs_dim)
        self.num_iterations = math.ceil(config.steps / (config.ppo.num_steps * config.num_envs))

    @property
    def actor(self) -> Actor:
        return self.ppo.agent.actor

    def start(self, session: Session) -> None:
        """The BC warm start, when configured."""
        if self.config.bc_warm_start and self.experts is not None:
            clone(self.actor, self.experts, self.config.bc, session.rng, session.device)

    def iterate(self, session: Session, iteration: int) -> dict[str, float]:
        """One iteration of Algorithm 1: rollout, discriminator, mixed reward, PPO update."""
        cfg, buffer = self.config.ppo, self.buffer
        eta = self.config.eta_at(iteration / self.num_iterations)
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
            if iteration == 0 and self.config.gail.warmup_epochs:
                self.gail.update(inputs, session.rng, self.config.gail.warmup_epochs,
                                 labelled=labelled)
            stats.update(self.gail.update(inputs, session.rng, labelled=labelled))
            w_in, w_absorbing, reward_stats = self.gail.internal_rewards(flat_obs, flat_actions)
            stats.update(reward_stats, **{"gail/eta": eta})
            rewards = eta * w_in.reshape(buffer.ext_rewards.shape) + (1.0 - eta) * rewards
            if self.config.gail.absorbing:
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
