"""The planner oracle: its labels are optimal next actions, and training with it works.

Optimality is checked against computations that share no code with the tour planner: brute
force over visiting orders on BFS distances (one vehicle) and a breadth-first search over
joint states with the env's conflict rules (two vehicles); and against CBS itself, whose
optimal sum of costs along the planner's tours must fall by one per moving vehicle.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import torch

from planners.grid.cbs import solve_cbs
from planners.grid.graph import GridMap
from planners.grid.instance import Instance
from planners.grid.tours import plan_cargo_tours
from sdrl.errors import TrainConfigError
from sdrl.experts.oracle import PlannerOracle, VisitedState, visited_state
from sdrl.learners.dagger import OracleBuffer, OracleConfig
from sdrl.learners.onpolicy import PPOBaselineConfig, SDRLConfig
from sdrl.learners.variants import variant
from sdrl.train import main as train_main
from sdrl.training.config import TrainConfig
from warehouse.actions import MOVES
from warehouse.geometry import FREE, occupancy_grid
from warehouse.layout import Box, Layout
from warehouse.vector import WarehouseVectorEnv

Cells = tuple[tuple[int, int], ...]


def bfs(free: np.ndarray, start: tuple[int, int]) -> dict[tuple[int, int], int]:
    """Lattice distances from ``start`` (``(col, row)``) over the free cells."""
    dist, queue = {start: 0}, deque([start])
    while queue:
        c, r = queue.popleft()
        for dc, dr in MOVES[1:].tolist():
            nxt = (c + dc, r + dr)
            if (0 <= nxt[0] < free.shape[1] and 0 <= nxt[1] < free.shape[0]
                    and free[nxt[1], nxt[0]] and nxt not in dist):
                dist[nxt] = dist[(c, r)] + 1
                queue.append(nxt)
    return dist


def tour_cost(free: np.ndarray, start: tuple[int, int], cargo: Cells) -> int:
    """Fewest steps for one vehicle to stand on every cargo cell once (brute force)."""
    if not cargo:
        return 0
    dist = {cell: bfs(free, cell) for cell in (start, *cargo)}
    return min(sum(dist[a][b] for a, b in itertools.pairwise((start, *order)))
               for order in itertools.permutations(cargo))


def step_cell(free: np.ndarray, cell: tuple[int, int], action: int) -> tuple[int, int]:
    """The env's single-vehicle move: into a free cell, or stay."""
    c, r = cell[0] + int(MOVES[action][0]), cell[1] + int(MOVES[action][1])
    inside = 0 <= c < free.shape[1] and 0 <= r < free.shape[0]
    return (c, r) if inside and free[r, c] else cell


def joint_optimum(free: np.ndarray, vehicles: Cells, cargo: Cells) -> int:
    """Fewest env steps for the fleet to pick every cargo, by BFS over joint states: every
    joint step is a combination of moves with no vertex or swap conflict (the env's bumped
    vehicles stay, which is also such a combination)."""
    start = (vehicles, frozenset(cargo) - set(vehicles))
    seen, frontier, depth = {start}, [start], 0
    while frontier:
        if any(not left for _, left in frontier):
            return depth
        nxt = []
        for cells, left in frontier:
            for actions in itertools.product(range(len(MOVES)), repeat=len(cells)):
                moved = tuple(step_cell(free, cell, a) for cell, a in zip(cells, actions,
                                                                          strict=True))
                if len(set(moved)) < len(moved) or any(
                        moved[i] == cells[j] and moved[j] == cells[i] and i != j
                        for i in range(len(cells)) for j in range(len(cells))):
                    continue
                state = (moved, left - set(moved))
                if state not in seen:
                    seen.add(state)
                    nxt.append(state)
        frontier, depth = nxt, depth + 1
    raise AssertionError("cargo unreachable")


def small_layout(cols: int, rows: int, blocked: Cells, vehicles: Cells, cargo: Cells) -> Layout:
    boxes = tuple(Box(center=(c + 0.5, r + 0.5), size=(1.0, 1.0)) for c, r in blocked)
    return Layout(name="tiny", size=(float(cols), float(rows)), obstacles=boxes,
                  vehicles=tuple((c + 0.5, r + 0.5) for c, r in vehicles),
                  cargo=tuple((c + 0.5, r + 0.5) for c, r in cargo))


def random_state(base: Layout, rng: np.random.Generator, n: int, k: int) -> VisitedState:
    free = np.argwhere(occupancy_grid(base) == FREE)[:, ::-1]  # (col, row)
    cells = free[rng.choice(len(free), size=n + k, replace=False)]
    return VisitedState(base, cells[:n], cells[n:])


def as_cells(array: np.ndarray) -> Cells:
    return tuple((int(c), int(r)) for c, r in array)


