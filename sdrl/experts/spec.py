"""What an expert dataset is made of: the env, the planner, the count and the seeds."""

from __future__ import annotations

import hashlib
import json
import math
import re
import unicodedata
from dataclasses import dataclass, field
from typing import Any

from planners.registry import saved_name, tour_planners
from planners.sampling import SAMPLING_PLANNERS
from sdrl.errors import GenerationError
from sdrl.experts.lifelong_play import DEFAULT_LIFELONG_PLANNER, lifelong_planners, planner_config
from warehouse.config import Task
from warehouse.scenarios import EnvConfig, Motion, scenario_options
from warehouse.sources import GeneratedWorlds
from warehouse.spec import EnvSpec

GENERATOR_VERSION = "3"
"""Bumped whenever the planning or recording of an episode changes (invalidates caches)."""
Planner = str
"""An expert planner: a lattice tour planner of :func:`expert_planners`, :data:`OMPL`, or a
lifelong planner (:func:`~sdrl.experts.lifelong_play.lifelong_planners`)."""
OMPL = "ompl"
"""The continuous planner (either motion): sampling planners per leg, tracked into actions,
prioritized in space-time."""
SEED_STRIDE = 1_000_000
MAX_EPISODES = 300_000
"""Most ``--episodes``: their attempts (:attr:`ExpertSpec.max_attempts`) then stay within one
seed's :data:`SEED_STRIDE` reset seeds."""
MAX_TIME_LIMIT = 1e6
"""Most ``--time-limit`` seconds (the planners' own bound)."""
MAX_RESET_SEED = 2**64 - 1
"""The largest env reset seed an attempt may have: numpy and HDF5 keep seeds in 64 bits."""


def lattice_planners() -> tuple[str, ...]:
    """The lattice tour planners experts can be made with: the registry's that a saved name
    reads back as (:func:`planners.registry.tour_planners`), e.g. ``auto`` (CBS, then
    prioritized planning, then LaCAM), ``pp``, ``lacam``."""
    return tour_planners(storable=True)


def expert_planners() -> tuple[str, ...]:
    """Every expert planner: the lattice tour planners, :data:`OMPL`, and the lifelong
    planners (``rhcr``, ``pibt``) of lifelong worlds."""
    return (*lattice_planners(), OMPL, *lifelong_planners())


def task_of(env: EnvSpec) -> Task:
    """What the env's episodes ask: ``collect`` or ``lifelong`` (``EnvConfig.task``)."""
    return env.world.config({"motion": env.motion, **env.options}).task


def safe_name(name: str) -> str:
    """``name`` as Minari accepts it in a dataset id: accents dropped, every run of characters
    other than ASCII letters, digits, ``_`` and ``-`` made one ``-``, and then, if anything
    changed, 6 hex digits of the name's hash so that two names never meet (``Halle 2.ä`` ->
    ``Halle-2-a-1f0c3b``)."""
    plain = unicodedata.normalize("NFKD", name).encode("ascii", "ignore").decode()
    safe = re.sub(r"[^A-Za-z0-9_-]+", "-", plain).strip("-")
    if safe == name:
        return name
    return "-".join(filter(None, (safe, hashlib.sha256(name.encode()).hexdigest()[:6])))


def world_label(env: EnvSpec) -> str:
    """The scenario or layout name (:func:`safe_name`), with the counts and world sizes that
    differ from its defaults: ``k<vehicles>``, ``c<cargo>``, ``s<size>`` (or
    ``s<min>-<max>``), a procedural world's non-default family and split, and ``guided`` /
    ``unguided`` where the observation's guidance differs from the world's default, the
    assignment where it is not ``nearest``, and ``lifelong`` for lifelong tasks under a name
    that does not say so (a layout file, or a cargo world given ``task="lifelong"``), e.g.
    ``procedural-k64-c128-s64``."""
    options = env.options
    # a layout file's own counts are its vehicles and cargo; a scenario's are its options
    base = scenario_options(env.scenario) if env.layout is None and env.scenario else None
    parts = [safe_name(env.name)]
    for key, tag in (("n_vehicles", "k"), ("n_cargo", "c")):
        value = options.get(key)
        if value is not None and value != getattr(base, key, None):
            parts.append(f"{tag}{value}")
    source = env.world.source
    if env.layout is None and isinstance(source, GeneratedWorlds):
        world, default = source.params(options), source.world
        if (world.min_size, world.max_size) != (default.min_size, default.max_size):
            same = world.min_size == world.max_size
            parts.append(f"s{world.min_size}" if same else f"s{world.min_size}-{world.max_size}")
        parts += [name for name, usual in ((world.family, default.family),
                                           (world.split, default.split)) if name != usual]
    guidance = options.get("guidance")
    usual = (scenario_options(env.scenario) if env.scenario else EnvConfig()).guidance
    if guidance is not None and guidance != usual:
        parts.append("guided" if guided(env) else "unguided")
    assignment = options.get("assignment", "nearest")
    if assignment != "nearest":
        parts.append(assignment)
    if task_of(env) == "lifelong" and (env.layout is not None
                                       or env.world.defaults.task != "lifelong"):
        parts.append("lifelong")  # a layout file's name does not say it
    return "-".join(parts)


def guided(env: EnvSpec) -> bool:
    """Whether the env's observations carry the guidance (its option, or its scenario's)."""
    usual = (scenario_options(env.scenario) if env.scenario else EnvConfig()).guidance
    return bool(env.options.get("guidance", usual))


AUTO = "auto"
"""The default lattice planner; on a lifelong env it means
:data:`~sdrl.experts.lifelong_play.DEFAULT_LIFELONG_PLANNER` (:func:`planner_for_task`)."""


