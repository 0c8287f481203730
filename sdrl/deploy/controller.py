"""Drive any warehouse env with a trained policy under a collision shield.

::

    policy = sdrl.load_policy("runs/x/checkpoints/best.pt")
    env = policy.env.make_vec(8)                      # or .make(), or a PettingZoo env
    controller = sdrl.Controller(policy, env, shield="pibt")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(controller(obs))               # the shielded joint action

or play whole episodes in one call: ``sdrl.drive(policy, env, shield="pibt", seed=0)``.

The controller turns the policy's logits into preferences over the five actions (the
proposed action first, then the others by probability) and hands them, with the vehicles'
cells, the grid and their goals read from the env's engine
(:class:`sdrl.common.shielding.Shielder`), to a shield of :mod:`planners.shield`:

* ``none``: the proposed actions, unchanged (the engine counts their collisions);
* ``naive``: a move that would collide becomes a wait;
* ``pibt``: CS-PIBT with the swap operation, priorities from the time since a vehicle last
  progressed and the policy's confidence; a vehicle with no progress for
  ``fallback.patience`` steps is driven by the planner's shortest-path ranking for
  ``fallback.window`` steps (:mod:`planners.shield.fallback`).

The engine still resolves every step and counts collisions, so a shielded run's zero
collisions is the same zero the planners score.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import torch

from planners.shield import FallbackConfig, ShieldName
from sdrl.common.shielding import Shielder, engine_of
from sdrl.deploy.policy import Policy
from sdrl.errors import SdrlError
from sdrl.nn.networks import sample_actions


@dataclass(frozen=True)
class ControllerConfig:
    """How proposals are drawn and shielded."""

    shield: ShieldName = "pibt"
    """none, naive or pibt (:data:`planners.shield.SHIELDS`)."""
    greedy: bool = True
    """Propose the most likely action; False samples it (with the controller's generator)."""
    swap: bool = True
    """pibt: the swap operation for corridors."""
    fallback: FallbackConfig = field(default_factory=FallbackConfig)
    """pibt: when a stuck vehicle is handed to the planner."""


class Controller:
    """A policy driving one env under a shield (see the module doc).

    Args:
        policy: the trained policy.
        env: the env it drives (any face; its engine is read, never changed).
        shield: none, naive or pibt (overrides ``config.shield``).
        config: the other options.
        generator: the source of sampled proposals (``config.greedy`` False).
    """

    def __init__(self, policy: Policy, env: Any, shield: ShieldName | None = None,
                 config: ControllerConfig | None = None,
                 generator: torch.Generator | None = None):
        config = config or ControllerConfig()
        if shield is not None:
            config = replace(config, shield=shield)
        if not config.greedy and generator is None:
            raise SdrlError("a sampling controller needs generator=torch.Generator()."
                            "manual_seed(s)")
        self.policy, self.config, self.generator = policy, config, generator
        self.agents: tuple[str, ...] | None = getattr(env, "possible_agents", None)
        self.shielder = Shielder(engine_of(env), config.shield, config.swap, config.fallback)

    def __call__(self, obs: Any) -> Any:
        """The shielded actions for the env face's observations: an ``(n, obs_dim)`` array
        gives ``(n,)`` actions, ``(B, n, obs_dim)`` gives ``(B, n)``, a PettingZoo dict a
        dict."""
        if isinstance(obs, Mapping):
            if self.agents is None:
                raise SdrlError("a dict of observations needs a PettingZoo env")
            joint = self.joint(np.stack([obs[a] for a in self.agents])[None])[0]
            return {a: int(joint[i]) for i, a in enumerate(self.agents)}
        array = np.asarray(obs, dtype=np.float32)
        if array.ndim == 2:
            return self.joint(array[None])[0]
        return self.joint(array)

    def joint(self, obs: npt.ArrayLike) -> np.ndarray:
        """``(B, n)`` int64 shielded actions for ``(B, n, obs_dim)`` observations."""
        core = self.shielder.core
        shape = (core.num_envs, core.n_vehicles)
        logits = torch.from_numpy(self.policy.logits(obs).reshape(-1, 5))
        if self.config.greedy or self.generator is None:
            proposed = logits.argmax(-1)
        else:
            proposed = sample_actions(logits, self.generator)
        actions = proposed.numpy().reshape(shape).astype(np.int64)
        if self.config.shield != "pibt":
            return self.shielder(actions)
        return self.shielder(actions, torch.softmax(logits, -1).numpy().reshape(*shape, 5))

    @property
    def handovers(self) -> np.ndarray:
        """``(B,)`` handovers to the planner in each env's current episode."""
        return self.shielder.handovers

    @property
    def planner_share(self) -> np.ndarray:
        """``(B,)`` the share of vehicle-steps the planner drove in each env's episode."""
        return self.shielder.planner_share

    @property
    def changed_share(self) -> float:
        """The share of proposed actions the shield changed so far."""
        return self.shielder.changed / max(self.shielder.decided, 1)


def drive(policy: Policy, env: Any, *, shield: ShieldName = "pibt", seed: int | None = None,
          config: ControllerConfig | None = None, max_steps: int | None = None
          ) -> dict[str, Any]:
    """Play one episode of a gymnasium warehouse env, or a PettingZoo parallel env, with
    ``policy`` under ``shield``; returns the env's end-of-episode ``metrics`` with the
    handovers and the share of actions the shield changed.

    Raises:
        SdrlError: a vector env (drive it step by step with a :class:`Controller`), or the
            episode did not end within ``max_steps``.
    """
    controller = Controller(policy, env, shield, config)
    if controller.shielder.core.num_envs != 1:
        raise SdrlError("drive plays one episode of a single env; step a vector env with "
                        "Controller(policy, envs) instead")
    obs, _ = env.reset(seed=seed)
    for _ in range(max_steps if max_steps is not None else 10**9):
        obs, _, terminated, truncated, info = env.step(controller(obs))
        if controller.agents is not None:  # PettingZoo: per-agent dicts
            info = next(iter(info.values()), {})
            terminated, truncated = any(terminated.values()), any(truncated.values())
        if terminated or truncated:
            return {**info.get("metrics", {}), "handovers": int(controller.handovers[0]),
                    "planner_share": float(controller.planner_share[0]),
                    "shield_changed": controller.changed_share}
    raise SdrlError(f"the episode did not end within max_steps={max_steps}")
