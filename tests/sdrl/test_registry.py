"""A learner is one class, one config and one registry entry: a toy learner registered
from inside this test trains through the loop, the CLI, the checkpoint, the held-out
benchmark and the labels without any other file knowing its name."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
import torch

from sdrl.benchmark.cli import main as benchmark_main
from sdrl.learners.variants import variant
from sdrl.nn.networks import Actor
from sdrl.reporting.viz import algo_colour
from sdrl.train import main as train_main
from sdrl.training import registry
from sdrl.training.checkpoint import load_checkpoint
from sdrl.training.config import LearnerConfig, TrainConfig, check_positive, from_dict, to_dict
from sdrl.training.session import Session
from warehouse.actions import NUM_ACTIONS


@dataclass(frozen=True)
class ToyConfig(LearnerConfig):
    """A learner that pushes its policy towards one fixed action."""

    algo: ClassVar[str] = "toy"

    favourite: int = 2
    """The action the toy learns to prefer."""
    steps_per_iteration: int = 16
    """Vector-env steps per iteration."""

    def __post_init__(self) -> None:
        check_positive(self, "steps_per_iteration")


class ToyLearner:
    """Cross-entropy towards ``favourite`` after each block of sampled env steps."""

    def __init__(self, config: TrainConfig, envs: Any, experts: Any,
                 generator: torch.Generator, device: torch.device):
        self.options: ToyConfig = config.options  # type: ignore[assignment]
        self._actor = Actor(envs.single_observation_space.shape[-1], (16,), generator)
        self.optimizer = torch.optim.Adam(self._actor.parameters(), lr=0.05)
        self.log_keys = ("losses/toy_loss",)
        self.num_iterations = -(-config.steps // (self.options.steps_per_iteration
                                                 * config.num_envs))

    @property
    def actor(self) -> Actor:
        return self._actor

    def start(self, session: Session) -> None:
        """Nothing to prepare."""

    def iterate(self, session: Session, iteration: int) -> dict[str, float]:
        for _ in range(self.options.steps_per_iteration):
            logits = self.actor(torch.as_tensor(session.obs))
            session.step(logits.argmax(-1).numpy())
        logits = self.actor(torch.as_tensor(session.obs.reshape(-1, session.obs.shape[-1])))
        target = torch.full((len(logits),), self.options.favourite)
        loss = torch.nn.functional.cross_entropy(logits, target)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return {"losses/toy_loss": float(loss.detach())}

    def state_dict(self) -> dict[str, Any]:
        return {"actor": self.actor.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.optimizer.load_state_dict(state["optimizer"])


@pytest.fixture
def toy():
    entry = registry.LearnerEntry("toy", ToyLearner, ToyConfig, (1, 2, 3), "a test's toy")
    with registry.registered(entry):
        yield entry
    assert "toy" not in registry.learner_names()


def test_a_registered_learner_trains_through_the_cli(toy, tmp_path: Path) -> None:
    out = tmp_path / "run"
    code = train_main(["--algo", "toy", "--favourite", "3", "--scenario", "simple-fixed",
                       "--total-steps", "256", "--num-envs", "2", "--eval.episodes", "2",
                       "--eval.no-optimality-gap", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["label"] == "toy" and summary["algo"] == "toy"
    assert "losses/toy_loss" in (out / "losses.csv").read_text().splitlines()[0]
    checkpoint = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert checkpoint.config.options == ToyConfig(favourite=3)
    obs = np.zeros((5, checkpoint.actor().obs_dim), dtype=np.float32)
    probs = torch.softmax(checkpoint.actor()(torch.as_tensor(obs)), -1)
    assert probs.argmax(-1).tolist() == [3] * 5  # it learned its favourite action
    assert probs[0, 3] > 1.5 / NUM_ACTIONS
    scored = tmp_path / "scored"  # the held-out benchmark takes its checkpoint too
    assert benchmark_main(["--checkpoint", str(out / "checkpoints" / "best.pt"), "--suite",
                           "small", "--out", str(scored)]) == 0
    result = json.loads((scored / "results" / "toy.json").read_text())
    assert result["method"] == "toy" and len(result["instances"]) == 8
    assert "| toy |" in (scored / "table.md").read_text()


def test_a_registered_learner_has_a_label_colour_order_and_saved_form(toy) -> None:
    config = TrainConfig(algo="toy")
    assert config.label == "toy" and variant("toy") == ToyConfig()
    assert from_dict(TrainConfig, json.loads(json.dumps(to_dict(config)))) == config
    assert algo_colour("toy") == (1, 2, 3)
    assert registry.learner_names()[-1] == "toy"
    assert sorted(["toy", "ppo+bc", "sdrl", "ppo"], key=registry.label_rank) == [
        "sdrl", "ppo", "ppo+bc", "toy"]
    with pytest.raises(Exception, match="toy takes no \\+bc"):
        variant("toy+bc")


def test_the_registry_refuses_a_taken_or_bad_name(toy) -> None:
    with pytest.raises(Exception, match="already registered"):
        registry.register(toy)
    bad = registry.LearnerEntry("a+b", ToyLearner, ToyConfig, (0, 0, 0), "")
    with pytest.raises(Exception, match="without '\\+'"):
        registry.register(bad)
    with pytest.raises(Exception, match="unknown learner 'nope'; choose one of sdrl, ppo"):
        registry.learner("nope")
