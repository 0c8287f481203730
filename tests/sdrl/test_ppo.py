"""PPO maths against hand-computed values: bootstrapping, GAE and the clipped loss."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sdrl.learners.ppo import PPOConfig, compute_gae, explained_variance, next_values, ppo_loss

GAMMA, LAM = 0.9, 0.8
REWARDS = np.array([[1.0], [2.0], [3.0]], dtype=np.float32)
VALUES = np.array([[0.5], [1.0], [1.5]], dtype=np.float32)
LAST = np.array([2.0], dtype=np.float32)


def bootstrap(term_at: int | None = None, trunc_at: int | None = None, final: float = 0.0,
              terminal_value: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    terminations = np.zeros((3, 1), dtype=bool)
    dones = np.zeros((3, 1), dtype=bool)
    finals = np.zeros((3, 1), dtype=np.float32)
    if term_at is not None:
        terminations[term_at] = dones[term_at] = True
    if trunc_at is not None:
        dones[trunc_at] = True
        finals[trunc_at] = final
    return next_values(VALUES, LAST, terminations, dones, finals, terminal_value), dones


def test_gae_without_episode_end():
    nxt, dones = bootstrap()
    np.testing.assert_allclose(nxt[:, 0], [1.0, 1.5, 2.0])
    adv, ret = compute_gae(REWARDS, VALUES, nxt, dones, GAMMA, LAM)
    # delta = [1 + .9 * 1 - .5, 2 + .9 * 1.5 - 1, 3 + .9 * 2 - 1.5] = [1.4, 2.35, 3.3]
    # A2 = 3.3; A1 = 2.35 + .72 * 3.3 = 4.726; A0 = 1.4 + .72 * 4.726 = 4.80272
    np.testing.assert_allclose(adv[:, 0], [4.80272, 4.726, 3.3], rtol=1e-6)
    np.testing.assert_allclose(ret[:, 0], [5.30272, 5.726, 4.8], rtol=1e-6)


def test_gae_termination_uses_terminal_value_and_stops_recursion():
    nxt, dones = bootstrap(term_at=1)
    np.testing.assert_allclose(nxt[:, 0], [1.0, 0.0, 2.0])
    adv, _ = compute_gae(REWARDS, VALUES, nxt, dones, GAMMA, LAM)
    # A1 = 2 + 0 - 1 = 1 (nothing flows back from step 2); A0 = 1.4 + .72 * 1 = 2.12
    np.testing.assert_allclose(adv[:, 0], [2.12, 1.0, 3.3], rtol=1e-6)


def test_gae_truncation_bootstraps_from_final_observation():
    nxt, dones = bootstrap(trunc_at=1, final=5.0)
    np.testing.assert_allclose(nxt[:, 0], [1.0, 5.0, 2.0])
    adv, _ = compute_gae(REWARDS, VALUES, nxt, dones, GAMMA, LAM)
    # A1 = 2 + .9 * 5 - 1 = 5.5 (cut after); A0 = 1.4 + .72 * 5.5 = 5.36
    np.testing.assert_allclose(adv[:, 0], [5.36, 5.5, 3.3], rtol=1e-6)


def test_absorbing_terminal_value_is_bootstrapped():
    nxt, dones = bootstrap(term_at=2, terminal_value=10.0)
    adv, _ = compute_gae(REWARDS, VALUES, nxt, dones, GAMMA, LAM)
    assert adv[2, 0] == pytest.approx(3.0 + 0.9 * 10.0 - 1.5)


def test_gae_with_lambda_one_is_discounted_return_minus_value():
    nxt, dones = bootstrap()
    adv, ret = compute_gae(REWARDS, VALUES, nxt, dones, GAMMA, 1.0)
    expected = [1 + 0.9 * 2 + 0.81 * 3 + 0.729 * 2.0, 2 + 0.9 * 3 + 0.81 * 2.0, 3 + 0.9 * 2.0]
    np.testing.assert_allclose(ret[:, 0], expected, rtol=1e-6)


def test_ppo_loss_matches_hand_computation():
    config = PPOConfig(clip_coef=0.1, ent_coef=0.01, vf_coef=0.5, norm_adv=False)
    out = ppo_loss(
        new_logprobs=torch.tensor([math.log(0.6), math.log(0.3)]),
        entropy=torch.tensor([1.0, 0.5]),
        new_values=torch.tensor([1.0, 2.0]),
        old_logprobs=torch.tensor([math.log(0.5), math.log(0.5)]),
        old_values=torch.tensor([0.5, 2.5]),
        advantages=torch.tensor([1.0, -1.0]),
        returns=torch.tensor([2.0, 1.0]),
        config=config,
    )
    # ratios 1.2 and 0.6; clipped terms max(-1.2, -1.1) = -1.1 and max(0.6, 0.9) = 0.9
    assert float(out.policy_loss) == pytest.approx(-0.1, abs=1e-6)
    # clipped values 0.6 and 2.4 are both 1.4 from their targets: 0.5 * 1.96
    assert float(out.value_loss) == pytest.approx(0.98, abs=1e-6)
    assert float(out.entropy) == pytest.approx(0.75)
    assert float(out.clipfrac) == pytest.approx(1.0)
    kl = ((0.2 - math.log(1.2)) + (-0.4 - math.log(0.6))) / 2
    assert float(out.approx_kl) == pytest.approx(kl, rel=1e-5)
    assert float(out.loss) == pytest.approx(-0.1 - 0.01 * 0.75 + 0.5 * 0.98, abs=1e-6)


def test_ppo_loss_unclipped_value_and_normalised_advantages():
    config = PPOConfig(clip_coef=0.2, clip_vloss=False, norm_adv=True)
    same = torch.log(torch.tensor([0.5, 0.5, 0.5]))
    out = ppo_loss(same, torch.zeros(3), torch.tensor([1.0, 2.0, 3.0]), same,
                   torch.zeros(3), torch.tensor([1.0, 2.0, 3.0]), torch.zeros(3), config)
    # ratio 1: the loss is -mean(normalised advantages) = 0; value 0.5 * mean([1, 4, 9])
    assert float(out.policy_loss) == pytest.approx(0.0, abs=1e-6)
    assert float(out.value_loss) == pytest.approx(0.5 * 14 / 3)
    assert float(out.clipfrac) == 0.0


def test_explained_variance():
    target = np.array([1.0, 2.0, 3.0])
    assert explained_variance(target, target) == pytest.approx(1.0)
    assert explained_variance(np.zeros(3), target) == pytest.approx(0.0)
    assert explained_variance(target + 1.0, target) == pytest.approx(1.0)
    assert math.isnan(explained_variance(target, np.ones(3)))


def test_a_shared_trunk_feeds_the_value_loss_into_the_actor_and_exports_a_plain_actor():
    from sdrl.nn.networks import Actor, ActorCritic

    obs, actions = torch.randn(32, 12), torch.randint(0, 5, (32,))
    for shared in (False, True):
        agent = ActorCritic(12, (16, 16), torch.Generator().manual_seed(0), shared_trunk=shared)
        logprobs, entropy, values = agent.evaluate(obs, actions)
        assert torch.allclose(values, agent.value(obs))
        values.sum().backward()
        first = agent.actor.net[0].weight.grad
        assert (first is not None and first.abs().sum() > 0) == shared
        count = sum(p.numel() for p in agent.parameters())
        separate = 2 * (12 * 16 + 16 + 16 * 16 + 16) + 16 * 5 + 5 + 16 + 1
        assert count == (separate - (12 * 16 + 16 + 16 * 16 + 16) if shared else separate)
        plain = Actor.from_payload(agent.actor.payload())
        assert torch.equal(plain(obs), agent.actor(obs))
        assert torch.allclose(logprobs, torch.log_softmax(plain(obs), -1).gather(
            1, actions[:, None]).squeeze(1))
        assert entropy.shape == (32,)
