"""Loading expert datasets as per-vehicle transitions for GAIL and BC.

Every episode is checked as it is read (the layout is :mod:`sdrl.experts.minari_io`'s):
observations ``(T + 1, n, d)`` and finite, the same ``d`` in every episode, actions ``(T, n)``
integers in ``0..4``, the per-vehicle rewards (when stored) ``(T + 1, n)``, finite and
averaging to the episode's ``rewards``. A dataset that fails is a :class:`DataError` naming
the episode, never NaN or out-of-range actions handed to a learner. Before Minari opens a
dataset, its ``total_episodes`` and ``total_steps`` (which Minari allocates by) must be
counts that fit the data file: a forged count is refused, not allocated. The loader never
calls Minari's ``recover_environment``, which would import and run whatever
``entry_point`` a dataset names.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import minari
import numpy as np

from planners.registry import from_saved
from sdrl.errors import DataError
from sdrl.experts.cache import default_cache_dir
from sdrl.experts.minari_io import ENV_SPEC_KEY, VEHICLE_REWARDS_KEY, minari_root
from warehouse.actions import NUM_ACTIONS
from warehouse.spec import EnvSpec


@dataclass(frozen=True)
class ExpertTransitions:
    """Expert transitions, one row per vehicle and step (vehicles share one policy).

    Attributes:
        observations: ``(N, obs_dim)`` float32.
        actions: ``(N,)`` int64 env actions (of the motion model the dataset was recorded in).
        next_observations: ``(N, obs_dim)`` float32.
        dones: ``(N,)`` bool, True on the last step of an episode that terminated.
        episode_ids: ``(N,)`` int64, the Minari episode of each row.
        metadata: dataset facts: ``scenario``, ``layout``, ``layout_hash``, ``env_id``,
            ``obs_dim``, ``n_vehicles``, ``planner``, ``expert_steps`` (mean env steps per
            episode), ``episodes``.
        env: the spec of the env the episodes were recorded in (None for a dataset that
            does not record one).
        rewards: ``(N,)`` float32, each vehicle's own env reward of the step (None for a
            dataset without per-vehicle rewards, e.g. one of generator version 2).
    """

    observations: np.ndarray
    actions: np.ndarray
    next_observations: np.ndarray
    dones: np.ndarray
    episode_ids: np.ndarray
    metadata: dict[str, Any]
    env: EnvSpec | None = None
    rewards: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.actions)
        shapes = {
            "observations": self.observations.shape[:1],
            "next_observations": self.next_observations.shape[:1],
            "dones": self.dones.shape,
            "episode_ids": self.episode_ids.shape,
        }
        if self.rewards is not None:
            shapes["rewards"] = self.rewards.shape
        bad = [name for name, shape in shapes.items() if shape != (n,)]
        if bad or self.observations.shape != self.next_observations.shape:
            raise DataError(f"expert arrays disagree in length: {bad or 'next_observations'}")

    def __len__(self) -> int:
        return len(self.actions)


def minari_datasets_root() -> Path:
    """Where Minari keeps datasets: ``$MINARI_DATASETS_PATH``, else ``~/.minari/datasets``."""
    root = os.environ.get("MINARI_DATASETS_PATH")
    return Path(root) if root else Path.home() / ".minari" / "datasets"


def resolve_dataset(name: str | Path) -> Path:
    """The folder of an expert dataset given as a folder or as a Minari dataset id.

    An id (``warehouse/dynamic-cbs-v0``) is looked up under :func:`minari_datasets_root` and
    in the experts cache (:func:`sdrl.experts.cache.default_cache_dir`, one folder per
    generator setting).

    Raises:
        DataError: nothing by that name (the message lists where it looked), or an id found
            in several cache folders.
    """
    path = Path(name)
    if path.exists():
        return path
    root, cache = minari_datasets_root(), default_cache_dir()
    found = [root / path] if _is_dataset(root / path) else []
    if not found and not path.is_absolute():
        found = [p for p in sorted(cache.glob(f"*/{path}")) if _is_dataset(p)]
    if len(found) > 1:
        raise DataError(f"expert dataset id {str(name)!r} is in several cache folders "
                        f"({', '.join(str(p) for p in found)}); pass one folder to --experts")
    if not found:
        raise DataError(
            f"expert dataset {str(name)!r} does not exist: no such folder, and no dataset of "
            f"that id under {root} (MINARI_DATASETS_PATH) or {cache}/* (the experts cache); "
            "generate it with 'python tools/gen_experts.py --out DATA_DIR' or drop --experts "
            "to generate it automatically"
        )
    return found[0]


def _is_dataset(path: Path) -> bool:
    return (path / "data" / "metadata.json").is_file()


def _locate(dataset: str | Path, data_dir: str | Path | None) -> tuple[Path, str]:
    """The Minari root folder and dataset id of a dataset folder or id."""
    if data_dir is not None:
        root, dataset_id = Path(data_dir), str(dataset)
    else:
        path = Path(dataset)
        if not _is_dataset(path):
            raise DataError(
                f"{path} is not a Minari dataset folder (no data/metadata.json); pass the "
                "folder tools/gen_experts.py wrote, e.g. DATA_DIR/warehouse/dynamic-cbs-v0"
            )
        root, dataset_id = path.parents[1], f"{path.parent.name}/{path.name}"
    if not _is_dataset(root / dataset_id):
        raise DataError(f"no expert dataset {dataset_id!r} under {root}")
    return root, dataset_id


MAX_TOTAL_STEPS = 10**10
"""Most steps a dataset may claim (``total_steps``); the loader holds them all in memory."""


def _check_counts(root: Path, dataset_id: str) -> None:
    """Refuse a dataset whose ``total_episodes`` or ``total_steps`` is not a count that fits
    its data (Minari allocates an index of ``total_episodes`` when it opens a dataset)."""
    data = root / dataset_id / "data"
    where = f"expert dataset {dataset_id!r} under {root}"
    try:
        meta = json.loads((data / "metadata.json").read_text())
        episodes, steps = meta["total_episodes"], meta["total_steps"]
        if meta.get("data_format", "hdf5") == "hdf5":
            with h5py.File(data / "main_data.hdf5", "r") as file:
                stored = sum(1 for key in file if key.startswith("episode_"))
        else:  # arrow: one folder per episode, named by its id
            stored = sum(1 for path in data.iterdir() if path.name.isdigit())
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise DataError(f"cannot read {where}: {exc}") from None
    if not (type(episodes) is int and episodes == stored and type(steps) is int
            and 0 <= steps <= MAX_TOTAL_STEPS):
        raise DataError(f"{where} claims {episodes!r} episodes and {steps!r} steps in "
                        f"data/metadata.json, but holds {stored} episodes (and at most "
                        f"{MAX_TOTAL_STEPS:,} steps are read); the dataset is damaged, "
                        "regenerate it")


def _checked(episode: Any, dataset_id: str,
             obs_dim: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """An episode's observations ``(T + 1, n, d)``, actions ``(T, n)`` and per-vehicle rewards
    ``(T, n)`` (None if not stored), or a :class:`DataError` naming what is wrong."""
    where = f"episode {episode.id} of expert dataset {dataset_id!r}"
    o, a = np.asarray(episode.observations), np.asarray(episode.actions)
    if o.ndim != 3 or a.shape != (len(o) - 1, o.shape[1]) or len(a) == 0:
        raise DataError(f"{where}: observations {o.shape} and actions {a.shape} are not "
                        "(T + 1, n, d) and (T, n) with T >= 1; regenerate the dataset")
    if obs_dim is not None and o.shape[2] != obs_dim:
        raise DataError(f"{where}: observations of size {o.shape[2]}, the first episode's are "
                        f"{obs_dim}; an expert dataset holds the episodes of one env")
    if o.dtype.kind not in "biuf" or not np.isfinite(o).all():
        raise DataError(f"{where}: observations are not all finite numbers (NaN or inf); the "
                        "dataset is damaged, regenerate it")
    valid = (a >= 0) & (a < NUM_ACTIONS) & (a == np.round(a)) if a.dtype.kind in "biuf" else None
    if valid is None or not valid.all():
        found = a.dtype if valid is None else a[~valid][:3].tolist()
        raise DataError(f"{where}: actions must be integers in 0..{NUM_ACTIONS - 1}, found "
                        f"{found}; the dataset is damaged, regenerate it")
    infos = episode.infos or {}
    if VEHICLE_REWARDS_KEY not in infos:
        return o.astype(np.float32), a.astype(np.int64), None
    r = np.asarray(infos[VEHICLE_REWARDS_KEY], dtype=np.float64)
    if r.shape != (len(o), o.shape[1]) or not np.isfinite(r).all() or not np.allclose(
            r[1:].mean(axis=1), np.asarray(episode.rewards), atol=1e-4):
        raise DataError(f"{where}: infos[{VEHICLE_REWARDS_KEY!r}] {r.shape} is not (T + 1, n), "
                        "finite and averaging to the rewards; the dataset is damaged, "
                        "regenerate it")
    return o.astype(np.float32), a.astype(np.int64), r[1:].astype(np.float32)


def load_expert_transitions(
    dataset: str | Path, data_dir: str | Path | None = None
) -> ExpertTransitions:
    """Load a dataset folder (or a dataset id under ``data_dir``) as per-vehicle transitions.

    Raises:
        DataError: when the dataset is missing or unreadable, or an episode has bad shapes,
            non-finite observations or rewards, or actions outside ``0..4``.
    """
    root, dataset_id = _locate(dataset, data_dir)
    _check_counts(root, dataset_id)
    try:
        with minari_root(root):
            data = minari.load_dataset(dataset_id)
            raw = data.storage.metadata
            episodes = list(data.iterate_episodes())
    except (OSError, KeyError, ValueError) as exc:
        raise DataError(f"cannot read expert dataset {dataset_id!r} under {root}: {exc}") from None
    if not episodes:
        raise DataError(f"expert dataset {dataset_id!r} has no episodes")
    obs, act, nxt, done, ids, rewards = [], [], [], [], [], []
    obs_dim: int | None = None
    for episode in episodes:
        o, a, r = _checked(episode, dataset_id, obs_dim)
        steps, n = a.shape
        obs_dim = o.shape[2]
        obs.append(o[:-1].reshape(-1, obs_dim))
        nxt.append(o[1:].reshape(-1, obs_dim))
        act.append(a.reshape(-1))
        terminal = np.zeros(steps, dtype=bool)
        terminal[-1] = bool(episode.terminations[-1])
        done.append(np.repeat(terminal, n))
        ids.append(np.full(steps * n, episode.id, dtype=np.int64))
        if r is not None:
            rewards.append(r.reshape(-1))
    first = np.asarray(episodes[0].observations)
    metadata = {
        "dataset_id": dataset_id,
        "scenario": raw.get("scenario"),
        "layout": raw.get("layout"),
        "layout_hash": raw.get("layout_hash"),
        "planner": raw.get("planner") and from_saved(raw["planner"]),
        "env_id": raw["env_spec"] and json.loads(raw["env_spec"]).get("id"),
        "obs_dim": int(first.shape[2]),
        "n_vehicles": int(first.shape[1]),
        "episodes": len(episodes),
        "expert_steps": float(np.mean([len(e.actions) for e in episodes])),
    }
    return ExpertTransitions(
        observations=np.concatenate(obs),
        actions=np.concatenate(act),
        next_observations=np.concatenate(nxt),
        dones=np.concatenate(done),
        episode_ids=np.concatenate(ids),
        metadata=metadata,
        env=EnvSpec.from_dict(json.loads(raw[ENV_SPEC_KEY])) if ENV_SPEC_KEY in raw else None,
        rewards=np.concatenate(rewards) if len(rewards) == len(episodes) else None,
    )
