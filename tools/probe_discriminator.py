"""What a run's discriminator rewards: the expert's action, or the expert's states?

Loads the discriminator of a checkpoint (``latest.pt`` of an sdrl or gail run) and scores
all five actions at every state of the run's expert dataset, then prints how often D ranks
the expert's action first, and the spread of the (raw, uncentred) ``w_in`` over states
(the state-occupancy term of the optimal discriminator) against its spread over the actions
at one state (the action term). Run: ``python tools/probe_discriminator.py CKPT``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated

import torch
import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sdrl.common.commands import run_cli  # noqa: E402
from sdrl.common.envs import obs_dim_of  # noqa: E402
from sdrl.errors import CheckpointError  # noqa: E402
from sdrl.learners.gail import GAIL  # noqa: E402
from sdrl.train import load_experts  # noqa: E402
from sdrl.training.checkpoint import load_checkpoint  # noqa: E402


@dataclass(frozen=True)
class ProbeArgs:
    """Probe the discriminator of a training checkpoint on the run's expert states."""

    checkpoint: Annotated[Path, tyro.conf.Positional]
    """A ``latest.pt`` of an sdrl or gail run (``best.pt`` holds no discriminator)."""


def probe(args: ProbeArgs) -> int:
    saved = load_checkpoint(args.checkpoint)
    state = (saved.learner or {}).get("algorithm", {}).get("gail")
    if state is None:
        raise CheckpointError(f"{args.checkpoint} holds no discriminator (use latest.pt of "
                              "an sdrl or gail run)")
    config = saved.config
    envs = config.env.make_vec(1)
    experts, _ = load_experts(config, obs_dim_of(envs))
    assert experts is not None
    discriminator = getattr(config.options, "discriminator", None)
    if discriminator is None:
        raise CheckpointError(f"{args.checkpoint} is a {config.algo} run, which has no "
                              "discriminator")
    raw = replace(discriminator, centre_actions=False, normalize_reward=False)
    gail = GAIL(obs_dim_of(envs), raw, experts, torch.Generator().manual_seed(0),
                torch.device("cpu"))
    gail.load_state_dict(state)
    obs, actions = experts.observations, experts.actions
    scores = gail.action_rewards(obs)
    print(f"expert states: {len(obs)}")
    print(f"D ranks the expert's action first: {(scores.argmax(1) == actions).mean():.3f}")
    print(f"w_in spread over states (mean over actions): {scores.mean(1).std():.3f}")
    print(f"w_in spread over actions (mean over states): {scores.std(1).mean():.3f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_cli(ProbeArgs, sys.argv[1:] if argv is None else argv,
                   "probe_discriminator.py", probe)


if __name__ == "__main__":
    raise SystemExit(main())
