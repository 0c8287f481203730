"""Snapshots of the engine's per-env state, as plain arrays and JSON.

A snapshot is ``{"num_envs": B, "arrays": {name: array}, "rngs": str}``: copies of the
engine's mutable per-env arrays (env axis first) and, as JSON, the ``bit_generator.state`` of
each env's generator. It holds no Python objects of the engine, so it can go into a
checkpoint without pickling and be restored into a fresh engine of the same kind.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from warehouse.errors import StateError

SNAPSHOT_KEYS = ("num_envs", "arrays", "rngs")


def take_snapshot(
    num_envs: int, arrays: Mapping[str, np.ndarray], rngs: Sequence[np.random.Generator]
) -> dict[str, Any]:
    """A snapshot of ``num_envs`` envs: copies of ``arrays`` and the generators' states."""
    return {
        "num_envs": num_envs,
        "arrays": {name: np.array(value) for name, value in arrays.items()},
        "rngs": json.dumps([rng.bit_generator.state for rng in rngs]),
    }


def check_snapshot(
    snapshot: Any, current: Mapping[str, np.ndarray], rngs: Sequence[np.random.Generator]
) -> tuple[dict[str, np.ndarray], list[dict[str, Any]]]:
    """The arrays (cast to the current dtypes) and generator states of a snapshot that fits.

    Everything is checked before anything is returned, so a caller that restores only
    after this returns never restores half a snapshot.

    Args:
        snapshot: as made by :func:`take_snapshot`.
        current: the engine's arrays by name, which the snapshot's must match in shape.
        rngs: the engine's generators, one per env.

    Raises:
        StateError: naming the first field that is missing, unknown or does not fit.
    """
    if not isinstance(snapshot, Mapping):
        raise StateError(
            f"a snapshot must be a dict with keys {', '.join(SNAPSHOT_KEYS)}, "
            f"got {type(snapshot).__name__}"
        )
    for key in SNAPSHOT_KEYS:
        if key not in snapshot:
            raise StateError(f"snapshot lacks the field '{key}'")
    if snapshot["num_envs"] != len(rngs):
        raise StateError(
            f"snapshot field 'num_envs' is {snapshot['num_envs']!r}, this engine has "
            f"{len(rngs)} envs"
        )
    saved = snapshot["arrays"]
    if not isinstance(saved, Mapping):
        raise StateError("snapshot field 'arrays' must be a dict of arrays by name")
    unknown = sorted(set(saved) - set(current))
    if unknown:
        raise StateError(
            f"snapshot array '{unknown[0]}' is not part of this engine's state (another motion "
            f"model?); it holds: {', '.join(current)}"
        )
    arrays: dict[str, np.ndarray] = {}
    for name, target in current.items():
        if name not in saved:
            raise StateError(f"snapshot field 'arrays' lacks the state array '{name}'")
        try:
            value = np.asarray(saved[name]).astype(target.dtype)
        except (TypeError, ValueError) as exc:
            raise StateError(
                f"snapshot array '{name}' cannot be cast to {target.dtype}: {exc}"
            ) from None
        if value.shape != target.shape:
            raise StateError(
                f"snapshot array '{name}' has shape {value.shape}, this engine's has shape "
                f"{target.shape} (another layout, batch size or option?)"
            )
        arrays[name] = value
    return arrays, _generator_states(snapshot["rngs"], rngs)


def _generator_states(text: Any, rngs: Sequence[np.random.Generator]) -> list[dict[str, Any]]:
    try:
        states = json.loads(text)
    except (TypeError, ValueError):
        raise StateError(
            "snapshot field 'rngs' must be the JSON list of generator states"
        ) from None
    if not isinstance(states, list) or len(states) != len(rngs):
        raise StateError(f"snapshot field 'rngs' must list {len(rngs)} generator states")
    for i, (rng, state) in enumerate(zip(rngs, states, strict=True)):
        # A throwaway generator of the same kind validates the state without touching ``rng``.
        probe = type(rng.bit_generator)()
        try:
            probe.state = state
        except (TypeError, ValueError, KeyError):
            raise StateError(
                f"snapshot field 'rngs[{i}]' is not a {type(probe).__name__} generator state"
            ) from None
    return states
