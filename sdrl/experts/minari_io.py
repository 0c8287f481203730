"""Writing expert episodes as a Minari dataset, atomically.

A dataset's layout (Minari 0.5, HDF5): episode ``k`` holds ``observations (T + 1, n, d)``
float32, ``actions (T, n)`` int64 (one env action per vehicle), ``rewards (T,)`` (the env's
reward, the mean over vehicles), ``terminations`` and ``truncations`` ``(T,)``, and
``infos[VEHICLE_REWARDS_KEY] (T + 1, n)`` float64, each vehicle's own reward: row ``t + 1``
is step ``t``'s, row 0 (the reset, as Minari's infos have one row more than steps) zero;
its metadata has ``seed`` (the env reset seed) and :data:`EPISODE_META_KEYS`. The dataset's
metadata holds :data:`ENV_SPEC_KEY`, the JSON of the :class:`~warehouse.spec.EnvSpec` the
episodes were recorded in (the trainer rebuilds and checks the env from it), the planner and
its seeds, and Minari's reference scores ``ref_max_score`` and ``ref_min_score``
(:mod:`sdrl.experts.scores`), so ``minari.get_normalized_score`` works. Minari's own
``env_spec`` lets ``recover_environment()`` make the same env; that call imports and runs
whatever ``entry_point`` a dataset names, so use it only on datasets this project wrote (the
project's loader, :mod:`sdrl.experts.data`, never calls it).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import minari
import numpy as np
from minari.data_collector.episode_buffer import EpisodeBuffer
from minari.dataset.minari_dataset import parse_dataset_id

import warehouse  # noqa: F401 - registers the env ids the dataset records
from sdrl.errors import GenerationError
from sdrl.experts.episode import Attempt
from sdrl.experts.scores import RANDOM_EPISODES, ReferenceScores
from sdrl.experts.spec import OMPL, ExpertSpec
from warehouse.atomic import replace_dir, write_atomic

ENV_SPEC_KEY = "warehouse_env_spec"
"""The dataset metadata key of the recording env's spec (JSON)."""
EPISODE_META_KEYS = ("planner", "solver", "status", "cost", "lower_bound", "planning_time_s",
                     "makespan", "sum_of_costs", "makespan_lower_bound")
"""Per-episode metadata beside Minari's ``seed`` (see :class:`~sdrl.experts.episode.Attempt`);
a value a planner does not give is NaN."""
VEHICLE_REWARDS_KEY = "vehicle_rewards"
"""The episode ``infos`` key of the per-vehicle rewards ``(T + 1, n)``."""


def check_dataset_id(dataset_id: str) -> None:
    """Refuse an id Minari would refuse after all the planning (``Malformed dataset ID``)."""
    try:
        parse_dataset_id(dataset_id)
    except ValueError:
        raise GenerationError(f"{dataset_id!r} is not a valid Minari dataset id "
                              "(namespace/name-vN, letters, digits, - and _); rename the "
                              "layout file") from None


@contextlib.contextmanager
def minari_root(path: Path) -> Iterator[None]:
    """Point Minari at ``path`` (``MINARI_DATASETS_PATH``) for the duration of the block."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    # absolute: Minari 0.5.4 joins a relative root to itself when it sizes a dataset
    os.environ["MINARI_DATASETS_PATH"] = str(path.absolute())
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def recording_env(spec: ExpertSpec) -> gym.Env:
    """The registered env of a spec, so Minari records an env spec it can recover."""
    return gym.make(spec.env.env_id, **spec.env.gym_make_kwargs())


def planner_name(spec: ExpertSpec) -> str:
    """The planner that made the episodes, as the dataset names it."""
    if spec.planner == OMPL:
        return f"planners.continuous.plan_ompl_tours (OMPL {spec.sampler})"
    return f"planners.grid.tours.plan_cargo_tours ({spec.planner})"


def write_dataset(
    spec: ExpertSpec,
    episodes: Sequence[Attempt],
    target: Path,
    *,
    metadata: dict[str, Any],
    summary: dict[str, Any],
    scores: ReferenceScores,
) -> None:
    """Write ``episodes`` as the Minari dataset at ``target`` (``<root>/<namespace>/<name>``).

    ``metadata`` joins the dataset's metadata; ``summary`` is saved as ``summary.json``;
    ``scores`` become Minari's ``ref_max_score`` and ``ref_min_score``.

    The dataset is built in a temporary folder under ``<root>/.partial`` and put in place
    with :func:`~warehouse.atomic.replace_dir`: an existing dataset at ``target`` is swapped
    for the new one only once that is complete, in one step, so a reader finds one of them
    at every moment.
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
            infos={VEHICLE_REWARDS_KEY: _with_reset_row(e.arrays["vehicle_rewards"])},
        )
        for i, e in enumerate(episodes)
    ]
    env = recording_env(spec)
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
                algorithm_name=planner_name(spec),
                description="Planner-synthesised, replay-verified expert episodes of "
                            f"{spec.env.name}",
                ref_max_score=scores.expert,
                ref_min_score=scores.random,
                num_episodes_average_score=RANDOM_EPISODES,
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
        write_atomic(built / "summary.json", json.dumps(summary, indent=2))
        replace_dir(built, target)
    finally:
        env.close()
        shutil.rmtree(build, ignore_errors=True)


def _with_reset_row(vehicle_rewards: np.ndarray) -> np.ndarray:
    """``(T, n)`` per-step rewards as Minari's ``(T + 1, n)`` infos: a zero row for the reset."""
    return np.concatenate([np.zeros_like(vehicle_rewards[:1]), vehicle_rewards])
