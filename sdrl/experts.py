"""Planner-synthesised expert datasets: plan, replay-verify, write Minari atomically.

For each attempt ``i`` the env is reset with the recorded seed ``seed * 1_000_000 + i``, the
planners solve the instance (cargo tours of all vehicles, conflict-free), the paths become
lattice actions, and the actions are stepped in the env while observations, actions,
rewards, terminations and truncations are recorded. An attempt is kept only if its episode
completes all cargo with zero collisions; planner failures and failed replays are counted,
never written. The first ``episodes`` kept attempts, in attempt order, form the dataset.

Safe writes: every finished attempt is written atomically (temp file + rename) under
``DATA_DIR/.partial/``; a rerun of the same command skips them, so an interrupted run
resumes and ends with the same dataset as an uninterrupted one. The Minari dataset is built
in a temporary folder beside its destination and renamed into place, so a reader never sees
half a dataset.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sdrl.backends import check_backend, ordered, ray_session
from sdrl.errors import GenerationError
from sdrl.expert_episode import Attempt, plan_and_replay
from warehouse import ENV_IDS, SCENARIOS
from warehouse.scenarios import resolve

GENERATOR_VERSION = "1"
PLANNERS = ("cbs", "prioritized", "ompl")
"""Tour planners: ``cbs`` (CBS over goal sequences, prioritized SIPP if CBS times out) or
``prioritized`` (the large-fleet planner alone), both on the lattice; ``ompl`` (sampling
planners per leg, tracked into actions, prioritized in space-time) for either motion."""
MOTIONS = ("lattice", "continuous")
SEED_STRIDE = 1_000_000


@dataclass(frozen=True)
class ExpertSpec:
    """What to generate; together with the layout's content it keys the cache."""

    scenario: str | None = "dynamic"
    """Built-in scenario, or None with ``layout``."""
    layout: str | None = None
    """Path to a layout file (replaces the scenario's layout)."""
    planner: str = "cbs"
    """Tour planner: ``cbs``, ``prioritized`` or ``ompl``."""
    motion: str = "lattice"
    """Motion model of the env: ``lattice`` or ``continuous`` (needs ``ompl``)."""
    sampler: str = "bitstar"
    """The OMPL planner of ``ompl``'s legs (``planners.sampling.SAMPLING_PLANNERS``)."""
    episodes: int = 200
    """Verified episodes to keep."""
    seed: int = 0
    """Base seed; attempt ``i`` resets the env with ``seed * 1_000_000 + i``."""
    time_limit: float = 10.0
    """Planning time limit per episode, seconds."""

    def __post_init__(self) -> None:
        if self.scenario is None and self.layout is None:
            raise GenerationError("give a scenario or a layout file")
        if self.scenario is not None and self.scenario not in SCENARIOS:
            raise GenerationError(
                f"unknown scenario {self.scenario!r}; choose one of {', '.join(SCENARIOS)}"
            )
        if self.planner not in PLANNERS:
            raise GenerationError(
                f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}"
            )
        if self.motion not in MOTIONS:
            raise GenerationError(
                f"unknown motion {self.motion!r}; choose one of {', '.join(MOTIONS)}"
            )
        if self.motion == "continuous" and self.planner != "ompl":
            raise GenerationError(
                f"planner {self.planner!r} plans on the lattice; continuous experts need "
                "--planner ompl"
            )
        from planners.sampling import SAMPLING_PLANNERS

        if self.sampler not in SAMPLING_PLANNERS:
            raise GenerationError(
                f"unknown OMPL planner {self.sampler!r}; choose one of "
                f"{', '.join(SAMPLING_PLANNERS)}"
            )
        if self.episodes < 1 or self.time_limit < 0:
            raise GenerationError("episodes must be >= 1 and time_limit >= 0")

    @property
    def name(self) -> str:
        return self.scenario if self.layout is None else Path(self.layout).stem

    @property
    def dataset_id(self) -> str:
        """The Minari id, ``warehouse/<scenario or layout>-<planner>[-continuous]-v0``."""
        motion = "" if self.motion == "lattice" else f"-{self.motion}"
        return f"warehouse/{self.name}-{self.planner}{motion}-v0"

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments that rebuild the env (scenario, layout path, motion)."""
        kwargs: dict[str, Any] = {"scenario": self.scenario, "layout": self.layout}
        if self.motion != "lattice":
            kwargs["motion"] = self.motion
        return kwargs

    @property
    def env_id(self) -> str:
        return ENV_IDS[self.scenario] if self.layout is None else "warehouse/Custom-v0"

    def layout_hash(self) -> str:
        """SHA-256 of the layout's content (obstacles, cargo, starts, sizes)."""
        layout, _ = resolve(self.scenario, self.layout, {})
        fields = (layout.size, layout.cell_size, layout.vehicle_radius, layout.obstacles,
                  layout.cargo, layout.vehicles, layout.wall_thickness)
        return hashlib.sha256(repr(fields).encode()).hexdigest()[:16]

    def cache_key(self) -> str:
        """Hash of everything that changes the dataset (not the worker count)."""
        data = {**asdict(self), "layout_hash": self.layout_hash(), "version": GENERATOR_VERSION}
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class GenerationSummary:
    """What a generation run did; saved as ``summary.json`` inside the dataset."""

    dataset_id: str
    dataset_path: str
    episodes_kept: int
    attempts: int
    failures: dict[str, int]
    mean_steps: float
    mean_cost_over_lower_bound: float | None
    planning_time_total_s: float
    planning_time_per_episode_s: float
    wall_time_s: float
    episodes_per_s: float