def test_single_vehicle_labels_shorten_the_exact_remaining_tour_by_one():
    base = WarehouseVectorEnv(num_envs=1, scenario="dynamic").layout
    free = occupancy_grid(base) == FREE
    oracle, rng = PlannerOracle(budget=5.0), np.random.default_rng(0)
    for _ in range(30):
        state = random_state(base, rng, 1, int(rng.integers(1, 6)))
        label = oracle.label(state)
        assert label.actions is not None and label.status == "optimal"
        vehicle, cargo = as_cells(state.vehicles)[0], as_cells(state.cargo)
        best = tour_cost(free, vehicle, cargo)
        assert label.makespan == best
        after = step_cell(free, vehicle, int(label.actions[0]))
        assert tour_cost(free, after, tuple(c for c in cargo if c != after)) == best - 1


def test_two_vehicle_labels_start_a_fastest_joint_completion():
    blocked = ((2, 1), (2, 2), (1, 3), (4, 3))
    base = small_layout(6, 5, blocked, ((0, 0), (5, 4)), ((0, 4),))
    free = occupancy_grid(base) == FREE
    oracle, rng = PlannerOracle(budget=5.0), np.random.default_rng(1)
    for _ in range(30):
        state = random_state(base, rng, 2, int(rng.integers(1, 4)))
        label = oracle.label(state)
        assert label.actions is not None
        vehicles, cargo = as_cells(state.vehicles), as_cells(state.cargo)
        best = joint_optimum(free, vehicles, cargo)
        assert label.makespan == best  # here the tours' plan is makespan-optimal
        moved = tuple(step_cell(free, v, int(a)) for v, a in zip(vehicles, label.actions,
                                                                 strict=True))
        assert len(set(moved)) == 2 and not (moved[0] == vehicles[1] and moved[1] == vehicles[0])
        left = tuple(c for c in cargo if c not in moved)
        assert (joint_optimum(free, moved, left) if left else 0) == best - 1


@pytest.mark.parametrize("n", [2, 3])
def test_multi_vehicle_labels_are_the_first_step_of_a_cbs_optimal_plan(n):
    base = WarehouseVectorEnv(num_envs=1, scenario="complex-fixed").layout
    grid = GridMap.from_layout(base)
    oracle, rng = PlannerOracle(budget=10.0), np.random.default_rng(n)
    for _ in range(6):
        state = random_state(base, rng, n, 4)
        label = oracle.label(state)
        assert label.actions is not None and label.solver == "tours+cbs"
        tours = plan_cargo_tours(state.layout(), time_limit=10.0, grid=grid).tours
        sequences = [state.cargo[list(t)] if t else state.vehicles[v : v + 1]
                     for v, t in enumerate(tours)]
        before = solve_cbs(Instance(grid, state.vehicles, sequences), time_limit=10.0)
        assert before.status.value == "optimal" and before.sum_of_costs == label.sum_of_costs
        moved = state.vehicles + MOVES[label.actions]
        rest = [seq[1:] if len(seq) > 1 and (seq[0] == cell).all() else seq
                for seq, cell in zip(sequences, moved, strict=True)]
        after = solve_cbs(Instance(grid, moved, rest), time_limit=10.0)
        moving = sum(len(path) > 1 for path in before.paths)
        assert after.status.value == "optimal"
        assert after.sum_of_costs == before.sum_of_costs - moving


def test_visited_state_reads_the_engine_and_labels_every_vehicle():
    envs = WarehouseVectorEnv(num_envs=2, scenario="complex-fixed")
    envs.reset(seed=3)
    envs.step(np.zeros((2, envs.n_vehicles), dtype=np.int64))
    state = visited_state(envs.core, 1)
    assert (state.vehicles == envs.core.positions()[1]).all()
    assert len(state.cargo) == envs.core.cargo_left()[1]
    label = PlannerOracle().label(state)
    assert label.actions is not None and label.actions.shape == (envs.n_vehicles,)


def test_oracle_buffer_is_fifo_and_round_trips():
    buffer = OracleBuffer(5, 2)
    buffer.add(np.arange(8, dtype=np.float32).reshape(4, 2), np.arange(4))
    buffer.add(np.full((3, 2), 9, dtype=np.float32), np.array([7, 8, 9]))
    obs, actions = buffer.contents()
    assert len(buffer) == 5 and sorted(actions.tolist()) == [2, 3, 7, 8, 9]
    again = OracleBuffer(5, 2)
    again.load_state_dict(buffer.state_dict())
    assert again.head == buffer.head and (again.contents()[0] == obs).all()
    with pytest.raises(ValueError, match="does not fit"):
        OracleBuffer(5, 3).load_state_dict(buffer.state_dict())


