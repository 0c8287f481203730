"""The PettingZoo AEC face: the parallel env with its vehicles acting in turn.

PettingZoo's ``parallel_to_aec`` collects the actions of ``vehicle_0 .. vehicle_{n-1}`` in
index order and steps the world once the last one has acted, so an AEC episode is the
parallel episode, step for step; ``state()``, ``state_space``, the render modes, the options
(``max_cycles`` too) and ``infos[agent]["metrics"]`` are those of
:class:`~warehouse.parallel.WarehouseParallelEnv`. Each action is checked at its agent's
turn, and stepping before ``reset`` or after the episode raises ``ResetNeededError``, as in
the gymnasium env. The module offers PettingZoo's ``env``, ``raw_env`` and ``parallel_env``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from warehouse.errors import ActionError, ResetNeededError
from warehouse.layout import Layout
from warehouse.parallel import WarehouseParallelEnv, agent_action, parallel_env
from warehouse.worlds import ScenarioName

__all__ = ["env", "parallel_env", "raw_env"]


class WarehouseAECEnv(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec`` of the parallel env, with the gymnasium env's errors."""

    def step(self, action: Any) -> None:
        if not getattr(self, "agents", None):
            raise ResetNeededError("reset the env before stepping it (not started, or its "
                                   "episode ended)")
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None:
                raise ActionError(f"{agent} has ended; step it with None (PettingZoo's dead "
                                  f"step), got {action!r}")
        else:
            action = agent_action(agent, action, self.unwrapped.env.core.action_names)
        super().step(action)


class _OrderEnforcing(OrderEnforcingWrapper):
    """PettingZoo's order checks, but a step before ``reset`` or after the episode is the
    wrapped env's ``ResetNeededError`` (PettingZoo asserts, or warns and ignores it)."""

    def step(self, action: Any) -> None:
        self._has_updated = True
        self.env.step(action)


def raw_env(
    scenario: ScenarioName | None = "dynamic",
    layout: Layout | str | Path | None = None,
    **options: Any,
) -> AECEnv:
    """The AEC env of a scenario or layout (options as the parallel env), unwrapped."""
    return WarehouseAECEnv(WarehouseParallelEnv(scenario=scenario, layout=layout, **options))


def env(
    scenario: ScenarioName | None = "dynamic",
    layout: Layout | str | Path | None = None,
    **options: Any,
) -> AECEnv:
    """:func:`raw_env` behind PettingZoo's ``OrderEnforcingWrapper`` (reset before step)."""
    return _OrderEnforcing(raw_env(scenario=scenario, layout=layout, **options))
