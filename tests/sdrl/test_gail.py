"""The GAIL supervision module: reward forms, absorbing inputs, and a discriminator that learns."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sdrl.learners.gail import GAIL, GAILConfig, disc_inputs, gradient_penalty, reward_from_logits
from sdrl.nn.networks import Discriminator


def test_reward_forms_are_the_documented_functions_of_d():
    logits = torch.tensor([-3.0, 0.0, 2.0])
    d = torch.sigmoid(logits)
    torch.testing.assert_close(reward_from_logits(logits, "positive"), -torch.log(1 - d))
    torch.testing.assert_close(reward_from_logits(logits, "negative"), torch.log(d))
    torch.testing.assert_close(reward_from_logits(logits, "logit"), torch.log(d) - torch.log(1 - d))
    assert (reward_from_logits(logits, "positive") > 0).all()
    assert (reward_from_logits(logits, "negative") < 0).all()


def test_disc_inputs_mark_absorbing_rows_and_hide_their_content():
    obs = torch.ones(3, 4)
    actions = torch.tensor([0, 2, 4])
    absorbing = torch.tensor([False, False, True])
    x = disc_inputs(obs, actions, absorbing, state_only=False)
    assert x.shape == (3, 4 + 1 + 5)
    torch.testing.assert_close(x[0], torch.tensor([1, 1, 1, 1, 0, 1, 0, 0, 0, 0.0]))
    torch.testing.assert_close(x[1, 5:], torch.tensor([0, 0, 1, 0, 0.0]))
    torch.testing.assert_close(x[2], torch.tensor([0, 0, 0, 0, 1, 0, 0, 0, 0, 0.0]))
    assert disc_inputs(obs, actions, absorbing, state_only=True).shape == (3, 5)


def test_gradient_penalty_is_zero_for_a_unit_slope_linear_discriminator():
    disc = Discriminator(3, (), torch.Generator().manual_seed(0), state_only=True)
    with torch.no_grad():
        disc.net[0].weight.copy_(torch.tensor([[0.6, 0.8, 0.0, 0.0]]))
    x = torch.randn(8, 4)
    penalty = gradient_penalty(disc, x, -x, torch.Generator()).detach()
    assert float(penalty) == pytest.approx(0.0, abs=1e-10)


def make_gail(experts, **overrides) -> GAIL:
    config = GAILConfig(**overrides)
    return GAIL(experts.observations.shape[1], config, experts,
                torch.Generator().manual_seed(0), torch.device("cpu"))


def test_expert_set_has_one_absorbing_row_per_expert_episode(simple_experts):
    gail = make_gail(simple_experts, absorbing=True)
    assert len(gail.expert_inputs) == len(simple_experts) + int(simple_experts.dones.sum())
    assert int(gail.expert_inputs[:, -6].sum()) == 5  # the absorbing flag column
    assert len(make_gail(simple_experts, absorbing=False).expert_inputs) == len(simple_experts)


def auc(positive: np.ndarray, negative: np.ndarray) -> float:
    """Probability that a positive scores above a negative (Mann-Whitney U)."""
    ranks = np.concatenate([positive, negative]).argsort().argsort() + 1
    return float((ranks[: len(positive)].sum() - len(positive) * (len(positive) + 1) / 2)
                 / (len(positive) * len(negative)))


def test_discriminator_separates_expert_from_random_samples(dynamic_experts, random_samples):
    obs, actions, dones, _ = random_samples
    gail = make_gail(dynamic_experts)
    rng = np.random.default_rng(0)
    train, held = slice(0, len(actions) // 2), slice(len(actions) // 2, None)
    policy = gail.policy_inputs(obs[train], actions[train], int(dones[train].sum()))

    def held_out_auc() -> float:
        with torch.no_grad():
            expert = gail.disc(gail.expert_inputs).numpy()
            random = gail.disc(gail.policy_inputs(obs[held], actions[held], 0)).numpy()
        return auc(expert, random)

    before = held_out_auc()
    for _ in range(16):
        stats = gail.update(policy, rng)
    # Random actions are often expert-like, so perfect separation is impossible; the
    # gradient penalty also bounds D's slope.
    assert stats["gail/d_expert"] > 0.55 > 0.45 > stats["gail/d_policy"]
    assert held_out_auc() > max(0.7, before + 0.1)
    w_random, _, _ = gail.internal_rewards(obs[held], actions[held])
    w_expert, _, _ = gail.internal_rewards(dynamic_experts.observations,
                                           dynamic_experts.actions)
    # Action-centred w_in: uniform-random actions average to about zero at any state, the
    # expert's actions score above it.
    assert abs(float(w_random.mean())) < 0.05
    assert w_expert.mean() > w_random.mean() + 0.15


def test_internal_rewards_are_normalised_and_include_the_absorbing_state(simple_experts):
    gail = make_gail(simple_experts, reward_clip=5.0, normalize_reward=True,
                     centre_actions=False)
    w_in, w_absorbing, stats = gail.internal_rewards(simple_experts.observations,
                                                     simple_experts.actions)
    assert w_in.shape == (len(simple_experts),)
    assert abs(float(w_in.mean())) < 0.1 and abs(float(w_in.std()) - 1.0) < 0.1
    assert -5.0 <= w_absorbing <= 5.0
    assert 0.0 < stats["gail/d_absorbing"] < 1.0


def test_action_centring_keeps_the_preference_among_actions_and_drops_the_state_term(
        dynamic_experts, random_samples):
    obs, actions, dones, _ = random_samples
    rng = np.random.default_rng(0)
    plain = make_gail(dynamic_experts, normalize_reward=False, centre_actions=False)
    centred = make_gail(dynamic_experts, normalize_reward=False, centre_actions=True)
    policy = plain.policy_inputs(obs, actions, int(dones.sum()))
    for _ in range(4):
        plain.update(policy, rng)
    centred.disc.load_state_dict(plain.disc.state_dict())
    states = dynamic_experts.observations[:200]
    every = {a: centred.internal_rewards(states, np.full(len(states), a))[0] for a in range(5)}
    raw = {a: plain.internal_rewards(states, np.full(len(states), a))[0] for a in range(5)}
    total = sum(every.values())
    assert np.abs(total).max() < 1e-4  # each state's mean over the actions is removed
    for a in range(5):  # the same differences between actions, state by state
        np.testing.assert_allclose(every[a] - every[0], raw[a] - raw[0], atol=1e-5)
    state_term = sum(raw.values()) / 5  # what centring removes: it varies from state to state
    assert float(np.std(state_term)) > 1e-3


def test_discriminator_warm_up_trains_only_the_first_iteration(dynamic_experts, random_samples):
    obs, actions, dones, _ = random_samples
    policy_inputs = make_gail(dynamic_experts).policy_inputs(obs, actions, int(dones.sum()))
    cold, warm = make_gail(dynamic_experts), make_gail(dynamic_experts)
    cold_stats = cold.update(policy_inputs, np.random.default_rng(0))
    warm.update(policy_inputs, np.random.default_rng(0), epochs=20)
    warm_stats = warm.update(policy_inputs, np.random.default_rng(0))
    assert warm_stats["gail/d_loss"] < cold_stats["gail/d_loss"] - 0.05
    assert warm_stats["gail/d_expert"] > cold_stats["gail/d_expert"]


def test_the_closed_form_input_gradient_and_its_penalty_match_double_backprop():
    from sdrl.nn.networks import Discriminator

    disc = Discriminator(9, (16, 8), torch.Generator().manual_seed(3))
    inputs = torch.randn(64, disc.in_dim, generator=torch.Generator().manual_seed(4))
    leaf = inputs.clone().requires_grad_(True)
    (reference,) = torch.autograd.grad(disc(leaf).sum(), leaf, create_graph=True)
    closed = disc.input_gradient(inputs)
    assert torch.allclose(closed, reference, atol=1e-6)

    def weight_grads(grad: torch.Tensor) -> list[torch.Tensor]:
        penalty = ((grad.norm(2, dim=1) - 1.0) ** 2).mean()
        return list(torch.autograd.grad(penalty, list(disc.parameters()), allow_unused=True,
                                        retain_graph=True))

    pairs = zip(weight_grads(closed), weight_grads(reference), disc.parameters(), strict=True)
    for ours, theirs, weight in pairs:  # None: the biases only switch units on and off
        ours = torch.zeros_like(weight) if ours is None else ours
        theirs = torch.zeros_like(weight) if theirs is None else theirs
        assert torch.allclose(ours, theirs, atol=1e-6)


def test_the_logits_of_every_action_equal_five_forward_passes():
    disc = Discriminator(9, (16, 8), torch.Generator().manual_seed(5))
    obs = torch.randn(32, 9, generator=torch.Generator().manual_seed(6))
    every = disc.action_logits(obs)
    for action in range(5):
        inputs = disc_inputs(obs, torch.full((32,), action), torch.zeros(32, dtype=torch.bool),
                             state_only=False)
        assert torch.allclose(every[:, action], disc(inputs), atol=1e-6)
