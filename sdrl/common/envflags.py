"""The env flags every sdrl command shares, as :class:`~warehouse.spec.EnvSpec` options.

``python -m sdrl.train`` and ``tools/gen_experts.py`` both take ``--n-vehicles``,
``--n-cargo``, ``--min-size``, ``--max-size``, ``--max-steps``, ``--guidance`` and
``--assignment``; this one
function turns them into the spec's options, so a trainer's env, the expert dataset it
asks for (and that dataset's cache key), the checkpoint's saved config, the evaluation and
the replay all describe the same worlds. A flag left unset (None) is not an option at all:
the scenario's own value applies and the spec (and its cache key) stays as before.
"""

from __future__ import annotations

from typing import Any, Literal

from sdrl.errors import SdrlError
from warehouse.errors import ConfigError
from warehouse.worlds import world, worlds

TrainAssignment = Literal["nearest", "greedy"]
"""The assignments training and expert generation take (tours needs a planner per episode,
which deployment runs: :mod:`sdrl.common.assigning`)."""


def env_options(
    scenario: str | None,
    *,
    n_vehicles: int | None = None,
    n_cargo: int | None = None,
    min_size: int | None = None,
    max_size: int | None = None,
    max_steps: int | None = None,
    guidance: bool | None = None,
    assignment: TrainAssignment | None = None,
    error: type[SdrlError] = SdrlError,
) -> dict[str, Any]:
    """The :class:`EnvSpec` options the flags set.

    Counts imply ``randomize`` in worlds of one layout (vehicles and cargo are then drawn
    from the layout's zones at every reset; worlds with a fresh layout every episode always
    draw them); world sizes need a world whose source takes them (``procedural``).

    Raises:
        error: an unknown scenario, or world sizes given for a world without them.
    """
    try:
        entry = world(scenario)
    except ConfigError as exc:
        raise error(str(exc)) from None
    sizes = {k: v for k, v in (("min_size", min_size), ("max_size", max_size)) if v is not None}
    if sizes and not set(sizes) <= entry.source_options:
        sized = [w.name for w in worlds() if set(sizes) <= w.source_options]
        raise error(f"--min-size and --max-size need --scenario {' or '.join(sized)}")
    options: dict[str, Any] = {
        k: v for k, v in (("n_vehicles", n_vehicles), ("n_cargo", n_cargo)) if v is not None
    }
    if options and not entry.fresh_layouts:
        options["randomize"] = True  # counts are drawn at every reset
    if max_steps is not None:
        options["max_steps"] = max_steps
    if guidance is not None:
        options["guidance"] = guidance
    if assignment is not None:
        options["assignment"] = assignment
    return {**options, **sizes}
