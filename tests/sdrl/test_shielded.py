"""Shielded execution end to end: the controller over every env face, the benchmark's
``--shield``, and training with ``--shield pibt``; the engine counts the collisions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from planners.shield import Progress
from sdrl.benchmark.cli import main as benchmark_main
from sdrl.benchmark.methods import Method, check_shielded
from sdrl.deploy.controller import Controller, ControllerConfig, drive
from sdrl.deploy.policy import Policy
from sdrl.errors import SdrlError
from sdrl.nn.networks import Actor
from sdrl.train import main as train_main
from sdrl.training.checkpoint import load_checkpoint
from warehouse.actions import WAIT
from warehouse.spec import EnvSpec

WORLD = EnvSpec("procedural", options={"n_vehicles": 6, "n_cargo": 8, "min_size": 16,
                                       "max_size": 16})


def biased_policy(env: EnvSpec, action: int) -> Policy:
    """A policy that always prefers ``action`` (zero weights, one large output bias)."""
    envs = env.make_vec(1)
    obs_dim = envs.single_observation_space.shape[-1]
    envs.close()
    actor = Actor(obs_dim, (8,), torch.Generator().manual_seed(0))
    with torch.no_grad():
        for parameter in actor.parameters():
            parameter.zero_()
        actor.net[-1].bias[action] = 5.0
    return Policy(actor=actor, env=env)


def play(controller: Controller, envs, seed: int) -> list[dict]:
    """The first episode of every env of a vector env, with the controller's handovers."""
    obs, _ = envs.reset(seed=seed)
    results: list[dict | None] = [None] * envs.num_envs
    while any(r is None for r in results):
        obs, _, _, _, info = envs.step(controller(obs))
        if "_metrics" in info:
            for i in np.flatnonzero(info["_metrics"]):
                if results[i] is None:
                    results[i] = {**{k: float(v[i]) for k, v in info["metrics"].items()},
                                  "handovers": int(controller.handovers[i])}
    return [r for r in results if r is not None]


def test_a_policy_that_only_waits_completes_every_instance_through_the_fallback() -> None:
    waiting = biased_policy(WORLD, WAIT)
    envs = WORLD.make_vec(4)
    shielded = play(Controller(waiting, envs, "pibt"), envs, seed=3)
    assert all(r["completion_rate"] == 1.0 for r in shielded)
    assert all(r["collisions"] == 0 for r in shielded)
    assert all(r["handovers"] > 0 for r in shielded)
    unshielded = play(Controller(waiting, envs, "none"), envs, seed=3)
    assert all(r["completion_rate"] < 1.0 for r in unshielded)


def test_a_policy_driving_into_walls_never_collides_under_either_shield() -> None:
    north = biased_policy(WORLD, 1)
    envs = WORLD.make_vec(3)
    assert sum(r["collisions"] for r in play(Controller(north, envs, "none"), envs, 5)) > 0
    for shield in ("naive", "pibt"):
        results = play(Controller(north, envs, shield), envs, 5)
        assert sum(r["collisions"] for r in results) == 0, shield


def test_drive_plays_a_gymnasium_and_a_pettingzoo_episode() -> None:
    policy = biased_policy(WORLD, WAIT)
    metrics = drive(policy, WORLD.make(), shield="pibt", seed=1)
    assert metrics["completion_rate"] == 1.0 and metrics["collisions"] == 0
    assert metrics["handovers"] > 0 and 0 < metrics["shield_changed"] <= 1
    from warehouse.parallel import parallel_env

    parallel = parallel_env(scenario="procedural", **WORLD.options)
    again = drive(policy, parallel, shield="pibt", seed=1)
    assert again["completion_rate"] == 1.0 and again["collisions"] == 0
    with pytest.raises(SdrlError, match="vector env"):
        drive(policy, WORLD.make_vec(2))


def test_a_controller_refuses_what_is_not_a_lattice_warehouse() -> None:
    policy = biased_policy(WORLD, WAIT)
    with pytest.raises(SdrlError, match="not a warehouse env"):
        Controller(policy, object())
    with pytest.raises(SdrlError, match="generator"):
        Controller(policy, WORLD.make(), "pibt", ControllerConfig(greedy=False))


@pytest.fixture(scope="module")
def shielded_run(tmp_path_factory) -> Path:
    """A tiny PPO run trained through the shield on small procedural worlds."""
    run = tmp_path_factory.mktemp("shielded") / "run"
    assert train_main(["--scenario", "procedural", "--algo", "ppo", "--n-vehicles", "4",
                       "--n-cargo", "6", "--min-size", "16", "--max-size", "16",
                       "--total-steps", "640", "--num-envs", "2", "--ppo.num-steps", "64",
                       "--checkpoint-every", "256", "--shield", "pibt", "--eval.episodes", "2",
                       "--eval.no-optimality-gap", "--out", str(run)]) == 0
    return run


def test_training_through_the_shield_is_labelled_and_evaluated_with_it(shielded_run) -> None:
    summary = json.loads((shielded_run / "summary.json").read_text())
    assert summary["label"] == "ppo+shield"
    assert summary["collisions_per_episode"] == 0.0
    config = load_checkpoint(shielded_run / "checkpoints" / "latest.pt").config
    assert config.shield == "pibt" and config.eval.shield == "pibt"
    learner = load_checkpoint(shielded_run / "checkpoints" / "latest.pt").learner
    assert learner is not None and set(learner["shield"]) == set(Progress.FIELDS)


def test_the_shielded_runs_episodes_record_no_collision(shielded_run) -> None:
    lines = (shielded_run / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    column = header.index("collisions")
    assert len(lines) > 1
    assert all(float(line.split(",")[column]) == 0 for line in lines[1:])


def test_the_benchmark_scores_a_shielded_checkpoint_with_zero_collisions(
        shielded_run, capsys) -> None:
    checkpoint = shielded_run / "checkpoints" / "latest.pt"
    assert benchmark_main(["--checkpoint", str(checkpoint), "--suite", "small", "--episodes",
                           "2", "--shield", "pibt", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["method"] == "ppo+shield+pibt" and result["shield"] == "pibt"
    assert result["collisions_per_vehicle"]["mean"] == 0.0
    assert result["success_rate"]["mean"] == 1.0
    assert all(row["handovers"] is not None for row in result["instances"])
    assert result["makespan_ratio"]["n"] > 0


def test_the_random_policy_under_the_shield_is_the_fallbacks_own_baseline(capsys) -> None:
    assert benchmark_main(["--policy", "random", "--suite", "small", "--episodes", "2",
                           "--shield", "pibt", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["method"] == "random+pibt"
    assert result["collisions_per_vehicle"]["mean"] == 0.0
    assert all(row["handovers"] > 0 for row in result["instances"])
    assert benchmark_main(["--planner", "pp", "--suite", "small", "--shield", "pibt"]) == 2
    assert "policy" in capsys.readouterr().err


def test_a_collision_in_a_shielded_run_is_reported_as_a_bug() -> None:
    method = Method("x", shield="pibt")
    rows = [{"seed": 7, "collisions_per_vehicle": 0.25}]
    with pytest.raises(SdrlError, match="bug: the pibt shield .*group g.* seed 7"):
        check_shielded(method.shield, "group g", rows)
    check_shielded(Method("y").shield, "group g", rows)  # unshielded: the policy's own
