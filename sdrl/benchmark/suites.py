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
============== ======================================================= ===== ====== ========

A racks layout's start zone holds 2 x side vehicles, which caps the scale suites' generated
fleets (128 on 64 x 64, 256 on 128 x 128); the MovingAI map draws from all its free cells.
Step limits are ``4 * (rows + cols)`` (the procedural default) except the paper scenarios'
own (200, 100, 200). The MovingAI folder is ``--data``, else ``$MAPF_BENCHMARK_DIR``, else
``shared/data/mapf-benchmark`` beside the repository (as ``perf/planners_bench.py``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal, get_args

from sdrl.errors import CheckpointError, TrainConfigError
from warehouse.config import EnvConfig
from warehouse.loaders import load_layout
from warehouse.spec import EnvSpec
from warehouse.worlds import world, worlds

SuiteName = Literal["small", "procedural-32", "procedural-64", "movingai", "fleet", "scale-64",
                    "scale-128", "scale-movingai", "paper"]
"""The built-in suites (see the module doc)."""
SUITES: tuple[SuiteName, ...] = get_args(SuiteName)
MOVINGAI_MAP = "warehouse-10-20-10-2-1.map"
"""The MovingAI map of the ``movingai`` suite."""
STEPS_PER_CELL = 4
"""Step limit per cell of ``rows + cols`` (``warehouse.sources.WorldParams``' default)."""
GENERATED = "procedural"
"""The world whose held-out layouts the generated suites score."""
DEFAULT_SEED = 100_000
"""First env seed of every group (``sdrl.evaluate``'s, so ``paper`` scores its instances)."""
INSTANCE_OPTIONS = frozenset({"randomize", "reset_on_collision", "max_steps", "rewards",
                              "n_vehicles", "n_cargo", "motion", "linear_step",
                              "angular_step_deg", "pick_radius"}).union(
                                  *(w.source_options for w in worlds()))
"""Env options that make the instance (world, fleet, cargo, episode rules, and every world
source's own options): the suite's.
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
