"""Planner-synthesised expert datasets: plan, replay-verify, write Minari atomically.

For each attempt ``i`` the env is reset with the recorded seed ``seed * 1_000_000 + i``, the
planners solve the instance (cargo tours of all vehicles, conflict-free), the paths become
env actions of its motion model, and the actions are stepped in the env while observations,
actions, rewards, terminations and truncations are recorded. An attempt is kept only if its episode
completes all cargo with zero collisions; planner failures and failed replays are counted,
never written. The first ``episodes`` kept attempts, in attempt order, form the dataset.

Lifelong worlds (``task="lifelong"``): the lifelong planner (``rhcr`` by default) plays each
episode step by step to its step limit (:mod:`sdrl.experts.lifelong_play`); an attempt is kept
only if the planner kept to its time, the replay of its actions from the same reset seed
reproduces every observation and reward, it has zero collisions over the whole horizon and
at least one task was delivered. Such a dataset's metadata has ``task: "lifelong"``, the
planner's settings and its episodes' deliveries and throughput, and its summary the mean
deliveries and throughput (:class:`LifelongSummary`).

Safe writes: every finished attempt is written atomically (temp file + rename) under
``DATA_DIR/.partial/``; a rerun of the same command skips them, so an interrupted run
resumes and ends with the same dataset as an uninterrupted one; a damaged attempt file is
planned again. Before the dataset is written every attempt it takes is read back; one this
run did not plan and replay itself, or whose file changed since (a SHA-256 of what it
wrote), is verified again, whatever wrote it (:func:`~sdrl.experts.episode.verify_attempt`:
the seed, finite arrays, and a replay of its actions that records the same arrays and
passes the keep rule); one that fails is deleted and planned again, with a warning. One
generator at a time writes a dataset (the lock of :class:`~sdrl.experts.partial.PartialRun`).
The Minari dataset is built in a temporary folder beside its destination and swapped into
place, so a reader never sees half a dataset, nor a moment without one.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sdrl.common.progress import bar_disabled
from sdrl.errors import GenerationError
from sdrl.experts.backends import BackendName, check_backend, ordered, ray_session
from sdrl.experts.episode import Attempt, plan_and_replay, verify_attempt
from sdrl.experts.lifelong_play import planner_config
from sdrl.experts.minari_io import ENV_SPEC_KEY, check_dataset_id, write_dataset
from sdrl.experts.partial import PartialRun, check_writable
from sdrl.experts.scores import reference_scores
from sdrl.experts.spec import GENERATOR_VERSION, OMPL, ExpertSpec


@dataclass(frozen=True)
class GenerationSummary:
    """What a generation run did; saved as ``summary.json`` inside the dataset."""

    dataset_id: str
    dataset_path: str
    episodes_kept: int
    attempts: int
    failures: dict[str, int]
    mean_steps: float
    solvers: dict[str, int]
    mean_cost_over_lower_bound: float | None
    mean_makespan_over_lower_bound: float | None
    planning_time_total_s: float
    planning_time_per_episode_s: float
    wall_time_s: float
    episodes_per_s: float


@dataclass(frozen=True)
class LifelongSummary(GenerationSummary):
    """A lifelong dataset's summary: also its episodes' mean deliveries and throughput
    (deliveries per step)."""

    mean_deliveries: float = 0.0
    mean_throughput: float = 0.0


_WORKER_STATE: dict[str, Any] = {}
MAX_BATCH = 10_000
"""Largest ``--batch-size``: a Ray task holds its batch's episodes in memory."""


def max_workers() -> int:
    """Largest ``--workers``: four planning processes per CPU of this machine (each imports
    the project, about 200 MB, before it plans anything)."""
    return 4 * (os.cpu_count() or 1)


def _worker_attempt(job: tuple[ExpertSpec, int]) -> Attempt:
    spec, index = job
    return plan_and_replay(spec, index, spec.attempt_seed(index), _WORKER_STATE)


def plan_batch(spec: ExpertSpec, indices: list[int]) -> list[Attempt]:
    """The attempts of ``indices`` in order (one Ray task of ``--backend ray``)."""
    state: dict[str, Any] = {}
    return [plan_and_replay(spec, i, spec.attempt_seed(i), state) for i in indices]


def _batches(indices: Iterator[int], size: int) -> Iterator[list[int]]:
    batch: list[int] = []
    for index in indices:
        batch.append(index)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch


