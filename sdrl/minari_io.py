"""Writing expert episodes as a Minari dataset, atomically."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import minari
from minari.data_collector.episode_buffer import EpisodeBuffer

import warehouse  # noqa: F401 - registers the env ids the dataset records

if TYPE_CHECKING:
    from sdrl.expert_episode import Attempt
    from sdrl.experts import ExpertSpec

EPISODE_META_KEYS = ("planner", "solver", "status", "cost", "lower_bound", "planning_time_s")


@contextlib.contextmanager
def minari_root(path: Path) -> Iterator[None]:
    """Point Minari at ``path`` (``MINARI_DATASETS_PATH``) for the duration of the block."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def make_env(spec: ExpertSpec) -> gym.Env:
    """The registered env of a spec, so Minari records an env spec it can recover."""
    kwargs = {key: value for key, value in spec.env_kwargs.items()
              if key != "scenario" and value is not None}
    return gym.make(spec.env_id, **kwargs)


def write_dataset(
    spec: ExpertSpec,
    episodes: Sequence[Attempt],
    target: Path,
    *,
    metadata: dict[str, Any],
    summary: dict[str, Any],
) -> None:
    """Write ``episodes`` as the Minari dataset at ``target`` (``<root>/<namespace>/<name>``).

    ``metadata`` joins the dataset's metadata; ``summary`` is saved as ``summary.json``.

    The dataset is built in a temporary folder under ``<root>/.partial`` and renamed into
    place; an existing dataset at ``target`` is replaced only once the new one is complete.
    """
    root = target.parents[1]
    build = root / ".partial" / f"build-{os.getpid()}-{time.time_ns()}"
    buffers = [
        EpisodeBuffer(
            id=i,
            seed=int(e.meta["seed"]),
            observations=e.arrays["observations"],
            actions=e.arrays["actions"],
            rewards=e.arrays["rewards"].tolist(),
            terminations=e.arrays["terminations"].tolist(),
            truncations=e.arrays["truncations"].tolist(),
        )
        for i, e in enumerate(episodes)
    ]
    env = make_env(spec)
    try:
        with minari_root(build), warnings.catch_warnings():
            # Minari asks for a permalink and an e-mail address, which a local run has not.
            warnings.filterwarnings("ignore", category=UserWarning, module="minari")
            dataset = minari.create_dataset_from_buffers(
                dataset_id=spec.dataset_id,
                buffer=buffers,
                env=env,
                eval_env=env,
                author="sdrl-warehouse tools/gen_experts.py",
                algorithm_name=f"planners.grid.tours ({spec.planner})",
                description=f"Planner-synthesised, replay-verified expert episodes of {spec.name}",
            )
            dataset.storage.update_episode_metadata(
                [
                    {k: (e.meta[k] if e.meta.get(k) is not None else float("nan"))
                     for k in EPISODE_META_KEYS}
                    for e in episodes
                ],
                range(len(episodes)),
            )
            dataset.storage.update_metadata(metadata)
        built = build / spec.dataset_id
        (built / "summary.json").write_text(json.dumps(summary, indent=2))
        target.parent.mkdir(parents=True, exist_ok=True)
        if target.exists():
            os.replace(target, build / "replaced")
        os.replace(built, target)
    finally:
        env.close()
        shutil.rmtree(build, ignore_errors=True)
