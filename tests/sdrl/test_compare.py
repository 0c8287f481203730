"""python -m sdrl.compare: the grid of runs, reuse of finished runs, summary, figures, .rrd."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image

from sdrl.compare import main, mean_std
from sdrl.reporting import viz
from sdrl.reporting.figures import steps_to_completion
from sdrl.training import registry

ARGS = ["--scenario", "simple-fixed", "--algos", "ppo", "sac", "--seeds", "1",
        "--total-steps", "2000", "--workers", "2", "--window", "5",
        "--train-args", "--num-envs 4 --eval.episodes 2 --eval.no-optimality-gap"]




@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory, trained_run: Path) -> Path:
    """A comparison whose ppo run was finished beforehand; only sac is trained."""
    out = tmp_path_factory.mktemp("compare")
    shutil.copytree(trained_run, out / "runs" / "ppo-seed1")
    assert main([*ARGS, "--out", str(out)]) == 0
    return out


def _colour_pixels(png: Path, colour: tuple[int, int, int]) -> int:
    pixels = (image.imread(png)[..., :3] * 255).astype(int)
    return int((np.abs(pixels - np.array(colour)).max(axis=-1) <= 12).sum())


def test_finished_runs_are_reused(compared: Path) -> None:
    assert not (compared / "logs" / "ppo-seed1.log").exists()  # the copied run was not retrained
    assert (compared / "runs" / "sac-seed1" / "summary.json").is_file()
    stamps = {p: p.stat().st_mtime_ns for p in (compared / "runs").glob("*/summary.json")}
    began = time.perf_counter()
    assert main([*ARGS, "--out", str(compared)]) == 0
    assert time.perf_counter() - began < 10
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps


def test_summary_has_a_row_per_algorithm(compared: Path) -> None:
    lines = (compared / "summary.md").read_text().splitlines()
    rows = [line for line in lines if line.startswith("| ppo") or line.startswith("| sac")]
    assert len(rows) == 2
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert len(cells) == 8 and cells[6] == "not reached"
        float(cells[1])  # one seed: the mean alone, no spread to show
    assert "sample std" in (compared / "summary.md").read_text()


def test_summary_cells_use_the_sample_deviation_and_count_missing_seeds() -> None:
    assert mean_std([1.0, 3.0]) == "2.00 ± 1.41"
    assert mean_std([1.0, 3.0], of=3) == "2.00 ± 1.41 (2/3 seeds)"
    assert mean_std([], of=3) == "n/a"


def test_figures_have_one_line_per_algorithm(compared: Path) -> None:
    for metric in (*viz.CURVE_METRICS, "all"):
        png = compared / "figures" / f"{metric}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        for algo in ("ppo", "sac"):
            assert _colour_pixels(png, registry.learner(algo).colour) > 10, (metric, algo)
        assert _colour_pixels(png, registry.learner("gail").colour) == 0


def test_recording_holds_every_curve(compared: Path) -> None:
    contents = viz.rrd_contents(compared / "compare.rrd")
    for algo in ("ppo", "sac"):
        rows = len((compared / "runs" / f"{algo}-seed1" / "metrics.csv").read_text()
                   .splitlines()) - 1
        for metric in viz.CURVE_METRICS:
            assert contents[f"/curves/simple-fixed/{algo}/seed1/{metric}"]["Scalars"] == rows


def test_steps_to_completion_uses_a_rolling_mean() -> None:
    rows = [{"global_step": 100.0 * i, "completion_rate": float(i >= 3)} for i in range(10)]
    assert steps_to_completion(rows, window=2) == 400
    assert steps_to_completion(rows, window=4) == 600
    assert steps_to_completion(rows[:3], window=4) is None


def test_bad_flags_exit_2(tmp_path: Path) -> None:
    assert main(["--seeds", "0", "--out", str(tmp_path)]) == 2
    assert main(["--algos", "dqn", "--out", str(tmp_path)]) == 2


def test_runs_trained_side_by_side_update_on_one_thread_each(tmp_path: Path) -> None:
    from sdrl.compare import CompareConfig, run_config

    def threads(workers: int, train_args: str = "") -> int | None:
        config = CompareConfig(scenario="simple-fixed", algos=("ppo",), seeds=1,
                               workers=workers, train_args=train_args, out=tmp_path)
        return run_config(config, "ppo", 1).update_threads

    assert threads(1) is None  # alone: every core
    assert threads(2) == 1
    assert threads(2, "--update-threads 2") == 2  # the user's choice wins
