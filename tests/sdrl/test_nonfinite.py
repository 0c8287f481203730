"""A diverging run stops (issue 24, item 13c): a huge learning rate (1e30, within the
bound; 1e300 is refused by the config, tests/sdrl/test_bounds.py) turns the weights to inf
or NaN in its first update, and the trainer exits 2 with one line naming the env step, the
loss and the flags to lower, before any checkpoint of the diverged weights is saved."""

from __future__ import annotations

import pytest

from sdrl.train import main as train_main


def error_line(capsys: pytest.CaptureFixture[str], code: int) -> str:
    """The one error line on stderr (after the progress bar) of an exit with status 2."""
    err = capsys.readouterr().err
    assert code == 2, err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1 and err.rstrip().endswith(errors[0]), err
    return errors[0]


TINY = ["--scenario", "simple-fixed", "--num-envs", "4", "--total-steps", "512",
        "--checkpoint-every", "256", "--eval.episodes", "1", "--torch-threads", "1"]


@pytest.mark.parametrize(("args", "flags"), [
    (["--algo", "ppo", "--ppo.num-steps", "64", "--ppo.learning-rate", "1e30"],
     "--ppo.learning-rate"),
    (["--algo", "sac", "--sac.learning-starts", "0", "--sac.batch-size", "32",
      "--sac.policy-lr", "1e30", "--sac.q-lr", "1e30"], "--sac.policy-lr, --sac.q-lr"),
])
def test_a_diverging_update_stops_the_run_and_saves_nothing(args, flags, tmp_path, capsys):
    out = tmp_path / "run"
    code = train_main([*TINY, *args, "--out", str(out)])
    err = error_line(capsys, code)
    assert "training diverged at env step" in err and "lower the learning rate" in err
    assert flags in err
    assert not (out / "checkpoints" / "best.pt").exists()
    assert not (out / "checkpoints" / "latest.pt").exists()
    assert not (out / "summary.json").exists()


def test_sdrl_stops_when_its_discriminator_diverges(experts, tmp_path, capsys):
    out = tmp_path / "run"
    code = train_main([*TINY, "--algo", "sdrl", "--ppo.num-steps", "64", "--experts",
                       str(experts), "--gail.learning-rate", "1e30", "--out", str(out)])
    err = error_line(capsys, code)
    assert "training diverged at env step 256 (gail/d_loss = nan)" in err
    assert "--gail.learning-rate" in err
    assert not (out / "checkpoints" / "best.pt").exists()
