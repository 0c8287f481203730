"""Range checks of the planners' numeric arguments, shared by the solvers and the CLI.

NaN passes every ``<= 0`` test and an infinite time limit is no limit, so time limits,
weights and seeds are checked here to be finite and in range before any search starts.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import cast

from planners.errors import InstanceError

MAX_TIME_LIMIT = 1_000_000.0
"""Longest time limit in seconds (11.6 days): OMPL turns its budget into a ``std::chrono``
duration in nanoseconds, which a huge double overflows (a 1e12 s budget stops at once)."""
MAX_WEIGHT = 1000.0
"""Largest ECBS weight: at 1000 the focal lists already hold (nearly) every node."""
MAX_SEED = 2**64 - 2
"""Largest seed: OMPL is seeded with ``seed + 1`` (it refuses 0) as an unsigned 64-bit
integer, and the grid solvers take the same range."""


def check_range(
    name: str, value: object, low: float, high: float, *, above: bool = False,
    integer: bool = False,
) -> None:
    """Raise :class:`InstanceError` unless ``value`` is a number (an ``integer``) in ``[low,
    high]``, or in ``(low, high]`` when it must be ``above`` ``low``; the bounds are finite,
    so NaN and the infinities never pass."""
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, Integral if integer else Real):
        raise InstanceError(f"{name} must be {kind}, got {value!r}")
    number = cast(float, value)  # a Real compares exactly, and NaN fails every comparison
    if not ((low < number) if above else (low <= number)) or not number <= high:
        interval = f"{'(' if above else '['}{_shown(low)}, {_shown(high)}]"
        raise InstanceError(f"{name} must be {kind} in {interval}, got {value!r}")


def _shown(bound: float) -> str:
    return str(bound) if isinstance(bound, int) else f"{bound:g}"


def check_time_limit(value: object, name: str = "time_limit") -> None:
    """Raise :class:`InstanceError` unless ``value`` is a time limit in ``(0, MAX_TIME_LIMIT]``
    seconds."""
    check_range(name, value, 0.0, MAX_TIME_LIMIT, above=True)


def check_budget(value: object, name: str = "time_limit") -> None:
    """Raise :class:`InstanceError` unless ``value`` is what is left of a budget, in ``[0,
    MAX_TIME_LIMIT]`` seconds: a spent one (0) times out at once, as the tour planner's last
    stages may."""
    check_range(name, value, 0.0, MAX_TIME_LIMIT)


def check_weight(value: object, name: str = "weight") -> None:
    """Raise :class:`InstanceError` unless ``value`` is an ECBS weight in ``[1, MAX_WEIGHT]``."""
    check_range(name, value, 1.0, MAX_WEIGHT)


def check_seed(value: object, name: str = "seed") -> None:
    """Raise :class:`InstanceError` unless ``value`` is an integer seed in ``[0, MAX_SEED]``."""
    check_range(name, value, 0, MAX_SEED, integer=True)
