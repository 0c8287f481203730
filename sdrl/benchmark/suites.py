"""Benchmark suites: lists of instance groups that every method is scored on.

An **instance** is an env spec and an env reset seed; a **group** is one env spec (a world,
a fleet size and a cargo count) with ``episodes`` instances on the seeds ``seed, seed + 1,
...``. Episode ``i`` of a group is the first episode of env ``i`` of the group's vector env
reset with ``seed``, which is the single env reset with ``seed + i`` (the engine's
guarantee), so a policy (batched) and a planner (one instance at a time) meet the same
layout, starts and cargo.

Generated worlds are the held-out worlds of ``procedural`` (its registry entry's
``held_out``, the ``eval`` split of :mod:`warehouse.sources`): their layout seeds lie in
``[2**31, 2**32)``, disjoint from every layout that ``--scenario procedural`` training draws
(``[0, 2**31)``), whatever the env seeds.

============== ======================================================= ===== ====== ========
suite          groups (world: vehicles K, cargo C)                      eps   limit  size
============== ======================================================= ===== ====== ========
small          held-out racks 16 x 16: K 2, C 4; K 4, C 8               4     128    tiny
procedural-32  held-out racks 32 x 32: K 8, C 24                        20    256
procedural-64  held-out racks 64 x 64: K 32, C 96                       10    512
movingai       ``warehouse-10-20-10-2-1.map``: K 32, C 64, drawn         10    896
fleet          held-out racks 32 x 32: K 4, 8, 16, 32 with C = 3 K      10    256
scale-64       held-out racks 64 x 64: K 32, 64, 128 with C = K         3     512
scale-128      held-out racks 128 x 128: K 64, 128, 256 with C = K      3     1024
scale-movingai the MovingAI map: K 128, 256, 512 with C = K             3     896
paper          ``dynamic``, ``simple-fixed``, ``complex-fixed``         10    own
lifelong       the MovingAI map and held-out racks 64 x 64: K 32, 64,   5     500    (task
               128, 256 with C = K open tasks                                        lifelong)
lifelong-large held-out racks 128 x 128: K 512, 1000 with C = K         2     500    (task
                                                                                     lifelong)
============== ======================================================= ===== ====== ========

A racks layout's start zone holds 2 x side vehicles, which caps the scale suites' generated
fleets (128 on 64 x 64, 256 on 128 x 128); the MovingAI map draws from all its free cells.
Step limits are ``4 * (rows + cols)`` (the procedural default) except the paper scenarios'
own (200, 100, 200). The MovingAI folder is ``--data``, else ``$MAPF_BENCHMARK_DIR``, else
``shared/data/mapf-benchmark`` beside the repository (as ``perf/planners_bench.py``).

**Lifelong groups** (``--task lifelong``, :class:`LifelongGroup`) are episodes of a fixed
horizon ``T`` (the limit is the ``lifelong`` suite's "limit") with ``C`` tasks open at every
step (:mod:`warehouse.lifelong`); they are scored by throughput, not success. Their
layouts:

* a MovingAI map (:func:`map_layout`, the convention of RHCR's warehouse, Li et al. 2021,
  whose task endpoints stand beside the shelves and whose workstations line the two
  sides): vehicles start on any free cell; pickups are the free cells beside a rack (an
  obstacle component that does not touch the map's edge); drops are the free cells of the
  two leftmost and the two rightmost free columns;
* a layout file: its own zones (``start_zone``, ``cargo_zone`` for pickups, ``drop_zone``,
  default the start zone);
* generated racks (:func:`generated_layout`): the layout of episode seed ``s`` is the
  ``racks`` generator's, with the procedural world's parameters, at held-out layout seed
  ``2**31 + s``; pickups are its cargo zone, drops its loading area (its start zone);
  vehicles start in the loading area when the fleet fits there, else on any free cell.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from sdrl.errors import CheckpointError, TrainConfigError
from warehouse.config import EnvConfig
from warehouse.distances import reachable_from
from warehouse.generate import generate_world
from warehouse.geometry import FREE, occupancy_grid
from warehouse.layout import Layout
from warehouse.loaders import load_layout
from warehouse.sources import SPLIT_SEEDS, WorldParams
from warehouse.spec import EnvSpec
from warehouse.textgrid import zone_cells
from warehouse.vector import WarehouseVectorEnv
from warehouse.worlds import world, worlds

SuiteName = Literal["small", "procedural-32", "procedural-64", "movingai", "fleet", "scale-64",
                    "scale-128", "scale-movingai", "paper"]
"""The built-in suites (see the module doc)."""
SUITES: tuple[SuiteName, ...] = get_args(SuiteName)
LifelongSuiteName = Literal["lifelong", "lifelong-large"]
"""The built-in suites of ``--task lifelong``."""
LIFELONG_SUITES: tuple[LifelongSuiteName, ...] = get_args(LifelongSuiteName)
LIFELONG_FLEETS = (32, 64, 128, 256)
"""Fleet sizes of the ``lifelong`` suite."""
LIFELONG_HORIZON = 500
"""Default steps of a lifelong episode (the horizon T)."""
LIFELONG_EPISODES = 5
"""Default episodes per group of the ``lifelong`` suite."""
LIFELONG_SIZE = 64
"""Side of the ``lifelong`` suite's generated racks layouts."""
LARGE_FLEETS = (512, 1000)
"""Fleet sizes of the ``lifelong-large`` suite (held-out racks ``LARGE_SIZE`` wide)."""
LARGE_SIZE = 128
LARGE_EPISODES = 2
"""Default episodes per group of the ``lifelong-large`` suite."""
SIDE_COLUMNS = 2
"""Free columns on each side of a MovingAI map that hold its drops (the workstations)."""
MOVINGAI_MAP = "warehouse-10-20-10-2-1.map"
"""The MovingAI map of the ``movingai`` suite."""
STEPS_PER_CELL = 4
"""Step limit per cell of ``rows + cols`` (``warehouse.sources.WorldParams``' default)."""
GENERATED = "procedural"
"""The world whose held-out layouts the generated suites score."""
DEFAULT_SEED = 100_000
"""First env seed of every group (``sdrl.evaluate``'s, so ``paper`` scores its instances)."""
INSTANCE_OPTIONS = frozenset({"randomize", "reset_on_collision", "max_steps", "rewards",
                              "n_vehicles", "n_cargo", "task", "task_rate", "task_assignment",
                              "motion", "linear_step",
                              "angular_step_deg", "pick_radius"}).union(
                                  *(w.source_options for w in worlds()))
