"""SDRL, the paper's Algorithm 1: PPO on the mixed reward of a GAIL supervision module.

Each iteration (one ``episode i`` of Algorithm 1):

1. roll out the shared policy for ``num_steps`` in every env, recording each vehicle's
   observation, action, log-probability, value and external reward w_ex;
2. update the discriminator D on the rollout against the expert samples (Ho & Ermon 2016;
   absorbing states and gradient penalty as in Kostrikov et al. 2019, :mod:`sdrl.gail`);
3. compute the internal reward w_in from D and mix (equation 4 of the paper)
   ``w = eta * w_in + (1 - eta) * reward_scale * w_ex``, with w_in normalised by its
   running statistics and w_ex scaled (Table 1's terms reach +60 in a step);
4. estimate advantages with GAE on w and update the actor-critic with PPO
   (Schulman et al. 2017, :mod:`sdrl.ppo`).

The baselines are special cases: PPO is ``eta = 0`` (no discriminator) and GAIL is
``eta = 1`` (the internal reward only). Metrics stay in the paper's raw units.
"""

from __future__ import annotations

import math

import numpy as np

from sdrl.bc import clone
from sdrl.buffers import RolloutBuffer
from sdrl.config import TrainConfig
from sdrl.data import ExpertTransitions
from sdrl.envs import finished_episodes, per_agent
from sdrl.errors import DataError
from sdrl.gail import GAIL, GAIL_LOG_KEYS
from sdrl.nets import Actor
from sdrl.ppo import PPO, PPO_LOG_KEYS, compute_gae, next_values
from sdrl.run import Run
from sdrl.session import Session

CHART_KEYS = ("charts/SPS", "charts/episodic_return", "charts/completion_rate")


def log_keys(config: TrainConfig) -> tuple[str, ...]:
    """The loss-log columns of an on-policy run."""
    keys = CHART_KEYS + PPO_LOG_KEYS
    return keys + GAIL_LOG_KEYS if config.mix > 0 else keys


def train(config: TrainConfig, run: Run, experts: ExpertTransitions | None) -> Actor:
    """Train SDRL / PPO / GAIL as configured; returns the trained policy."""
    cfg, eta = config.ppo, config.mix
    session = Session.start(config)
    device, generator, rng, envs = session.device, session.generator, session.rng, session.envs
    num_envs, n = config.num_envs, session.n_vehicles
    agents, obs_dim = num_envs * n, session.obs_dim

    ppo = PPO(obs_dim, cfg, generator, device)
    gail = None
    if (eta > 0 or config.warm_start) and experts is None:
        raise DataError(f"--algo {config.algo} needs an expert dataset (--experts PATH)")
    if eta > 0:
        gail = GAIL(obs_dim, config.gail, experts, generator, device)  # type: ignore[arg-type]
    buffer = RolloutBuffer(cfg.num_steps, agents, obs_dim)
    steps_per_iteration = cfg.num_steps * num_envs
    num_iterations = math.ceil(config.steps / steps_per_iteration)
    global_step, start = 0, 0

    if (resumed := session.resume(run)) is not None:
        learner, global_step = resumed
        ppo.load_state_dict(learner["ppo"])
        if gail is not None:
            gail.load_state_dict(learner["gail"])
        start = learner["iteration"]
    elif config.warm_start:
        clone(ppo.agent.actor, experts, config.bc, rng, device)  # type: ignore[arg-type]
    obs = session.obs
    run.start_clock()

    for iteration in range(start, num_iterations):
        returns, completions = [], []
        # 1. Rollout: every vehicle of every env is one agent of the shared policy.
        for t in range(cfg.num_steps):
            flat = obs.reshape(agents, obs_dim)
            buffer.obs[t] = flat
            actions, logprobs = ppo.act(flat)
            buffer.actions[t], buffer.logprobs[t] = actions, logprobs
            obs, _, terminated, truncated, info = envs.step(actions.reshape(num_envs, n))
            buffer.ext_rewards[t] = info["vehicle_rewards"].reshape(agents)
            buffer.terminations[t] = per_agent(terminated, n)
            buffer.truncations[t] = per_agent(truncated, n)
            buffer.dones[t] = buffer.terminations[t] | buffer.truncations[t]
            if truncated.any():
                buffer.final_obs[t] = info["final_obs"].reshape(agents, obs_dim)
            global_step += num_envs
            episodes = finished_episodes(info)
            run.log_episodes(episodes, global_step)
            returns += [ep["return"] for ep in episodes]
            completions += [ep["completion_rate"] for ep in episodes]
        last_values = ppo.evaluate_rollout(buffer, obs.reshape(agents, obs_dim))

        # 2-3. Supervision module: update D, then the mixed reward of equation 4.
        stats: dict[str, float] = {}
        rewards = cfg.reward_scale * buffer.ext_rewards
        terminal_value = 0.0
        if gail is not None:
            flat_obs = buffer.obs.reshape(-1, obs_dim)
            flat_actions = buffer.actions.reshape(-1)
            inputs = gail.policy_inputs(flat_obs, flat_actions, int(buffer.terminations.sum()))
            stats.update(gail.update(inputs, rng))
            w_in, w_absorbing, reward_stats = gail.internal_rewards(flat_obs, flat_actions)
            stats.update(reward_stats)
            rewards = eta * w_in.reshape(buffer.ext_rewards.shape) + (1.0 - eta) * rewards
            if config.gail.absorbing:
                terminal_value = eta * w_absorbing / (1.0 - cfg.gamma)

        # 4. Policy module: GAE on the mixed reward, then the PPO update.
        bootstrap = next_values(
            buffer.values, last_values, buffer.terminations, buffer.dones,
            buffer.final_values, terminal_value,
        )
        advantages, targets = compute_gae(
            rewards, buffer.values, bootstrap, buffer.dones, cfg.gamma, cfg.gae_lambda
        )
        stats.update(ppo.update(buffer, advantages, targets, iteration / num_iterations, rng))
        stats["charts/SPS"] = run.sps(global_step)
        stats["charts/episodic_return"] = float(np.mean(returns)) if returns else math.nan
        stats["charts/completion_rate"] = float(np.mean(completions)) if completions else math.nan
        run.log_losses(global_step, stats)
        run.progress(global_step)

        if run.checkpoint_due(global_step, last=iteration == num_iterations - 1):
            session.obs = obs
            session.checkpoint(run, global_step, ppo.agent.actor.payload(), {
                "ppo": ppo.state_dict(),
                "gail": gail.state_dict() if gail is not None else None,
                "iteration": iteration + 1,
            })
    return ppo.agent.actor