def attempt_seed(spec: ExpertSpec, index: int) -> int:
    return spec.seed * SEED_STRIDE + index


def _check_writable(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise GenerationError(f"cannot write to {out_dir}: {exc.strerror or exc}") from None


def _dataset_path(out_dir: Path, dataset_id: str) -> Path:
    return out_dir / dataset_id


class _PartialRun:
    """The folder of finished attempts of one (spec, out_dir)."""

    def __init__(self, out_dir: Path, spec: ExpertSpec, overwrite: bool):
        self.root = out_dir / ".partial" / spec.dataset_id.replace("/", "__")
        stamp = {**asdict(spec), "key": spec.cache_key()}
        marker = self.root / "spec.json"
        if marker.exists() and json.loads(marker.read_text()) != stamp:
            if not overwrite:
                raise GenerationError(
                    f"{self.root} holds an unfinished run with other settings; "
                    "rerun with its settings to resume, or pass --overwrite to start over"
                )
            shutil.rmtree(self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        if not marker.exists():
            _atomic_write_text(marker, json.dumps(stamp, sort_keys=True))

    def path(self, index: int) -> Path:
        return self.root / f"attempt-{index:07d}.npz"

    def done(self) -> list[int]:
        return sorted(int(p.name[8:15]) for p in self.root.glob("attempt-???????.npz"))

    def save(self, attempt: Attempt) -> None:
        target = self.path(attempt.index)
        temp = target.with_suffix(".tmp.npz")
        np.savez(temp, meta=np.array(json.dumps(attempt.meta)), **attempt.arrays)
        os.replace(temp, target)

    def meta(self, index: int) -> dict[str, Any]:
        with np.load(self.path(index)) as data:
            return json.loads(str(data["meta"]))

    def load(self, index: int) -> Attempt:
        with np.load(self.path(index)) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k] for k in data.files if k != "meta"}
        return Attempt(index=index, meta=meta, arrays=arrays)


def _atomic_write_text(path: Path, text: str) -> None:
    temp = path.with_name(path.name + ".tmp")
    temp.write_text(text)
    os.replace(temp, path)


_WORKER_STATE: dict[str, Any] = {}


def _worker_attempt(job: tuple[ExpertSpec, int]) -> Attempt:
    spec, index = job
    return plan_and_replay(spec, index, attempt_seed(spec, index), _WORKER_STATE)


def plan_batch(spec: ExpertSpec, indices: list[int]) -> list[Attempt]:
    """The attempts of ``indices`` in order (one Ray task of ``--backend ray``)."""
    state: dict[str, Any] = {}
    return [plan_and_replay(spec, i, attempt_seed(spec, i), state) for i in indices]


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

    name: str = "local"
    workers: int = 1
    ray_address: str | None = None
    batch: int = 8

    def __post_init__(self) -> None:
        check_backend(self.name, self.ray_address)
        if self.workers < 1 or self.batch < 1:
            raise GenerationError("--workers and --batch-size must be >= 1")