"""Env options that make the instance (world, fleet, cargo, the task, episode rules, and
every world source's own options): the suite's.
Every other :class:`~warehouse.scenarios.EnvConfig` field shapes what a vehicle observes
(``obs_radius``, ``nearest_cargo``, and any observation option added later) and is taken
from the checkpoint's env."""
REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class InstanceGroup:
    """One env spec and the seeds of its instances.

    Attributes:
        name: the group's label in tables (e.g. ``racks-32x32-k8-c24``).
        env: the env every instance is made from.
        episodes: instances, on env seeds ``seed .. seed + episodes - 1``.
        seed: the first env seed.
        vehicles: the fleet size K (None: the layout's own).
    """

    name: str
    env: EnvSpec
    episodes: int
    seed: int = DEFAULT_SEED
    vehicles: int | None = None

    @property
    def seeds(self) -> range:
        """The env reset seed of each instance."""
        return range(self.seed, self.seed + self.episodes)


def default_data_dir() -> Path:
    """The MovingAI folder: ``$MAPF_BENCHMARK_DIR`` or ``shared/data/mapf-benchmark``
    beside the repository."""
    env = os.environ.get("MAPF_BENCHMARK_DIR")
    return Path(env) if env else REPO.parent / "shared" / "data" / "mapf-benchmark"


