"""Which cargo each vehicle aims at (``EnvConfig.assignment``), as batched array operations.

* ``greedy``: a unique vehicle-to-cargo matching, built by repeatedly taking the closest
  unmatched ``(vehicle, cargo)`` pair, ties broken by vehicle then cargo index. One round is
  one ``argmin`` over each env's flattened ``(n, k)`` distances for all envs at once, and
  there are at most ``min(n, k)`` rounds. (Matching every locally dominant pair per round
  gives the same matching in fewer rounds, but its column reductions cost more: measured
  about 3x slower at 64 envs x 16 vehicles x 32 cargo.)
* ``tours``: each vehicle's alive owned cargo of lowest rank, from a plan set per env.

Vehicles left without a target (more vehicles than free cargo) take their nearest alive
cargo, ties by index, as the ``nearest`` observation does.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from warehouse.errors import ConfigError
from warehouse.observe import nearest_cargo

_NO_RANK = np.iinfo(np.int64).max


def _sentinel(dtype: np.dtype) -> float | int:
    """A distance above every real one (``FAR`` included) of the given dtype."""
    return np.inf if np.issubdtype(dtype, np.floating) else int(np.iinfo(np.int64).max)


def greedy_matching(dist: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """The greedy matching by ascending ``(distance, vehicle, cargo)``.

    Args:
        dist: ``(B, n, k)`` distances (integer or float).
        allowed: ``(B, n, k)`` bool, the pairs that may be matched.

    Returns:
        ``(B, n)`` int64 matched cargo of each vehicle, -1 where it has none.
    """
    b, n, k = dist.shape
    sentinel = _sentinel(dist.dtype)
    cube = np.where(allowed, dist, sentinel)
    pairs = cube.reshape(b, n * k)  # row-major: argmin's first minimum is (vehicle, cargo) order
    target = np.full((b, n), -1, dtype=np.int64)
    rows = np.arange(b)
    for _ in range(min(n, k)):
        best = pairs.argmin(axis=1)
        found = pairs[rows, best] < sentinel
        if not found.any():
            break
        vehicle, cargo = np.divmod(best, k)
        # an env with nothing left to match rewrites its own values (vehicle 0, all sentinel)
        target[rows, vehicle] = np.where(found, cargo, target[rows, vehicle])
        cube[rows, vehicle, :] = sentinel
        cube[rows, :, cargo] = sentinel
    return target


def tour_targets(owner: np.ndarray, rank: np.ndarray, alive: np.ndarray,
                 n_vehicles: int) -> np.ndarray:
    """``(B, n)`` each vehicle's alive owned cargo of lowest rank (ties: lowest index), -1
    where it owns none; ``owner`` and ``rank`` are ``(B, k)`` (owner -1: nobody's)."""
    owned = (owner[:, None, :] == np.arange(n_vehicles)[:, None]) & alive[:, None, :]
    first = np.where(owned, rank[:, None, :], _NO_RANK).argmin(axis=2)
    return np.where(owned.any(axis=2), first, -1)


def assign(dist: np.ndarray, alive: np.ndarray, fixed: np.ndarray | None = None) -> np.ndarray:
    """``(B, n)`` every vehicle's target cargo.

    Args:
        dist: ``(B, n, k)`` distances, ``FAR`` for collected cargo.
        alive: ``(B, k)`` uncollected cargo.
        fixed: ``(B, n)`` targets already chosen (a tour's), -1 for the vehicles to match
            greedily among the alive cargo no fixed target holds.
    """
    allowed = np.broadcast_to(alive[:, None, :], dist.shape)
    if fixed is not None:
        held = np.zeros_like(alive)
        env, vehicle = np.nonzero(fixed >= 0)
        held[env, fixed[env, vehicle]] = True
        allowed = allowed & (fixed < 0)[:, :, None] & ~held[:, None, :]
    target = greedy_matching(dist, allowed)
    if fixed is not None:
        target = np.where(fixed >= 0, fixed, target)
    return np.where(target < 0, dist.argmin(axis=2), target)


def target_first(dist: np.ndarray, target: np.ndarray,
                 count: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` cargoes a vehicle observes: its target, then its nearest others.

    Args:
        dist: ``(B, n, k)`` distances, ``FAR`` for collected cargo.
        target: ``(B, n)`` each vehicle's target.
        count: how many to return (at most ``k``).

    Returns:
        ``(index, distance)``, both ``(B, n, count)`` as :func:`nearest_cargo` gives them.
    """
    is_target = np.arange(dist.shape[2]) == target[..., None]
    index, near = nearest_cargo(np.where(is_target, -1, dist), count)  # -1 sorts first
    near[..., 0] = np.take_along_axis(dist, target[..., None], axis=2)[..., 0]
    return index, near


def plan_arrays(tours: Sequence[Sequence[int]], n_cargo: int) -> tuple[np.ndarray, np.ndarray]:
    """``(owner, rank)`` ``(k,)`` of per-vehicle visiting orders (a planner's
    ``TourAssignment.tours``): cargo ``tours[v][r]`` gets owner ``v`` and rank ``r``; a cargo
    in no tour gets owner -1.

    Raises:
        ConfigError: a cargo index is out of range or appears in two places.
    """
    owner = np.full(n_cargo, -1, dtype=np.int64)
    rank = np.zeros(n_cargo, dtype=np.int64)
    for vehicle, tour in enumerate(tours):
        for position, cargo in enumerate(tour):
            if not 0 <= cargo < n_cargo or owner[cargo] >= 0:
                raise ConfigError(f"tours[{vehicle}][{position}] = {cargo} must be a cargo index "
                                  f"in [0, {n_cargo}) listed once")
            owner[cargo], rank[cargo] = vehicle, position
    return owner, rank


def check_tours(envs: object, owner: object, rank: object, num_envs: int, n_vehicles: int,
                n_cargo: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``set_tours`` arguments as int64 arrays, or a :class:`ConfigError` naming the one
    that does not fit: ``envs`` env indices ``(b,)``, ``owner`` ``(b, k)`` vehicle indices or
    -1, ``rank`` ``(b, k)`` non-negative."""
    index = np.asarray(envs)
    if index.size == 0:
        index = index.astype(np.int64).reshape(0)
    if index.ndim != 1 or index.dtype.kind not in "iu" or (
            (index < 0) | (index >= num_envs)).any():
        raise ConfigError(f"set_tours: envs must be a list of env indices in [0, {num_envs}), "
                          f"got {envs!r}")
    shape = (len(index), n_cargo)
    out = [index.astype(np.int64)]
    for name, value, low, high in (("owner", owner, -1, n_vehicles - 1),
                                   ("rank", rank, 0, _NO_RANK - 1)):
        array = np.asarray(value)
        if array.shape != shape or array.dtype.kind not in "iu":
            raise ConfigError(f"set_tours: {name} must be integers of shape {shape} (envs, "
                              f"cargo), got {array.dtype} {array.shape}")
        if array.size and (array.min() < low or array.max() > high):
            raise ConfigError(f"set_tours: {name} values must be in [{low}, {high}], got "
                              f"{array.min()}..{array.max()}")
        out.append(array.astype(np.int64))
    return out[0], out[1], out[2]


def min_cost_matching(cost: np.ndarray) -> np.ndarray:
    """The matching of least total cost of every row of ``cost`` to a distinct column
    (every column when there are fewer columns than rows).

    The Hungarian method with potentials (shortest augmenting paths, ``O(r^2 c)`` for ``r``
    rows and ``c >= r`` columns), each augmenting search one vector operation per column it
    fixes; a wide problem is solved transposed.

    Args:
        cost: ``(r, c)`` finite costs.

    Returns:
        ``(r,)`` int64 matched column of each row, -1 for the rows left unmatched.
    """
    cost = np.asarray(cost, dtype=np.float64)
    rows, cols = cost.shape
    if rows > cols:
        by_column = min_cost_matching(cost.T)
        match = np.full(rows, -1, dtype=np.int64)
        matched = by_column >= 0
        match[by_column[matched]] = np.flatnonzero(matched)
        return match
    u, v = np.zeros(rows + 1), np.zeros(cols + 1)
    owner = np.zeros(cols + 1, dtype=np.int64)  # owner[j]: the row (1-based) holding column j
    way = np.zeros(cols + 1, dtype=np.int64)
    for row in range(1, rows + 1):
        owner[0], column = row, 0
        slack = np.full(cols + 1, np.inf)
        used = np.zeros(cols + 1, dtype=bool)
        while True:
            used[column] = True
            here = owner[column]
            reduced = cost[here - 1] - u[here] - v[1:]
            better = ~used[1:] & (reduced < slack[1:])
            slack[1:][better] = reduced[better]
            way[1:][better] = column
            open_slack = np.where(used[1:], np.inf, slack[1:])
            nearest = int(np.argmin(open_slack)) + 1
            delta = open_slack[nearest - 1]
            u[owner[used]] += delta
            v[used] -= delta
            slack[~used] -= delta
            column = nearest
            if owner[column] == 0:
                break
        while column:
            previous = way[column]
            owner[column] = owner[previous]
            column = previous
    match = np.full(rows, -1, dtype=np.int64)
    held = np.flatnonzero(owner[1:]) + 1
    match[owner[held] - 1] = held - 1
    return match
