"""Run labels say what ran: sdrl is Algorithm 1, +bc marks the warm start, everywhere."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from sdrl.compare import main as compare_main
from sdrl.errors import TrainConfigError
from sdrl.learners.onpolicy import PPOBaselineConfig, SDRLConfig
from sdrl.learners.ppo import PPOConfig
from sdrl.learners.variants import check_labels, variant, with_variant
from sdrl.reporting.figures import plot_metric
from sdrl.training.config import TrainConfig, from_dict, to_dict


def test_sdrl_is_algorithm_1_without_a_warm_start() -> None:
    assert TrainConfig().options == SDRLConfig() and not SDRLConfig().bc_warm_start
    assert TrainConfig().label == "sdrl"
    assert TrainConfig(learner=SDRLConfig(bc_warm_start=True)).label == "sdrl+bc"
    assert TrainConfig(learner=PPOBaselineConfig(bc_warm_start=True)).label == "ppo+bc"
    assert TrainConfig(algo="gail").label == "gail"
    assert TrainConfig(learner=SDRLConfig(eta_final=0.0)).label == "sdrl+anneal"
    assert TrainConfig(learner=SDRLConfig(eta_final=0.2, bc_warm_start=True)
                       ).label == "sdrl+bc+anneal"


def test_labels_round_trip_to_configs() -> None:
    for label in ("sdrl", "sdrl+bc", "sdrl+oracle", "sdrl+anneal", "sdrl+bc+anneal", "ppo",
                  "ppo+bc", "ppo+oracle", "gail+bc", "bc", "sac"):
        config = with_variant(TrainConfig(), label)
        assert config.label == label and config.algo == label.split("+")[0]
    assert variant("sdrl+anneal").eta_final == 0.0


def test_a_variant_keeps_the_options_it_is_given() -> None:
    base = TrainConfig(learner=SDRLConfig(eta=0.3, ppo=PPOConfig(num_steps=64)))
    config = with_variant(base, "sdrl+bc")
    assert config.options == SDRLConfig(eta=0.3, ppo=PPOConfig(num_steps=64),
                                        bc_warm_start=True)
    assert with_variant(base, "ppo").options == PPOBaselineConfig()


@pytest.mark.parametrize(("label", "message"), [
    ("dqn", "algorithm must be one of"), ("bc+bc", "bc takes no \\+bc"),
    ("sdrl+warm", "unknown addition 'warm'"), ("", "algorithm must be one of"),
    ("ppo+anneal", "ppo takes no \\+anneal \\(only sdrl\\)"),
    ("sdrl+anneal+bc", "write it 'sdrl\\+bc\\+anneal'"),
])
def test_bad_labels_say_what_is_wrong(label: str, message: str) -> None:
    with pytest.raises(TrainConfigError, match=message):
        variant(label)
    with pytest.raises(TrainConfigError, match="--algos"):
        check_labels((label,), "--algos")


def test_runs_saved_before_the_flag_keep_their_meaning() -> None:
    flat = {key: value for key, value in to_dict(TrainConfig()).items() if key != "learner"}
    old = {**flat, "algo": "sdrl", "bc_warm_start": None}  # the old default: on for sdrl
    assert from_dict(TrainConfig, old).label == "sdrl+bc"
    old_ppo = {**flat, "algo": "ppo", "bc_warm_start": None, "eta": None}
    assert from_dict(TrainConfig, old_ppo).label == "ppo"


def test_figure_legends_show_the_labels() -> None:
    rows = [{"global_step": float(i * 100), "return": 1.0, "steps": 10.0,
             "completion_rate": 0.5, "collisions": 0.0} for i in range(20)]
    fig, ax = plt.subplots()
    plot_metric(ax, {"sdrl+bc": [rows, rows], "ppo": [rows]}, "completion_rate",
                np.linspace(0, 2000, 11))
    assert ax.get_legend_handles_labels()[1] == ["sdrl+bc (2 seeds)", "ppo (1 seeds)"]
    plt.close(fig)


@pytest.mark.slow
def test_compare_labels_follow_the_flags(tmp_path: Path) -> None:
    """``--algos ppo+bc`` and a plain ``ppo`` whose --train-args add the warm start are both
    shown as ppo+bc: the label comes from what the run did."""
    tiny = "--num-envs 2 --eval.episodes 1 --eval.no-optimality-gap --expert-episodes 4"
    common = ["--scenario", "simple-fixed", "--seeds", "1", "--total-steps", "512",
              "--workers", "2", "--window", "2"]
    assert compare_main([*common, "--algos", "ppo+bc", "sdrl", "--train-args", tiny,
                         "--out", str(tmp_path / "a")]) == 0
    rows = [line.split("|")[1].strip() for line in
            (tmp_path / "a" / "summary.md").read_text().splitlines()
            if line.startswith("| ") and "---" not in line][1:]
    assert rows == ["ppo+bc", "sdrl"]
    summary = json.loads((tmp_path / "a" / "runs" / "ppo+bc-seed1" / "summary.json").read_text())
    assert summary["label"] == "ppo+bc" and summary["algo"] == "ppo"

    assert compare_main([*common, "--algos", "ppo", "--train-args", f"{tiny} --bc-warm-start",
                         "--out", str(tmp_path / "b")]) == 0
    assert "| ppo+bc |" in (tmp_path / "b" / "summary.md").read_text()


def test_default_run_directory_is_named_by_label(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "sdrl.train", "--algo", "ppo", "--bc-warm-start",
         "--scenario", "simple-fixed", "--total-steps", "64", "--num-envs", "1",
         "--eval.episodes", "1", "--eval.no-optimality-gap", "--expert-episodes", "2",
         "--ppo.num-steps", "64"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    (run,) = (tmp_path / "runs").iterdir()
    assert run.name.startswith("ppo+bc-simple-fixed-seed1-")
    assert json.loads((run / "summary.json").read_text())["label"] == "ppo+bc"