def generated(size: int, vehicles: int, cargo: int, episodes: int, seed: int) -> InstanceGroup:
    """Held-out (``split="eval"``) rack layouts of ``size x size`` cells."""
    env = EnvSpec(GENERATED, options={"min_size": size, "max_size": size,
                                      **world(GENERATED).held_out,
                                      "n_vehicles": vehicles, "n_cargo": cargo})
    return InstanceGroup(f"racks-{size}x{size}-k{vehicles}-c{cargo}", env, episodes, seed,
                         vehicles)


def layout_group(path: Path, vehicles: int | None, cargo: int | None, episodes: int, seed: int,
                 max_steps: int | None = None) -> InstanceGroup:
    """A layout file or MovingAI map; with ``vehicles`` and ``cargo`` both drawn at every
    reset from its zones, else its own fixed vehicles and cargo.

    Raises:
        TrainConfigError: only one of the counts given, or a map without them.
        LayoutError: the file is missing or bad.
    """
    if (vehicles is None) != (cargo is None):
        raise TrainConfigError("give both --vehicles and --cargo (drawn at every reset), or "
                               "neither (the layout's own vehicles and cargo)")
    layout = load_layout(path)
    if vehicles is None and not layout.vehicles:
        raise TrainConfigError(f"{path} has no vehicles or cargo of its own (a MovingAI map "
                               "or a zoned layout): give --vehicles K and --cargo C")
    rows, cols = layout.shape
    options: dict[str, Any] = {"max_steps": max_steps or STEPS_PER_CELL * (rows + cols)}
    name = path.stem
    if vehicles is not None:
        options.update(n_vehicles=vehicles, n_cargo=cargo, randomize=True)
        name = f"{name}-k{vehicles}-c{cargo}"
    env = EnvSpec(None, layout=str(path), options=options)
    return InstanceGroup(name, env, episodes, seed, vehicles or len(layout.vehicles))


def paper_groups(episodes: int, seed: int) -> list[InstanceGroup]:
    """The paper's three scenarios with their own options."""
    return [InstanceGroup(w.name, EnvSpec(w.name), episodes, seed, len(w.source.layout().vehicles))
            for w in worlds() if w.paper]


def movingai_map(data_dir: Path | None) -> Path:
    """The MovingAI warehouse map in ``data_dir`` (default: :func:`default_data_dir`).

    Raises:
        TrainConfigError: it is not there.
    """
    folder = data_dir or default_data_dir()
    path = folder / MOVINGAI_MAP
    if not path.is_file():
        raise TrainConfigError(f"the movingai and scale suites need {MOVINGAI_MAP}, not found "
                               f"in {folder}; give --data DIR or set $MAPF_BENCHMARK_DIR")
    return path


def suite_groups(name: SuiteName, episodes: int | None = None, seed: int = DEFAULT_SEED,
                 data_dir: Path | None = None) -> list[InstanceGroup]:
    """The groups of a built-in suite (``episodes`` overrides each group's count).

    Raises:
        TrainConfigError: an unknown suite, or the MovingAI map is not in the data folder.
    """
    def eps(default: int) -> int:
        return episodes if episodes is not None else default

    if name == "small":
        return [generated(16, 2, 4, eps(4), seed), generated(16, 4, 8, eps(4), seed)]
    if name == "procedural-32":
        return [generated(32, 8, 24, eps(20), seed)]
    if name == "procedural-64":
        return [generated(64, 32, 96, eps(10), seed)]
    if name == "fleet":
        return [generated(32, k, 3 * k, eps(10), seed) for k in (4, 8, 16, 32)]
    if name == "scale-64":
        return [generated(64, k, k, eps(3), seed) for k in (32, 64, 128)]
    if name == "scale-128":
        return [generated(128, k, k, eps(3), seed) for k in (64, 128, 256)]
    if name == "scale-movingai":
        return [layout_group(movingai_map(data_dir), k, k, eps(3), seed)
                for k in (128, 256, 512)]
    if name == "paper":
        return paper_groups(eps(10), seed)
    if name == "movingai":
        return [layout_group(movingai_map(data_dir), 32, 64, eps(10), seed)]
    raise TrainConfigError(f"unknown suite {name!r}; choose one of {', '.join(SUITES)}")


