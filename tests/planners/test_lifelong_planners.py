"""Lifelong planners (RHCR, guided PIBT) in a tiny never-ending world written here.

The world shares no code with the planners beyond the frame and distance types: each step
it applies the actions, checks every move against the free mask and every pair of vehicles
for vertex and swap conflicts, and gives a vehicle on its goal a new random free goal.
"""

from __future__ import annotations

import numpy as np
import pytest

from planners.errors import InstanceError
from planners.lifelong import (
    LIFELONG_PLANNERS,
    RHCR,
    GuidedPIBT,
    GuidedPIBTConfig,
    RHCRConfig,
    make_lifelong_planner,
)
from planners.shield.frame import Frame, GoalDistances
from warehouse.distances import FAR


def warehouse_grid() -> np.ndarray:
    """10 x 21: aisles on rows 0, 3, 6, 9, shelf blocks of 4 x 2 with 1-wide gaps."""
    free = np.ones((10, 21), dtype=bool)
    for top in (1, 4, 7):
        for left in (2, 7, 12):
            free[top:top + 2, left:left + 4] = False
    return free


def open_grid() -> np.ndarray:
    return np.ones((12, 12), dtype=bool)


class World:
    """Vehicles with random goals on a grid; ``step`` checks and applies one joint action."""

    def __init__(self, free: np.ndarray, n: int, seed: int, idle: int = 0):
        self.frame = Frame.from_grid(free)
        self.rng = np.random.default_rng(seed)
        self.free_cells = np.flatnonzero(self.frame.free)
        self.size = self.frame.free.size
        self.cells = self.rng.choice(self.free_cells, n, replace=False)
        self.goals = np.full(n, -1, dtype=np.int64)
        self.table = np.full((n, self.size), FAR, dtype=np.int16)
        self.idle = np.arange(n) < idle
        self.delivered = 0
        self.arrivals: list[tuple[int, int]] = []
        self.t = 0
        self.assign(np.flatnonzero(~self.idle))

    def assign(self, vehicles: np.ndarray, goals: np.ndarray | None = None) -> None:
        if not len(vehicles):
            return
        if goals is None:
            goals = self.rng.choice(self.free_cells, len(vehicles))
            clash = goals == self.cells[vehicles]
            goals[clash] = self.rng.choice(self.free_cells, int(clash.sum()))
        self.goals[vehicles] = goals
        fields = GoalDistances.from_goals(self.frame, goals).table.reshape(len(goals), -1)
        self.table[vehicles] = fields

    @property
    def distances(self) -> GoalDistances:
        return GoalDistances(self.table.ravel(), np.arange(len(self.cells)), self.size)

    def step(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        n = len(self.cells)
        assert actions.shape == (n,) and actions.dtype == np.int64
        assert ((actions >= 0) & (actions <= 4)).all()
        nxt = self.cells + self.frame.moves[actions]
        assert self.frame.free[nxt].all(), f"t={self.t}: a move into a blocked cell"
        assert len(set(nxt.tolist())) == n, f"t={self.t}: vertex conflict"
        where = {c: i for i, c in enumerate(self.cells.tolist())}
        for i, c in enumerate(nxt.tolist()):
            j = where.get(c)
            assert j is None or j == i or nxt[j] != self.cells[i], f"t={self.t}: swap {i}, {j}"
        self.cells = nxt
        self.t += 1
        done = np.flatnonzero((self.cells == self.goals) & ~self.idle)
        self.delivered += len(done)
        self.arrivals += [(int(i), self.t) for i in done]
        self.assign(done)

    def run(self, planner, steps: int) -> int:
        planner.reset(len(self.cells))
        for _ in range(steps):
            self.step(planner(self.frame, self.cells, self.goals, self.distances))
        return self.delivered


PLANNERS = {"rhcr": lambda: RHCR(RHCRConfig(time_limit=5.0)), "pibt": GuidedPIBT}
GRIDS = {"warehouse": (warehouse_grid, 24), "open": (open_grid, 40)}
MIN_DELIVERIES = {("rhcr", "warehouse"): 180, ("rhcr", "open"): 500,
                  ("pibt", "warehouse"): 150, ("pibt", "open"): 600}
"""Measured 200-step deliveries over seeds 0-3: rhcr 254-259 (warehouse) and 692-734
(open), pibt 201-239 and 827-848."""


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("name", PLANNERS)
def test_collision_free_and_delivers(name, grid):
    make, n = GRIDS[grid]
    for seed in (0, 1):
        world = World(make(), n, seed)
        delivered = world.run(PLANNERS[name](), 200)
        assert delivered >= MIN_DELIVERIES[name, grid], (seed, delivered)


@pytest.mark.parametrize("name", PLANNERS)
def test_idle_vehicles_are_safe_and_let_others_deliver(name):
    world = World(warehouse_grid(), 24, seed=3, idle=8)
    start = world.cells[:8].copy()
    assert world.run(PLANNERS[name](), 150) >= 80  # measured 141 (rhcr), 149 (pibt)
    assert (world.goals[:8] == -1).all()
    assert (world.cells[:8] != start).any()  # pushed aside at least once, never stuck


@pytest.mark.parametrize("name", PLANNERS)
def test_lone_idle_vehicle_waits(name):
    world = World(open_grid(), 1, seed=0, idle=1)
    start = world.cells.copy()
    world.run(PLANNERS[name](), 12)
    assert (world.cells == start).all()


@pytest.mark.parametrize("name", PLANNERS)
def test_idle_vehicle_steps_into_a_pocket(name):
    free = np.zeros((2, 7), dtype=bool)
    free[0] = True
    free[1, 3] = True  # the only place to pass
    world = World(free, 2, seed=0, idle=1)
    frame = world.frame
    world.cells = frame.flat(np.array([[3, 0], [0, 0]]))
    world.assign(np.array([1]), frame.flat(np.array([[6, 0]])))
    world.run(PLANNERS[name](), 20)
    assert world.arrivals and world.arrivals[0][0] == 1


def test_pibt_swap_passes_head_on_at_a_dead_end():
    """Vehicle 0 sits at a corridor's dead end and must get past vehicle 1, who wants its
    cell; the one place to pass is a side pocket. Plain PIBT deadlocks whenever vehicle 1
    has the higher priority; the swap operation (the default) backs both up to the pocket."""
    free = np.zeros((2, 6), dtype=bool)
    free[0] = True
    free[1, 2] = True

    def passes(swap: bool, seed: int) -> bool:
        world = World(free, 2, seed=0)
        world.cells = world.frame.flat(np.array([[5, 0], [4, 0]]))
        world.assign(np.array([0, 1]), world.frame.flat(np.array([[0, 0], [5, 0]])))
        world.run(GuidedPIBT(GuidedPIBTConfig(swap=swap, seed=seed)), 20)
        return any(i == 0 for i, _ in world.arrivals)

    assert all(passes(True, seed) for seed in range(6))
    assert not all(passes(False, seed) for seed in range(6))


def test_rhcr_alone_follows_shortest_paths():
    """Each arrival comes the goal's distance after the first replan (every ``period``
    steps) at or after the goal was given: the first after exactly its distance."""
    world = World(warehouse_grid(), 1, seed=5)
    period = 3
    planner = RHCR(RHCRConfig(window=4, period=period))
    planner.reset(1)
    given, distance = 0, world.distances.of(0, int(world.cells[0]))
    checked = 0
    while checked < 6:
        before = len(world.arrivals)
        world.step(planner(world.frame, world.cells, world.goals, world.distances))
        if len(world.arrivals) > before:
            arrival = world.arrivals[-1][1]
            assert arrival == -(-given // period) * period + distance, checked
            given, distance = arrival, world.distances.of(0, int(world.cells[0]))
            checked += 1


def test_pibt_alone_follows_shortest_paths():
    world = World(warehouse_grid(), 1, seed=5)
    planner = GuidedPIBT()
    planner.reset(1)
    given, distance = 0, world.distances.of(0, int(world.cells[0]))
    while len(world.arrivals) < 6:
        before = len(world.arrivals)
        world.step(planner(world.frame, world.cells, world.goals, world.distances))
        if len(world.arrivals) > before:
            assert world.t - given == distance
            given, distance = world.t, world.distances.of(0, int(world.cells[0]))


def test_rhcr_tiny_time_limit_is_collision_free():
    world = World(warehouse_grid(), 24, seed=0)
    planner = RHCR(RHCRConfig(time_limit=1e-6))
    world.run(planner, 40)
    stats = planner.stats
    assert stats["replans"] == 8 and stats["timeouts"] >= 7 and stats["fallbacks"] > 0


class FakeClock:
    """Seconds that advance by one on every read."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def test_rhcr_partial_plans_are_collision_free():
    """A budget of about 24 clock reads plans some of the 30 vehicles each replan (half of
    it in restarts, the rest in the parked pass); the others wait, and nothing collides."""
    world = World(open_grid(), 30, seed=2)
    planner = RHCR(RHCRConfig(time_limit=24.0), clock=FakeClock())
    delivered = world.run(planner, 200)
    stats = planner.stats
    assert stats["timeouts"] == stats["replans"] == 40
    assert 0 < stats["fallbacks"] < 30 * 40
    assert delivered > 0


def test_rhcr_replans_when_vehicles_did_not_move_as_planned():
    world = World(open_grid(), 3, seed=0)
    planner = RHCR()
    planner.reset(3)
    first = planner(world.frame, world.cells, world.goals, world.distances)
    assert (first != 0).any()
    planner(world.frame, world.cells, world.goals, world.distances)  # the env held them
    assert planner.stats["resyncs"] == 1 and planner.stats["replans"] == 2


@pytest.mark.parametrize("name", PLANNERS)
def test_same_seed_same_actions(name):
    runs = []
    for _ in range(2):
        world = World(warehouse_grid(), 20, seed=4)
        world.run(PLANNERS[name](), 60)
        runs.append(world.cells.copy())
    assert (runs[0] == runs[1]).all()


@pytest.mark.parametrize(("options", "words"), [
    ({"window": 4, "period": 5}, "window >= period"),
    ({"period": 0}, "window >= period >= 1"),
    ({"time_limit": 0.0}, "time_limit"),
    ({"time_limit": float("nan")}, "time_limit"),
    ({"window": 2.5}, "integers"),
])
def test_rhcr_config_errors(options, words):
    with pytest.raises(InstanceError, match=words):
        RHCRConfig(**options)


def test_pibt_config_errors():
    with pytest.raises(InstanceError, match="seed"):
        GuidedPIBTConfig(seed="1")  # type: ignore[arg-type]
    with pytest.raises(InstanceError, match="swap"):
        GuidedPIBTConfig(swap=1)  # type: ignore[arg-type]


def test_make_lifelong_planner():
    with pytest.raises(InstanceError, match="choose one of rhcr, pibt"):
        make_lifelong_planner("lacam")
    with pytest.raises(InstanceError, match="'horizon'.*window, period, time_limit, seed"):
        make_lifelong_planner("rhcr", horizon=3)
    planner = make_lifelong_planner("rhcr", window=6, period=2)
    assert isinstance(planner, RHCR) and planner.config == RHCRConfig(window=6, period=2)
    assert make_lifelong_planner("pibt").name == "pibt"
    assert {e.name for e in LIFELONG_PLANNERS.values()} == set(LIFELONG_PLANNERS)


@pytest.mark.parametrize("name", PLANNERS)
def test_bad_inputs_name_the_vehicle(name):
    world = World(open_grid(), 4, seed=0)
    planner = PLANNERS[name]()
    planner.reset(4)
    cells = world.cells.copy()
    cells[3] = cells[1]
    with pytest.raises(InstanceError, match=r"vehicles \[1, 3\] share"):
        planner(world.frame, cells, world.goals, world.distances)
    goals = world.goals.copy()
    goals[2] = 0  # a border cell
    with pytest.raises(InstanceError, match="vehicle 2 has goal 0"):
        planner(world.frame, world.cells, goals, world.distances)
    with pytest.raises(InstanceError, match="reset"):
        planner(world.frame, world.cells[:3], world.goals[:3],
                GoalDistances(world.table.ravel(), np.arange(3), world.size))


def test_rhcr_keeps_its_tables_for_an_equal_frame():
    world = World(open_grid(), 3, seed=0)
    planner = RHCR()
    planner.reset(3)
    world.step(planner(world.frame, world.cells, world.goals, world.distances))
    tables = planner._lattice
    copy = Frame(world.frame.free.copy(), world.frame.stride)
    for _ in range(2):
        world.step(planner(copy, world.cells, world.goals, world.distances))
    assert planner._lattice is tables and planner.stats["resyncs"] == 0


@pytest.mark.parametrize("name", PLANNERS)
def test_stats(name):
    world = World(open_grid(), 6, seed=0)
    planner = PLANNERS[name]()
    world.run(planner, 10)
    stats = planner.stats
    assert stats["planning_seconds"] > 0
    assert all(isinstance(v, float) for v in stats.values())
    key = "replans" if name == "rhcr" else "steps"
    assert stats[key] == (2 if name == "rhcr" else 10)


def test_world_catches_collisions():
    """The checks the tests rely on fire on a swap and a vertex conflict."""
    world = World(open_grid(), 2, seed=0)
    world.cells = world.frame.flat(np.array([[0, 0], [1, 0]]))
    with pytest.raises(AssertionError, match="swap"):
        world.step(np.array([2, 4]))
    world.cells = world.frame.flat(np.array([[0, 0], [2, 0]]))
    with pytest.raises(AssertionError, match="vertex"):
        world.step(np.array([2, 4]))
    with pytest.raises(AssertionError, match="blocked"):
        world.step(np.array([1, 0]))
