"""Networks over per-vehicle observations: actor, critic, discriminator and Q networks.

All vehicles share one set of parameters (IPPO-style): a batch is any number of per-vehicle
observations ``(N, obs_dim)``. Layers use orthogonal initialisation (the PPO
implementation details of Engstrom et al. 2020), drawn from an explicit
``torch.Generator`` so that a seed fixes every weight.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

from warehouse.actions import NUM_ACTIONS


def mlp(
    in_dim: int,
    hidden_sizes: tuple[int, ...],
    out_dim: int,
    generator: torch.Generator,
    out_gain: float = 1.0,
    activation: type[nn.Module] = nn.Tanh,
) -> nn.Sequential:
    """A multilayer perceptron with orthogonal weights and zero biases.

    Args:
        in_dim: input width.
        hidden_sizes: widths of the hidden layers.
        out_dim: output width.
        generator: source of the initial weights.
        out_gain: gain of the output layer (0.01 for policy logits, 1 for values).
        activation: hidden nonlinearity.
    """
    layers: list[nn.Module] = []
    width = in_dim
    for size in hidden_sizes:
        layers += [_linear(width, size, math.sqrt(2.0), generator), activation()]
        width = size
    layers.append(_linear(width, out_dim, out_gain, generator))
    return nn.Sequential(*layers)


def _linear(in_dim: int, out_dim: int, gain: float, generator: torch.Generator) -> nn.Linear:
    layer = nn.Linear(in_dim, out_dim)
    nn.init.orthogonal_(layer.weight, gain=gain, generator=generator)
    nn.init.zeros_(layer.bias)
    return layer


def draw_uniform(shape: tuple[int, ...], generator: torch.Generator,
                 device: torch.device) -> torch.Tensor:
    """Uniforms in [0, 1) of ``shape`` from ``generator`` (on its own device), on ``device``."""
    return torch.rand(shape, generator=generator, device=generator.device).to(device)


def _inverse_cdf(probs: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One index per row of ``probs``: one uniform against the cumulative probabilities,
    several times cheaper than ``torch.multinomial`` for the small batches of a rollout.
    The uniforms are drawn where ``generator`` lives (the run's CPU generator) and moved
    to the device of ``probs``: the same draws on every device."""
    u = draw_uniform((len(probs), 1), generator, probs.device)
    return (probs.cumsum(-1) < u).sum(-1).clamp_(max=probs.shape[-1] - 1)


