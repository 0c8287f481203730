"""Loading expert datasets as per-vehicle transitions for GAIL and BC."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import minari
import numpy as np

from sdrl.errors import DataError
from sdrl.experts.minari_io import ENV_SPEC_KEY, minari_root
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
    """

    observations: np.ndarray
    actions: np.ndarray
    next_observations: np.ndarray
    dones: np.ndarray
    episode_ids: np.ndarray
    metadata: dict[str, Any]
    env: EnvSpec | None = None

    def __post_init__(self) -> None:
        n = len(self.actions)
        shapes = {
            "observations": self.observations.shape[:1],
            "next_observations": self.next_observations.shape[:1],
            "dones": self.dones.shape,
            "episode_ids": self.episode_ids.shape,
        }
        bad = [name for name, shape in shapes.items() if shape != (n,)]
        if bad or self.observations.shape != self.next_observations.shape:
            raise DataError(f"expert arrays disagree in length: {bad or 'next_observations'}")

    def __len__(self) -> int:
        return len(self.actions)


def _locate(dataset: str | Path, data_dir: str | Path | None) -> tuple[Path, str]:
    """The Minari root folder and dataset id of a dataset folder or id."""
    if data_dir is not None:
        root, dataset_id = Path(data_dir), str(dataset)
    else:
        path = Path(dataset)
        if not (path / "data" / "metadata.json").is_file():
            raise DataError(
                f"{path} is not a Minari dataset folder (no data/metadata.json); pass the "
                "folder tools/gen_experts.py wrote, e.g. DATA_DIR/warehouse/dynamic-cbs-v0"
            )
        root, dataset_id = path.parents[1], f"{path.parent.name}/{path.name}"
    if not (root / dataset_id / "data" / "metadata.json").is_file():
        raise DataError(f"no expert dataset {dataset_id!r} under {root}")
    return root, dataset_id


def load_expert_transitions(
    dataset: str | Path, data_dir: str | Path | None = None
) -> ExpertTransitions:
    """Load a dataset folder (or a dataset id under ``data_dir``) as per-vehicle transitions.

    Raises:
        DataError: when the dataset is missing, unreadable or has inconsistent shapes.
    """
    root, dataset_id = _locate(dataset, data_dir)
    try:
        with minari_root(root):
            data = minari.load_dataset(dataset_id)
            raw = data.storage.metadata
            episodes = list(data.iterate_episodes())
    except (OSError, KeyError, ValueError) as exc:
        raise DataError(f"cannot read expert dataset {dataset_id!r} under {root}: {exc}") from None
    if not episodes:
        raise DataError(f"expert dataset {dataset_id!r} has no episodes")
    obs, act, nxt, done, ids = [], [], [], [], []
    for episode in episodes:
        o = np.asarray(episode.observations, dtype=np.float32)
        a = np.asarray(episode.actions, dtype=np.int64)
        if o.ndim != 3 or a.shape != (len(o) - 1, o.shape[1]):
            raise DataError(
                f"episode {episode.id} of {dataset_id!r}: observations {o.shape} and actions "
                f"{a.shape} are not (T + 1, n, d) and (T, n)"
            )
        steps, n = a.shape
        obs.append(o[:-1].reshape(-1, o.shape[2]))
        nxt.append(o[1:].reshape(-1, o.shape[2]))
        act.append(a.reshape(-1))
        terminal = np.zeros(steps, dtype=bool)
        terminal[-1] = bool(episode.terminations[-1])
        done.append(np.repeat(terminal, n))
        ids.append(np.full(steps * n, episode.id, dtype=np.int64))
    first = np.asarray(episodes[0].observations)
    metadata = {
        "dataset_id": dataset_id,
        "scenario": raw.get("scenario"),
        "layout": raw.get("layout"),
        "layout_hash": raw.get("layout_hash"),
        "planner": raw.get("planner"),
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
    )