def _attempts(spec: ExpertSpec, pending: Iterator[int], backend: Backend) -> Iterator[Attempt]:
    if backend.name == "ray":
        with ray_session(backend.ray_address) as ray:
            jobs = ((spec, batch) for batch in _batches(pending, backend.batch))
            for attempts in ordered(ray, plan_batch, jobs):
                yield from attempts
        return
    jobs = ((spec, i) for i in pending)
    workers = backend.workers
    if workers <= 1:
        state: dict[str, Any] = {}
        for job_spec, index in jobs:
            yield plan_and_replay(job_spec, index, attempt_seed(job_spec, index), state)
        return
    with get_context("spawn").Pool(workers) as pool:
        yield from pool.imap(_worker_attempt, jobs, chunksize=1)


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
            ``overwrite``, or too many failed attempts to reach ``spec.episodes``.
    """
    from sdrl.minari_io import write_dataset

    began = time.perf_counter()
    out_dir = Path(out_dir)
    _check_writable(out_dir)
    target = _dataset_path(out_dir, spec.dataset_id)
    if target.exists() and not overwrite:
        raise GenerationError(f"{target} exists; pass --overwrite to replace it")
    partial = _PartialRun(out_dir, spec, overwrite)
    metas = {i: partial.meta(i) for i in partial.done()}
    max_attempts = 3 * spec.episodes + 20
    kept = sum(m["kept"] for m in metas.values())
    pending = (i for i in range(max_attempts) if i not in metas)
    bar = tqdm(total=spec.episodes, initial=min(kept, spec.episodes), unit="ep",
               desc=f"experts {spec.dataset_id}", disable=not show_progress)
    with bar:
        # Results arrive in attempt order, so the finished attempts are always a prefix of
        # the attempt sequence: stopping here and resuming later picks the same episodes.
        backend = backend or Backend(workers=workers)
        for attempt in _attempts(spec, pending, backend) if kept < spec.episodes else ():
            partial.save(attempt)
            metas[attempt.index] = attempt.meta
            kept += attempt.meta["kept"]
            bar.update(attempt.meta["kept"])
            bar.set_postfix(failed=sum(not m["kept"] for m in metas.values()))
            if kept >= spec.episodes:
                break
    kept_indices = sorted(i for i, m in metas.items() if m["kept"])[: spec.episodes]
    failures = Counter(
        m["reason"] for i, m in metas.items()
        if not m["kept"] and (not kept_indices or i < kept_indices[-1])
    )
    if len(kept_indices) < spec.episodes:
        raise GenerationError(
            f"only {len(kept_indices)} of {spec.episodes} episodes verified after "
            f"{max_attempts} attempts; failures: {dict(failures)}"
        )
    episodes = [partial.load(i) for i in kept_indices]
    planning = [e.meta["planning_time_s"] for e in episodes]
    ratios = [
        e.meta["cost"] / e.meta["lower_bound"] for e in episodes if e.meta.get("lower_bound")
    ]
    elapsed = time.perf_counter() - began
    summary = GenerationSummary(
        dataset_id=spec.dataset_id,
        dataset_path=str(target),
        episodes_kept=len(episodes),
        attempts=kept_indices[-1] + 1,
        failures=dict(failures),
        mean_steps=float(np.mean([len(e.arrays["actions"]) for e in episodes])),
        mean_cost_over_lower_bound=float(np.mean(ratios)) if ratios else None,
        planning_time_total_s=float(np.sum(planning)),
        planning_time_per_episode_s=float(np.mean(planning)),
        wall_time_s=elapsed,
        episodes_per_s=len(episodes) / max(elapsed, 1e-9),
    )
    metadata = {
        "scenario": spec.scenario,
        "layout": spec.layout,
        "layout_hash": spec.layout_hash(),
        "motion": spec.motion,
        "planner": spec.planner,
        "seed": spec.seed,
        "generator_version": GENERATOR_VERSION,
        "env_kwargs": json.dumps(spec.env_kwargs),
    }
    write_dataset(spec, episodes, target, metadata=metadata, summary=asdict(summary))
    shutil.rmtree(partial.root)
    return summary


def default_cache_dir() -> Path:
    """Where ``ensure_expert_dataset`` keeps datasets: ``$SDRL_CACHE`` or ``~/.cache``."""
    root = os.environ.get("SDRL_CACHE") or Path.home() / ".cache" / "sdrl-warehouse"
    return Path(root) / "experts"


def ensure_expert_dataset(
    scenario: str | None,
    layout: str | Path | None,
    *,
    episodes: int = 200,
    planner: str | None = None,
    motion: str = "lattice",
    seed: int = 0,
    cache_dir: Path | None = None,
    workers: int = 1,
    show_progress: bool = True,
) -> Path:
    """The path of the expert dataset for a scenario or layout, generated on first use.

    Datasets are cached under ``cache_dir / <key>`` where the key hashes the settings and
    the layout's content, so a changed layout never reuses stale experts. The planner
    defaults to ``cbs`` on the lattice and ``ompl`` for the continuous model.
    """
    spec = ExpertSpec(scenario=scenario if layout is None else None,
                      layout=None if layout is None else str(layout),
                      planner=planner or default_planner(motion), motion=motion,
                      episodes=episodes, seed=seed)
    out_dir = (cache_dir or default_cache_dir()) / spec.cache_key()
    target = _dataset_path(out_dir, spec.dataset_id)
    if not (target / "summary.json").exists():
        generate(spec, out_dir, workers=workers, overwrite=target.exists(),
                 show_progress=show_progress)
    return target


def default_planner(motion: str) -> str:
    """The expert planner of a motion model: ``cbs`` (lattice) or ``ompl`` (continuous)."""
    return "ompl" if motion == "continuous" else "cbs"


def planner_steps_for(
    scenario: str | None, layout: str | Path | None, time_limit: float = 10.0,
    motion: str = "lattice",
) -> Callable[[int], int | None]:
    """A function from an env reset seed to the planner's verified episode length (or None).

    Used for the optimality gap: policy steps over planner steps on the same instance.
    """
    spec = ExpertSpec(scenario=scenario if layout is None else None,
                      layout=None if layout is None else str(layout), episodes=1,
                      time_limit=time_limit, motion=motion, planner=default_planner(motion))
    state: dict[str, Any] = {}
    cache: dict[int, int | None] = {}

    def steps(seed: int) -> int | None:
        if seed not in cache:
            attempt = plan_and_replay(spec, 0, seed, state, record=False)
            cache[seed] = int(attempt.meta["steps"]) if attempt.meta["kept"] else None
        return cache[seed]

    return steps