def sample_actions(logits: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One action per row of ``logits`` (or log-probabilities), drawn with ``generator``."""
    return _inverse_cdf(torch.softmax(logits, dim=-1), generator)


def sample_with_log_prob(
    logits: torch.Tensor, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sampled actions and their log-probabilities, from one ``log_softmax``."""
    log_probs = torch.log_softmax(logits, dim=-1)
    actions = _inverse_cdf(log_probs.exp(), generator)
    return actions, log_probs.gather(1, actions[:, None]).squeeze(1)


class Actor(nn.Module):
    """The policy: per-vehicle observation to logits over the env's five actions."""

    def __init__(self, obs_dim: int, hidden_sizes: tuple[int, ...], generator: torch.Generator):
        super().__init__()
        self.obs_dim, self.hidden_sizes = obs_dim, tuple(hidden_sizes)
        self.net = mlp(obs_dim, hidden_sizes, NUM_ACTIONS, generator, out_gain=0.01)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    def payload(self) -> dict[str, object]:
        """What a checkpoint stores to rebuild the policy (:meth:`from_payload`)."""
        return {
            "obs_dim": self.obs_dim,
            "hidden_sizes": list(self.hidden_sizes),
            "state": self.state_dict(),
        }

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> Actor:
        """The policy stored by :meth:`payload`."""
        hidden = tuple(int(size) for size in payload["hidden_sizes"])
        actor = cls(int(payload["obs_dim"]), hidden, torch.Generator())
        actor.load_state_dict(payload["state"])
        return actor


class ActorCritic(nn.Module):
    """The actor and a critic over the same per-vehicle observation.

    Separate MLPs by default (CleanRL's PPO). With ``shared_trunk`` the critic is the actor's
    hidden layers plus its own linear value head (CleanRL's Atari agent), which halves the
    update's work; the actor alone is still a plain :class:`Actor`, so its checkpoints and
    exports are the same either way.
    """

    def __init__(self, obs_dim: int, hidden_sizes: tuple[int, ...], generator: torch.Generator,
                 shared_trunk: bool = False):
        super().__init__()
        self.actor = Actor(obs_dim, hidden_sizes, generator)
        self.shared_trunk = shared_trunk
        if shared_trunk:
            trunk = list(self.actor.net)[:-1]
            self.critic = nn.Sequential(*trunk, _linear(hidden_sizes[-1], 1, 1.0, generator))
        else:
            self.critic = mlp(obs_dim, hidden_sizes, 1, generator, out_gain=1.0)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """``(N,)`` state values."""
        return self.critic(obs).squeeze(-1)

    def evaluate(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Log-probabilities of ``actions``, policy entropies and values, each ``(N,)``."""
        if self.shared_trunk:
            features = self.critic[:-1](obs)
            logits, values = self.actor.net[-1](features), self.critic[-1](features).squeeze(-1)
        else:
            logits, values = self.actor(obs), self.value(obs)
        log_probs = torch.log_softmax(logits, dim=-1)
        chosen = log_probs.gather(1, actions.long().unsqueeze(1)).squeeze(1)
        entropy = -(log_probs.exp() * log_probs).sum(-1)
        return chosen, entropy, values


class QNetwork(nn.Module):
    """Per-vehicle observation to one soft Q-value per action (discrete SAC)."""

    def __init__(self, obs_dim: int, hidden_sizes: tuple[int, ...], generator: torch.Generator):
        super().__init__()
        self.net = mlp(obs_dim, hidden_sizes, NUM_ACTIONS, generator, activation=nn.ReLU)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class Discriminator(nn.Module):
    """D(s, a): the logit of the probability that a sample came from the expert.

    The input is the observation, an absorbing-state flag (Kostrikov et al. 2019) and,
    unless ``state_only``, the one-hot action; see :mod:`sdrl.learners.gail`.
    """

    def __init__(
        self,
        obs_dim: int,
        hidden_sizes: tuple[int, ...],
        generator: torch.Generator,
        state_only: bool = False,
    ):
        super().__init__()
        self.state_only = state_only
        self.in_dim = obs_dim + 1 + (0 if state_only else NUM_ACTIONS)
        self.net = mlp(self.in_dim, hidden_sizes, 1, generator, activation=nn.ReLU)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """``(N,)`` logits of already assembled inputs (:func:`sdrl.learners.gail.disc_inputs`)."""
        return self.net(inputs).squeeze(-1)

    def action_logits(self, obs: torch.Tensor) -> torch.Tensor:
        """``(N, NUM_ACTIONS)`` logits of each (non-absorbing) observation with every action.

        The first layer's product with the observation is computed once and each action
        adds its own column of weights, instead of five forward passes over five assembled
        input batches (the same sums in another order).
        """
        if self.state_only:
            raise ValueError("a state-only discriminator does not score actions")
        first = self.net[0]
        assert isinstance(first, nn.Linear)
        obs_dim = self.in_dim - 1 - NUM_ACTIONS
        shared = obs @ first.weight[:, :obs_dim].T + first.bias
        columns = first.weight[:, obs_dim + 1:].T  # (NUM_ACTIONS, hidden): one-hot rows
        hidden = shared[:, None, :] + columns[None, :, :]
        return self.net[1:](hidden).squeeze(-1)

    def input_gradient(self, inputs: torch.Tensor) -> torch.Tensor:
        """``(N, in_dim)`` gradients of the logits with respect to the inputs, in closed form.

        For a ReLU MLP ``f(x) = w_L relu(W_{L-1} ... relu(W_1 x))`` the gradient is
        ``((w_L * m_{L-1}) W_{L-1} * ... * m_1) W_1`` with ``m_i`` the masks of the units
        that are on at ``x``. Built from plain products, it is differentiable in the
        weights with one ordinary backward pass, where ``torch.autograd.grad(...,
        create_graph=True)`` would record and replay a double-backward graph (the gradient
        penalty runs 1.6-1.8x as fast, measured; equal to autograd, tested).
        """
        linears = [layer for layer in self.net if isinstance(layer, nn.Linear)]
        masks = []
        hidden = inputs
        for linear in linears[:-1]:
            pre = linear(hidden)
            masks.append(pre > 0)
            hidden = torch.relu(pre)
        grad = linears[-1].weight.expand(len(inputs), -1)
        for linear, mask in zip(reversed(linears[:-1]), reversed(masks), strict=True):
            grad = (grad * mask) @ linear.weight
        return grad