def _json_value(value: Any) -> Any:
    return {f.name: _json_value(getattr(value, f.name)) for f in fields(value)} \
        if is_dataclass(value) and not isinstance(value, type) else value


def observation_options(trained: EnvSpec) -> dict[str, Any]:
    """The options of ``trained`` (a checkpoint's env) that shape the observation: the
    effective value (the scenario's defaults included) of every env option outside
    :data:`INSTANCE_OPTIONS`, given explicitly so that a suite's own scenario defaults
    (``procedural`` turns the guidance on) cannot change what the policy sees.

    Raises:
        CheckpointError: the checkpoint was trained in the continuous motion model (the
            suites and planners are on the lattice).
    """
    if trained.motion != "lattice":
        raise CheckpointError(f"the checkpoint was trained with motion={trained.motion!r}; "
                              "the benchmark suites and planners are lattice only")
    entry = world(trained.scenario)
    config = entry.defaults.with_options(**{k: v for k, v in trained.options.items()
                                            if k not in entry.source_options})
    return {f.name: _json_value(getattr(config, f.name)) for f in fields(EnvConfig)
            if f.name not in INSTANCE_OPTIONS}


def with_options(group: InstanceGroup, options: dict[str, Any]) -> InstanceGroup:
    """``group`` with further env options (a checkpoint's observation options)."""
    if not options:
        return group
    env = replace(group.env, options={**group.env.options, **options})
    return replace(group, env=env)


# ---------------------------------------------------------------------- lifelong groups
@dataclass(frozen=True)
class LifelongGroup:
    """One world and fleet of ``--task lifelong``, and the seeds of its episodes.

    Attributes:
        name: the group's label in tables (e.g. ``warehouse-10-20-10-2-1-k32-c32``).
        world: the world's label, shared by the groups of every fleet size on it (a plot
            panel each).
        vehicles: the fleet size K.
        tasks: open tasks C at every step.
        horizon: steps per episode T.
        episodes: episodes, on env seeds ``seed .. seed + episodes - 1``.
        seed: the first env seed.
        layout: the layout of every episode; None: generated per episode (``size``).
        size: side of the generated racks layouts (with ``layout`` None).
        options: further env options (a checkpoint's observation options).
    """

    name: str
    world: str
    vehicles: int
    tasks: int
    horizon: int
    episodes: int
    seed: int = DEFAULT_SEED
    layout: Layout | None = None
    size: int | None = None
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def seeds(self) -> range:
        """The env reset seed of each episode."""
        return range(self.seed, self.seed + self.episodes)

    def layout_for(self, seed: int) -> Layout:
        """The layout of the episode of env seed ``seed``."""
        if self.layout is not None:
            return self.layout
        assert self.size is not None  # a generated group has a size
        return generated_layout(self.size, self.vehicles, seed)

    def make(self, layout: Layout) -> WarehouseVectorEnv:
        """The single lifelong env (a vector env of one) on ``layout``.

        Raises:
            WarehouseError: the counts do not fit the layout's zones, or a bad layout.
        """
        return WarehouseVectorEnv(
            num_envs=1, scenario="lifelong", layout=layout,
            **{"randomize": True, "reset_on_collision": False, **self.options,
               "task": "lifelong", "n_vehicles": self.vehicles, "n_cargo": self.tasks,
               "max_steps": self.horizon})


def _beside(mask: np.ndarray) -> np.ndarray:
    """Cells 4-adjacent to a cell of ``mask``."""
    near = np.zeros_like(mask)
    near[1:] |= mask[:-1]
    near[:-1] |= mask[1:]
    near[:, 1:] |= mask[:, :-1]
    near[:, :-1] |= mask[:, 1:]
    return near


