"""``python -m sdrl.train --rrd FILE`` records the run; without the flag nothing is written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from sdrl.reporting import viz

FLAGS = ["--algo", "ppo", "--scenario", "simple-fixed", "--num-envs", "4",
         "--ppo.num-steps", "64", "--total-steps", "1024", "--eval.episodes", "2",
         "--eval.no-optimality-gap", "--torch-threads", "1", "--seed", "3"]


def train(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sdrl.train", *FLAGS, *args],
                          capture_output=True, text=True, timeout=300)


def test_rrd_flag_records_curves_and_a_replay(tmp_path: Path):
    rrd = tmp_path / "recordings" / "run.rrd"
    result = train("--out", str(tmp_path / "run"), "--rrd", str(rrd))
    assert result.returncode == 0, result.stderr
    assert f"rerun {rrd}" in result.stdout
    rerun = Path(sys.executable).with_name("rerun")
    assert subprocess.run([str(rerun), "rrd", "verify", str(rrd)]).returncode == 0
    contents = viz.rrd_contents(rrd)
    episodes = (tmp_path / "run" / "metrics.csv").read_text().count("\n") - 1
    for metric in viz.CURVE_METRICS:
        assert contents[f"/curves/simple-fixed/ppo/seed3/{metric}"]["Scalars"] == episodes
    assert any(path.startswith("/world/policy/") for path in contents)
    assert any(path.startswith("/world/expert/") for path in contents)
    assert any(path.startswith("/world/map/") for path in contents)


def test_no_recording_without_the_flag(tmp_path: Path):
    result = train("--out", str(tmp_path / "run"))
    assert result.returncode == 0, result.stderr
    assert not list(tmp_path.rglob("*.rrd"))
