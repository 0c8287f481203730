"""Expert datasets on demand: a content-keyed cache, and the planner's episode lengths."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sdrl.errors import GenerationError, PartialLocked
from sdrl.experts.episode import plan_and_replay
from sdrl.experts.generate import generate
from sdrl.experts.spec import ExpertSpec, default_planner
from warehouse.spec import EnvSpec

PlannerSteps = Callable[[int], "int | None"]
"""Env reset seed to the planner's verified episode length (None where it failed)."""
WAIT_S = 3600.0
"""How long :func:`ensure_expert_dataset` waits, by default, for another process that is
generating the same dataset before it gives up with a one-line error (an hour: the default
200 episodes take seconds to two minutes; large fleets take longer)."""
WAIT_REPORT_S = 10.0
"""Seconds between the waiting trainer's progress lines."""


def default_cache_dir() -> Path:
    """Where ``ensure_expert_dataset`` keeps datasets: ``$SDRL_CACHE`` or ``~/.cache``."""
    root = os.environ.get("SDRL_CACHE") or Path.home() / ".cache" / "sdrl-warehouse"
    return Path(root) / "experts"


def ensure_expert_dataset(
    env: EnvSpec,
    *,
    episodes: int = 200,
    seed: int = 0,
    cache_dir: Path | None = None,
    workers: int = 1,
    show_progress: bool = True,
    wait_s: float = WAIT_S,
) -> Path:
    """The path of the expert dataset of ``env``, generated on first use.

    Datasets are cached under ``cache_dir / <key>`` where the key hashes the settings and
    the layout's content, so a changed layout never reuses stale experts. The planner is
    ``auto`` on the lattice and ``ompl`` for the continuous model. When another live process
    is generating the same dataset (two trainers of ``sdrl.compare``), this one waits for it,
    printing how many attempts it has written every :data:`WAIT_REPORT_S` seconds, for at
    most ``wait_s`` seconds (:data:`WAIT_S`).

    Raises:
        GenerationError: the other process still holds the dataset after ``wait_s``.
    """
    spec = ExpertSpec(env=env, planner=default_planner(env.motion), episodes=episodes,
                      seed=seed)
    out_dir = (cache_dir or default_cache_dir()) / spec.cache_key()
    target = out_dir / spec.dataset_id
    attempts = out_dir / ".partial" / spec.dataset_id.replace("/", "__")
    began = time.monotonic()
    reported = -WAIT_REPORT_S
    while not (target / "summary.json").exists():
        try:
            generate(spec, out_dir, workers=workers, overwrite=target.exists(),
                     show_progress=show_progress)
        except PartialLocked as exc:
            waited = time.monotonic() - began
            if waited >= wait_s:
                raise GenerationError(
                    f"gave up after waiting {waited:.0f} s: {exc}, or generate the experts "
                    f"yourself (tools/gen_experts.py) and pass --experts"
                ) from None
            if waited - reported >= WAIT_REPORT_S:
                written = len(list(attempts.glob("attempt-*.npz")))
                print(f"waiting ({waited:.0f} of at most {wait_s:.0f} s, {written} attempts "
                      f"written so far): {exc}", file=sys.stderr)
                reported = waited
            time.sleep(min(1.0, max(wait_s - waited, 0.0)))
    return target


def planner_steps_for(env: EnvSpec, time_limit: float = 10.0) -> PlannerSteps:
    """A function from an env reset seed to the planner's verified episode length (or None).

    Used for the optimality gap: policy steps over planner steps on the same instance.
    """
    spec = ExpertSpec(env=env, planner=default_planner(env.motion), episodes=1,
                      time_limit=time_limit)
    state: dict[str, Any] = {}
    cache: dict[int, int | None] = {}

    def steps(seed: int) -> int | None:
        if seed not in cache:
            attempt = plan_and_replay(spec, 0, seed, state, record=False)
            cache[seed] = int(attempt.meta["steps"]) if attempt.meta["kept"] else None
        return cache[seed]

    return steps