def map_layout(path: Path) -> Layout:
    """A MovingAI map with the lifelong zones of the module doc (RHCR's convention).

    Raises:
        LayoutError: the file is missing or bad.
        TrainConfigError: the map has no free cell beside a rack, or fewer than four free
            columns.
    """
    layout = load_layout(path)
    free = occupancy_grid(layout) == FREE
    blocked = ~free
    edge = np.zeros_like(blocked)
    edge[[0, -1], :] = edge[:, [0, -1]] = True
    walls = reachable_from(blocked, np.argwhere(blocked & edge)[:, ::-1])
    pickups = _beside(blocked & ~walls) & free
    columns = np.flatnonzero(free.any(axis=0))
    if not pickups.any() or len(columns) < 2 * SIDE_COLUMNS:
        raise TrainConfigError(f"--map {path}: lifelong tasks need racks (obstacles away from "
                               "the map's edge) and free columns on both sides; give a layout "
                               "file with cargo_zone and drop_zone instead (--layout)")
    sides = np.zeros_like(free)
    sides[:, np.r_[columns[:SIDE_COLUMNS], columns[-SIDE_COLUMNS:]]] = True
    return replace(layout, start_zone=None, cargo_zone=zone_cells(pickups),
                   drop_zone=zone_cells(sides & free))


def generated_layout(size: int, vehicles: int, seed: int) -> Layout:
    """The held-out racks layout of env seed ``seed`` with the lifelong zones of the module
    doc (for a fleet of ``vehicles``)."""
    params = WorldParams(min_size=size, max_size=size).params(size, size)
    generated = generate_world(SPLIT_SEEDS["eval"] + seed, params)
    layout = generated.layout
    fits = vehicles <= int(generated.start_mask.sum())
    return replace(layout, start_zone=layout.start_zone if fits else None,
                   drop_zone=zone_cells(generated.start_mask))


def lifelong_file_group(path: Path, as_map: bool, vehicles: int, tasks: int | None,
                        horizon: int, episodes: int, seed: int) -> LifelongGroup:
    """The group of a layout file (its own zones) or, ``as_map``, of a MovingAI map.

    Raises:
        LayoutError: the file is missing or bad.
    """
    layout = map_layout(path) if as_map else load_layout(path)
    tasks = tasks or vehicles
    return LifelongGroup(f"{path.stem}-k{vehicles}-c{tasks}", path.stem, vehicles, tasks,
                         horizon, episodes, seed, layout=layout)


def lifelong_groups(name: str, episodes: int | None = None, seed: int = DEFAULT_SEED,
                    data_dir: Path | None = None, horizon: int = LIFELONG_HORIZON
                    ) -> list[LifelongGroup]:
    """The groups of a built-in lifelong suite (module doc).

    Raises:
        TrainConfigError: an unknown suite, or the MovingAI map is not in the data folder.
    """
    if name not in LIFELONG_SUITES:
        raise TrainConfigError(f"unknown lifelong suite {name!r}; choose one of "
                               f"{', '.join(LIFELONG_SUITES)}")
    if name == "lifelong-large":
        count = episodes if episodes is not None else LARGE_EPISODES
        world_name = f"racks-{LARGE_SIZE}x{LARGE_SIZE}"
        return [LifelongGroup(f"{world_name}-k{k}-c{k}", world_name, k, k, horizon, count,
                              seed, size=LARGE_SIZE) for k in LARGE_FLEETS]
    count = episodes if episodes is not None else LIFELONG_EPISODES
    path = movingai_map(data_dir)
    on_map = [lifelong_file_group(path, True, k, k, horizon, count, seed)
              for k in LIFELONG_FLEETS]
    world_name = f"racks-{LIFELONG_SIZE}x{LIFELONG_SIZE}"
    on_racks = [LifelongGroup(f"{world_name}-k{k}-c{k}", world_name, k, k, horizon, count,
                              seed, size=LIFELONG_SIZE) for k in LIFELONG_FLEETS]
    return on_map + on_racks


def with_lifelong_options(group: LifelongGroup, options: Mapping[str, Any]) -> LifelongGroup:
    """``group`` with further env options (a checkpoint's observation options)."""
    return replace(group, options={**group.options, **options}) if options else group