@dataclass(frozen=True)
class Backend:
    """Where attempts run: ``local`` processes (``workers``) or Ray tasks of ``batch`` attempts."""

    name: BackendName = "local"
    workers: int = 1
    ray_address: str | None = None
    batch: int = 8

    def __post_init__(self) -> None:
        check_backend(self.name, self.ray_address)
        if not 1 <= self.workers <= max_workers():
            raise GenerationError(f"--workers must be in 1..{max_workers()} (4 per CPU), "
                                  f"got {self.workers}")
        if not 1 <= self.batch <= MAX_BATCH:
            raise GenerationError(f"--batch-size must be in 1..{MAX_BATCH:,}, got {self.batch}")


def _attempts(spec: ExpertSpec, pending: Iterator[int], backend: Backend) -> Iterator[Attempt]:
    if backend.name == "ray":
        with ray_session(backend.ray_address) as ray:
            batches = ((spec, batch) for batch in _batches(pending, backend.batch))
            for attempts in ordered(ray, plan_batch, batches):
                yield from attempts
        return
    if backend.workers <= 1:
        state: dict[str, Any] = {}
        for index in pending:
            yield plan_and_replay(spec, index, spec.attempt_seed(index), state)
        return
    with get_context("spawn").Pool(backend.workers) as pool:
        yield from pool.imap(_worker_attempt, ((spec, i) for i in pending), chunksize=1)


def _ratios(episodes: list[Attempt], value: str, bound: str) -> list[float]:
    """``value / bound`` of the episodes whose metadata has a positive bound."""
    return [e.meta[value] / e.meta[bound] for e in episodes if e.meta.get(bound)]


def generate(
    spec: ExpertSpec,
    out_dir: Path,
    *,
    workers: int = 1,
    overwrite: bool = False,
    show_progress: bool = True,
    backend: Backend | None = None,
) -> GenerationSummary:
    """Generate (or resume generating) the verified expert dataset of ``spec`` in ``out_dir``.

    ``backend`` chooses where attempts run (default: ``workers`` local processes); every
    backend yields the attempts in order and only this process writes, so the dataset is
    the same whatever runs them.

    Raises:
        GenerationError: bad settings, an unwritable ``out_dir``, an existing dataset without
            ``overwrite``, or too many failed attempts to reach ``spec.episodes``;
            :class:`~sdrl.errors.PartialLocked` when another generator is writing
            the same dataset in ``out_dir``.
    """
    began = time.perf_counter()
    out_dir = Path(out_dir)
    check_dataset_id(spec.dataset_id)
    check_writable(out_dir)
    with PartialRun(out_dir, spec, overwrite) as partial:
        redone: set[int] = set()
        while True:  # each round deletes a file, or stops
            metas = _plan(spec, partial, backend or Backend(workers=workers), show_progress)
            episodes, failed = _verified(spec, partial, _kept(spec, metas))
            if not failed:
                break
            if redone & set(failed):  # planned afresh by this run: not a forged file
                raise GenerationError(f"attempts {sorted(redone & set(failed))} fail their "
                                      f"verification even when planned afresh in "
                                      f"{partial.root}; report this as a bug")
            redone.update(failed)
        summary = _write(spec, partial, metas, episodes, began)
        partial.remove()
    return summary


def _verified(spec: ExpertSpec, partial: PartialRun,
              indices: list[int]) -> tuple[list[Attempt], list[int]]:
    """The attempts of ``indices`` read back, and the indices of those that fail
    :func:`~sdrl.experts.episode.verify_attempt` (their files deleted, with a warning); an
    attempt whose file still holds what this run planned and replayed is not replayed again."""
    state: dict[str, Any] = {}
    episodes, failed = [], []
    for index in indices:
        attempt = partial.load(index)
        why = None if partial.replayed_here(index) else verify_attempt(spec, attempt, state)
        if why is None:
            episodes.append(attempt)
            continue
        print(f"warning: {partial.path(index)} fails verification ({why}); attempt {index} "
              "is redone", file=sys.stderr)
        partial.path(index).unlink()
        failed.append(index)
    return episodes, failed


def _plan(spec: ExpertSpec, partial: PartialRun, backend: Backend,
          show_progress: bool) -> dict[int, dict[str, Any]]:
    """Plan attempts into ``partial`` until ``spec.episodes`` are kept (or the attempts run
    out); the metadata of every finished attempt, by index."""
    metas = partial.finished()
    kept = sum(m["kept"] for m in metas.values())
    pending = (i for i in range(spec.max_attempts) if i not in metas)
    bar = tqdm(total=spec.episodes, initial=min(kept, spec.episodes), unit="ep",
               desc=f"experts {spec.dataset_id}", disable=bar_disabled(show_progress))
    with bar:
        # Results arrive in attempt order, so the finished attempts are always a prefix of
        # the attempt sequence: stopping here and resuming later picks the same episodes.
        for attempt in _attempts(spec, pending, backend) if kept < spec.episodes else ():
            partial.save(attempt)
            metas[attempt.index] = attempt.meta
            kept += attempt.meta["kept"]
            bar.update(attempt.meta["kept"])
            bar.set_postfix(failed=sum(not m["kept"] for m in metas.values()))
            if kept >= spec.episodes:
                break
    return metas