def default_planner(motion: Motion, task: Task = "collect") -> Planner:
    """The expert planner of a motion model and task: ``auto`` (lattice), ``ompl``
    (continuous), ``rhcr`` (lifelong tasks)."""
    if task == "lifelong":
        return DEFAULT_LIFELONG_PLANNER
    return OMPL if motion == "continuous" else AUTO


def planner_for_task(planner: Planner, task: Task) -> Planner:
    """``planner`` as it runs on a world of ``task``: on lifelong worlds :data:`AUTO` is
    :data:`~sdrl.experts.lifelong_play.DEFAULT_LIFELONG_PLANNER`.

    Raises:
        GenerationError: a tour planner on a lifelong world, or a lifelong planner on
            another.
    """
    if task != "lifelong":
        if planner in lifelong_planners():
            raise GenerationError(f"planner {planner!r} drives lifelong tasks; this env's "
                                  f"task is {task}: choose a tour planner, e.g. --planner auto")
        return planner
    if planner == AUTO:
        return DEFAULT_LIFELONG_PLANNER
    if planner not in lifelong_planners():
        raise GenerationError(f"planner {planner!r} plans finite cargo tours; lifelong experts "
                              f"need --planner {' or '.join(lifelong_planners())}")
    return planner


@dataclass(frozen=True)
class ExpertSpec:
    """What to generate; together with the layout's content it keys the cache."""

    env: EnvSpec = field(default_factory=EnvSpec)
    """The env the experts are planned and replayed in."""
    planner: Planner = AUTO
    """Planner: one of :func:`expert_planners` (``ompl`` for continuous motion; a lifelong
    planner for lifelong tasks, where ``auto`` means ``rhcr``)."""
    sampler: str = "bitstar"
    """The OMPL planner of ``ompl``'s legs (``planners.sampling.SAMPLING_PLANNERS``)."""
    episodes: int = 200
    """Verified episodes to keep."""
    seed: int = 0
    """Base seed; attempt ``i`` resets the env with ``seed * 1_000_000 + i``."""
    time_limit: float = 10.0
    """Planning time limit per episode, seconds (lifelong: the planner's seconds over the
    whole episode)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "planner", planner_for_task(self.planner, task_of(self.env)))
        if self.planner not in expert_planners():
            raise GenerationError(f"unknown planner {self.planner!r}; choose one of "
                                  f"{', '.join(expert_planners())}")
        if self.env.motion == "continuous" and self.planner != OMPL:
            raise GenerationError(
                f"planner {self.planner!r} plans on the lattice; continuous experts need "
                "--planner ompl"
            )
        if self.sampler not in SAMPLING_PLANNERS:
            raise GenerationError(
                f"unknown OMPL planner {self.sampler!r}; choose one of "
                f"{', '.join(SAMPLING_PLANNERS)}"
            )
        if not 1 <= self.episodes <= MAX_EPISODES:
            raise GenerationError(f"--episodes must be in 1..{MAX_EPISODES:,}, got "
                                  f"{self.episodes}")
        if not (math.isfinite(self.time_limit) and 0 <= self.time_limit <= MAX_TIME_LIMIT):
            raise GenerationError(f"--time-limit must be a number in [0, {MAX_TIME_LIMIT:g}] "
                                  f"s, got {self.time_limit}")
        largest = (MAX_RESET_SEED - self.max_attempts + 1) // SEED_STRIDE
        if not 0 <= self.seed <= largest:
            raise GenerationError(
                f"--seed must be in 0..{largest} so that every attempt's env reset seed (seed "
                f"* {SEED_STRIDE:,} + attempt) fits in 64 bits, got {self.seed}")

    @property
    def lifelong(self) -> bool:
        """Whether the env runs lifelong tasks (experts played by a lifelong planner)."""
        return task_of(self.env) == "lifelong"

    @property
    def dataset_id(self) -> str:
        """The Minari id, ``warehouse/<world>-<planner>[-continuous]-v0``; ``<world>`` is the
        scenario or layout name, then the settings that differ from its defaults (see
        :func:`world_label`), e.g. ``warehouse/procedural-k64-c128-s64-cbs-v0`` or
        ``warehouse/lifelong-rhcr-v0``. The planner
        is named as datasets named it before the planner registry
        (:func:`planners.registry.saved_name`: ``auto`` is ``cbs``, ``pp`` is
        ``prioritized``), so existing datasets and documented ids keep their names."""
        motion = "" if self.env.motion == "lattice" else f"-{self.env.motion}"
        return f"warehouse/{world_label(self.env)}-{saved_name(self.planner)}{motion}-v0"

    @property
    def max_attempts(self) -> int:
        """Attempts before generation gives up: three per episode, and 20 more."""
        return 3 * self.episodes + 20

    def attempt_seed(self, index: int) -> int:
        """The env reset seed of attempt ``index``."""
        return self.seed * SEED_STRIDE + index

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict of the settings (lifelong: with the planner's own settings,
        :func:`~sdrl.experts.lifelong_play.planner_config`)."""
        data = {"env": self.env.to_dict(), "planner": self.planner, "sampler": self.sampler,
                "episodes": self.episodes, "seed": self.seed, "time_limit": self.time_limit}
        if self.lifelong:  # collect specs keep the keys (and cache keys) they always had
            data["planner_config"] = planner_config(self.planner)
        return data

    def cache_key(self) -> str:
        """Hash of everything that changes the dataset (not the worker count); the planner
        by its name before the registry, as in :attr:`dataset_id`, so caches stay valid."""
        data = {**self.to_dict(), "planner": saved_name(self.planner),
                "layout_hash": self.env.layout_hash(), "version": GENERATOR_VERSION}
        if guided(self.env):  # observations of another layout (unguided keys as before)
            data["guidance"] = True
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]
