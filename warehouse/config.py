"""The options of a warehouse environment (:class:`EnvConfig`) and their limits.

A world source (:mod:`warehouse.worlds`) sets their defaults; an env's keywords override
them. The limits keep every option where the engine stays fast and its counters exact.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal, get_args

from warehouse.errors import ConfigError
from warehouse.geometry import MAX_CELLS, MAX_LENGTH
from warehouse.rewards import RewardConfig
from warehouse.validate import check_option

Motion = Literal["lattice", "continuous"]
"""The motion models (DESIGN: planner outputs are executable in both)."""
MOTIONS: tuple[Motion, ...] = get_args(Motion)
Task = Literal["collect", "lifelong", "mapf"]
"""What an episode asks of the fleet: collect the cargo on the floor (the paper's task),
deliver a never-ending stream of pickup-and-drop tasks (:mod:`warehouse.lifelong`), or bring
each vehicle to its own goal (one-shot MAPF, :mod:`warehouse.mapf`)."""
TASKS: tuple[Task, ...] = get_args(Task)
TaskAssignment = Literal["greedy", "optimal"]
"""How lifelong tasks are matched to the free vehicles without one (:mod:`warehouse.lifelong`)."""
TASK_ASSIGNMENTS: tuple[TaskAssignment, ...] = get_args(TaskAssignment)
TASK_METRICS: dict[str, tuple[str, ...]] = {
    "collect": (),
    "lifelong": ("deliveries", "throughput", "throughput_per_vehicle", "service_time",
                 "collisions_per_vehicle", "idle_fraction"),
    "mapf": ("csr", "isr", "makespan", "sum_of_costs"),
}
"""The episode metrics each task adds to the paper's (``info["metrics"]``)."""
Assignment = Literal["nearest", "greedy", "tours"]
"""Which cargo each vehicle aims at (:mod:`warehouse.assignment`)."""
ASSIGNMENTS: tuple[Assignment, ...] = get_args(Assignment)
CONTINUOUS_STEPS_FACTOR = 3
"""A continuous episode's default step limit is the scenario's times this: half-cell drives
and turns need about three actions per lattice move."""
MAX_STEPS = 1_000_000_000
"""Largest ``max_steps``: a billion steps is days of simulation, and the counters stay far
from overflowing."""
MAX_OBS_RADIUS = 32
"""Largest ``obs_radius``: a 65 x 65 window is 12,675 values per vehicle, and every env's
grid is padded by the radius."""
MAX_NEAREST_CARGO = 256
"""Largest ``nearest_cargo`` (4 observation values each)."""
MAX_CELL_PIXELS = 32
"""Largest edge of a cell in a picture (``--cell-pixels``): a 256 x 256 layout is then
8192 x 8192 pixels, 200 MB of RGB."""


def physical_memory() -> int:
    """Bytes of memory this machine has (``os.sysconf``)."""
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def gib(nbytes: float) -> str:
    """A byte count for a message, in GiB or TiB."""
    size = nbytes / 2**30
    return f"{size / 1024:,.1f} TiB" if size >= 1024 else f"{size:,.1f} GiB"


def check_memory(need: int, what: str, fix: str,
                 error: type[ValueError] = ConfigError) -> None:
    """Refuse arrays estimated at ``need`` bytes that this machine's memory cannot hold, before
    any is allocated (numpy would fail deep inside with a MemoryError, or the kernel kill
    the process halfway).

    Args:
        need: the estimate, bytes.
        what: what needs it, named by its flags (``"--num-envs 4096 x ..."``).
        fix: which flags to lower.
        error: the error class to raise (each package its own).
    """
    have = physical_memory()
    if need > have:
        raise error(f"{what} need about {gib(need)} of memory, more than this machine's "
                    f"{gib(have)}; {fix}")


@dataclass(frozen=True)
class EnvConfig:
    """Options of a warehouse environment (the scenario sets defaults, kwargs override)."""

    randomize: bool = False
    """Draw new vehicle and cargo cells (distinct, free, connected) at every reset."""
    reset_on_collision: bool = False
    """End the episode (terminated) as soon as any vehicle collides."""
    max_steps: int = 200
    """Truncate the episode after this many steps (1 to 10^9)."""
    rewards: RewardConfig = field(default_factory=RewardConfig)
    """The external reward table and shaping rule."""
    obs_radius: int = 3
    """Radius of the egocentric window: it spans (2 r + 1) x (2 r + 1) cells (1 to 32)."""
    nearest_cargo: int = 3
    """Number of nearest uncollected cargoes described in the observation vector (1 to
    256)."""
    guidance: bool = False
    """Append, for each of the nearest cargoes, which of the four moves start a shortest
    path to it (read from the geodesic distance fields; :mod:`warehouse.observe`)."""
    assignment: Assignment = "nearest"
    """The cargo a vehicle aims at (first in its observed cargoes, and the ``closer``
    shaping's target): ``nearest``; ``greedy``, a unique one per vehicle, closest pairs
    first; ``tours``, the next of a plan given by ``WarehouseCore.set_tours`` (greedy until
    then). See :mod:`warehouse.assignment`."""
    n_vehicles: int | None = None
    """Vehicles per episode, drawn from the layout's start zone (needs ``randomize``); None:
    the layout's own vehicles."""
    n_cargo: int | None = None
    """Cargoes per episode, drawn from the layout's cargo zone (needs ``randomize``); None:
    the layout's own cargo."""
    task: Task = "collect"
    """``collect`` (episodes end when the cargo is gone), ``lifelong`` (``n_cargo`` tasks open
    at every step, each a pickup and a delivery; episodes truncate at ``max_steps``; see
    :mod:`warehouse.lifelong`) or ``mapf`` (cargo ``i`` is vehicle ``i``'s goal; success when
    all stand on their goals; :mod:`warehouse.mapf`)."""
    task_rate: float | None = None
    """``task="lifelong"``: new tasks arrive at this mean rate (tasks per step, a Poisson
    stream) and wait for a free slot of the ``n_cargo``; None: each delivered task is
    replaced at once."""
    task_assignment: TaskAssignment = "greedy"
    """``task="lifelong"``: match free vehicles to waiting tasks greedily, closest pair first,
    or ``optimal`` (least total distance, a Hungarian matching per env)."""
    motion: Motion = "lattice"
    """``lattice`` (wait or move one cell N/E/S/W) or ``continuous`` (unicycle poses)."""
    linear_step: float = 0.5
    """Continuous model: metres driven by one forward or backward action (positive, at most
    10,000)."""
    angular_step_deg: float = 45.0
    """Continuous model: degrees turned by one turn action, in (0, 180]."""
    pick_radius: float = 0.4
    """Continuous model: a cargo is picked when a vehicle centre comes this close (metres)."""

    def __post_init__(self) -> None:
        check_option("max_steps", self.max_steps, 1, MAX_STEPS, integer=True)
        check_option("obs_radius", self.obs_radius, 1, MAX_OBS_RADIUS, integer=True,
                     note=" (the window holds 3 (2 r + 1)^2 values)")
        check_option("nearest_cargo", self.nearest_cargo, 1, MAX_NEAREST_CARGO, integer=True)
        for name in ("n_vehicles", "n_cargo"):
            count = getattr(self, name)
            if count is not None:
                check_option(name, count, 1, MAX_CELLS, integer=True,
                             note=" (or None for the layout's)")
        if self.motion not in MOTIONS:
            raise ConfigError(f"motion must be one of {', '.join(MOTIONS)}, got {self.motion!r}")
        if self.task not in TASKS:
            raise ConfigError(f"task must be one of {', '.join(TASKS)}, got {self.task!r}")
        if self.task_assignment not in TASK_ASSIGNMENTS:
            raise ConfigError(f"task_assignment must be one of {', '.join(TASK_ASSIGNMENTS)}, "
                              f"got {self.task_assignment!r}")
        if self.task_rate is not None:
            check_option("task_rate", self.task_rate, 0.0, 1e6, above=True,
                         note=" tasks per step (or None)")
            if self.task != "lifelong":
                raise ConfigError(f"task_rate sets lifelong task arrivals; this env has "
                                  f"task={self.task!r}")
        if self.assignment not in ASSIGNMENTS:
            raise ConfigError(f"assignment must be one of {', '.join(ASSIGNMENTS)}, got "
                              f"{self.assignment!r}")
        check_option("linear_step", self.linear_step, 0.0, MAX_LENGTH, above=True, note=" metres")
        check_option("angular_step_deg", self.angular_step_deg, 0.0, 180.0, above=True)
        check_option("pick_radius", self.pick_radius, 0.0, MAX_LENGTH, above=True, note=" metres")
        if not isinstance(self.rewards, RewardConfig):
            raise ConfigError("rewards must be a RewardConfig (or a dict of its fields)")

    def with_options(self, **options: Any) -> EnvConfig:
        """A copy with the given fields replaced; a dict for ``rewards`` is converted."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ConfigError(
                f"unknown env option '{unknown[0]}'; allowed: {', '.join(sorted(known))}"
            )
        if isinstance(options.get("rewards"), dict):
            options["rewards"] = RewardConfig.from_dict(options["rewards"])
        return replace(self, **options)