def _failures(metas: dict[int, dict[str, Any]], kept: list[int]) -> Counter[str]:
    """The reasons of the failed attempts before the last kept one."""
    return Counter(m["reason"] for i, m in metas.items()
                   if not m["kept"] and (not kept or i < kept[-1]))


def _kept(spec: ExpertSpec, metas: dict[int, dict[str, Any]]) -> list[int]:
    """The indices of the first ``spec.episodes`` kept attempts, or a
    :class:`GenerationError` when there are fewer."""
    kept = sorted(i for i, m in metas.items() if m["kept"])[: spec.episodes]
    if len(kept) < spec.episodes:
        raise GenerationError(
            f"only {len(kept)} of {spec.episodes} episodes verified after "
            f"{spec.max_attempts} attempts; failures: {dict(_failures(metas, kept))}"
        )
    return kept


def _write(spec: ExpertSpec, partial: PartialRun, metas: dict[int, dict[str, Any]],
           episodes: list[Attempt], began: float) -> GenerationSummary:
    """Write ``episodes``, the first ``spec.episodes`` kept attempts (verified), as the
    dataset ``partial.target``."""
    target = partial.target
    kept_indices = [e.index for e in episodes]
    failures = _failures(metas, kept_indices)
    planning = [e.meta["planning_time_s"] for e in episodes]
    ratios = _ratios(episodes, "cost", "lower_bound")
    makespans = _ratios(episodes, "makespan", "makespan_lower_bound")
    elapsed = time.perf_counter() - began
    summary: GenerationSummary = GenerationSummary(
        dataset_id=spec.dataset_id,
        dataset_path=str(target),
        episodes_kept=len(episodes),
        attempts=kept_indices[-1] + 1,
        failures=dict(failures),
        mean_steps=float(np.mean([len(e.arrays["actions"]) for e in episodes])),
        solvers=dict(Counter(str(e.meta.get("solver")) for e in episodes)),
        mean_cost_over_lower_bound=float(np.mean(ratios)) if ratios else None,
        mean_makespan_over_lower_bound=float(np.mean(makespans)) if makespans else None,
        planning_time_total_s=float(np.sum(planning)),
        planning_time_per_episode_s=float(np.mean(planning)),
        wall_time_s=elapsed,
        episodes_per_s=len(episodes) / max(elapsed, 1e-9),
    )
    env = spec.env
    metadata = {
        ENV_SPEC_KEY: json.dumps(env.to_dict()),
        "scenario": env.scenario,
        "layout": env.layout,
        "layout_hash": env.layout_hash(),
        "motion": env.motion,
        "planner": spec.planner,
        "sampler": spec.sampler if spec.planner == OMPL else None,
        "seed": spec.seed,
        "generator_version": GENERATOR_VERSION,
    }
    if spec.lifelong:
        summary, extra = _lifelong_facts(spec, episodes, summary)
        metadata.update(extra)
    write_dataset(spec, episodes, target, metadata=metadata, summary=asdict(summary),
                  scores=reference_scores(spec, episodes))
    return summary


def _lifelong_facts(spec: ExpertSpec, episodes: list[Attempt],
                    summary: GenerationSummary) -> tuple[LifelongSummary, dict[str, Any]]:
    """A lifelong dataset's summary and the metadata it adds (see the module doc)."""
    deliveries = [int(e.meta["deliveries"]) for e in episodes]
    throughput = [float(e.meta["throughput"]) for e in episodes]
    config = planner_config(spec.planner)
    extra = {
        "task": "lifelong",
        "planner_config": json.dumps(config, sort_keys=True),
        "episode_deliveries": deliveries,
        "episode_throughput": throughput,
        # Minari's own field names the algorithm; the writer's default names tour planning
        "algorithm_name": f"planners.lifelong {spec.planner} ({json.dumps(config)}), "
                          "played step by step",
    }
    lifelong = LifelongSummary(**asdict(summary), mean_deliveries=float(np.mean(deliveries)),
                               mean_throughput=float(np.mean(throughput)))
    return lifelong, extra
