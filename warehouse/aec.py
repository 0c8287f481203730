"""The PettingZoo AEC face: the parallel env with its vehicles acting in turn.

PettingZoo's ``parallel_to_aec`` collects the actions of ``vehicle_0 .. vehicle_{n-1}`` in
index order and steps the world once the last one has acted, so an AEC episode is the
parallel episode, step for step; ``state()``, ``state_space``, the render modes and
``infos[agent]["metrics"]`` are those of :class:`~warehouse.parallel.WarehouseParallelEnv`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from warehouse.layout import Layout
from warehouse.parallel import WarehouseParallelEnv
from warehouse.worlds import ScenarioName


def raw_env(
    scenario: ScenarioName | None = "dynamic",
    layout: Layout | str | Path | None = None,
    **options: Any,
) -> AECEnv:
    """The AEC env of a scenario or layout (options as the gymnasium env), unwrapped."""
    return parallel_to_aec_wrapper(
        WarehouseParallelEnv(scenario=scenario, layout=layout, **options)
    )


def env(
    scenario: ScenarioName | None = "dynamic",
    layout: Layout | str | Path | None = None,
    **options: Any,
) -> AECEnv:
    """:func:`raw_env` behind PettingZoo's ``OrderEnforcingWrapper`` (reset before step)."""
    return OrderEnforcingWrapper(raw_env(scenario=scenario, layout=layout, **options))