@pytest.mark.parametrize(
    ("build", "flag"),
    [
        (lambda: TrainConfig(learner=PPOBaselineConfig(oracle=OracleConfig(
            kind="planner", bc_coef=0.0))), "--oracle.bc-coef"),
        (lambda: TrainConfig(motion="continuous", learner=SDRLConfig(
            oracle=OracleConfig(kind="planner"))), "--motion continuous"),
        (lambda: OracleConfig(kind="planner", rate=0.0), "--oracle.rate"),
        (lambda: OracleConfig(kind="planner", budget=0.0), "--oracle.budget"),
        (lambda: OracleConfig(kind="planner", buffer_size=0), "--oracle.buffer-size"),
        (lambda: OracleConfig(kind="planner", bc_coef=-1.0), "--oracle.bc-coef"),
        (lambda: OracleConfig(rate=0.5), "--oracle.rate applies with --oracle planner"),
    ],
)
def test_invalid_oracle_settings_name_the_flag(build, flag):
    with pytest.raises(TrainConfigError, match=flag):
        build()


def test_the_oracle_is_part_of_the_label():
    planner = OracleConfig(kind="planner")
    assert TrainConfig(learner=SDRLConfig(oracle=planner)).label == "sdrl+oracle"
    config = TrainConfig(learner=PPOBaselineConfig(bc_warm_start=True, oracle=planner))
    assert config.label == "ppo+bc+oracle"
    assert variant("sdrl+bc+oracle") == SDRLConfig(bc_warm_start=True, oracle=planner)
    with pytest.raises(TrainConfigError, match="bc takes no \\+oracle"):
        variant("bc+oracle")


TINY = ["--scenario", "simple-fixed", "--num-envs", "4", "--ppo.num-steps", "64",
        "--eval.episodes", "2", "--eval.no-optimality-gap", "--torch-threads", "1",
        "--oracle", "planner", "--oracle.rate", "0.02"]
ORACLE_COLUMNS = ("oracle/labels", "oracle/timeouts", "oracle/fallbacks", "oracle/seconds",
                  "oracle/agreement", "oracle/buffer", "oracle/bc_loss")


def rows(path: Path, drop: tuple[str, ...] = ()) -> list[dict[str, str]]:
    with path.open() as handle:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(handle)]


def test_training_with_the_oracle_logs_its_columns_and_checkpoints_its_labels(experts,
                                                                              tmp_path):
    out = tmp_path / "run"
    code = train_main([*TINY, "--total-steps", "1024", "--experts", str(experts),
                       "--out", str(out)])
    assert code == 0
    assert json.loads((out / "summary.json").read_text())["label"] == "sdrl+oracle"
    losses = rows(out / "losses.csv")
    assert len(losses) == 4 and set(ORACLE_COLUMNS) <= set(losses[0])
    assert all(int(float(r["oracle/labels"])) + int(float(r["oracle/timeouts"])) == 5
               for r in losses)  # 2% of 64 x 4 states
    assert float(losses[-1]["oracle/buffer"]) == 20.0  # one vehicle per labelled state
    state = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)
    buffer = state["learner"]["algorithm"]["oracle"]["buffer"]
    assert buffer["obs"].shape[0] == 20 and buffer["actions"].dtype == torch.int64


def test_ppo_with_the_oracle_needs_no_experts(tmp_path):
    out = tmp_path / "ppo"
    code = train_main([*TINY, "--algo", "ppo", "--total-steps", "512", "--out", str(out)])
    assert code == 0
    losses = rows(out / "losses.csv")
    assert "gail/d_loss" not in losses[0] and float(losses[-1]["oracle/bc_loss"]) > 0


@pytest.mark.slow
def test_killed_oracle_run_resumes_to_the_same_metrics(experts, tmp_path):
    flags = [*TINY, "--total-steps", "15360", "--checkpoint-every", "1024",
             "--experts", str(experts)]
    command = [sys.executable, "-m", "sdrl.train", *flags]
    reference = subprocess.run([*command, "--out", str(tmp_path / "reference")],
                               capture_output=True, text=True, timeout=300)
    assert reference.returncode == 0, reference.stderr[-2000:]
    out = tmp_path / "killed"
    process = subprocess.Popen([*command, "--out", str(out)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    latest = out / "checkpoints" / "latest.pt"
    deadline = time.monotonic() + 120
    while not latest.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert torch.load(latest, weights_only=True)["global_step"] < 15360
    resumed = subprocess.run([sys.executable, "-m", "sdrl.train", "--out", str(out),
                              "--resume"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert rows(out / "metrics.csv", ("wall_time",)) == rows(
        tmp_path / "reference" / "metrics.csv", ("wall_time",))
    drop = ("wall_time", "charts/SPS", "oracle/seconds")
    assert rows(out / "losses.csv", drop) == rows(tmp_path / "reference" / "losses.csv", drop)
