"""Output paths, full disks and Ctrl-C at start-up are one stderr line, never a traceback
(issue 24, item 12). A full disk is a real one: a 64 kB tmpfs mounted in a user namespace of
its own (no root needed); where the system allows none, those tests skip and ``/dev/full``
still checks the translation."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from sdrl.benchmark.cli import main as benchmark_main
from sdrl.common.commands import check_output_dir, check_output_file
from sdrl.common.runfiles import disk_errors
from sdrl.errors import SdrlError, TrainConfigError
from sdrl.evaluate import main as evaluate_main
from sdrl.export import main as export_main
from sdrl.nn.networks import Actor
from sdrl.train import main as train_main
from sdrl.training.checkpoint import Checkpoint, RunProgress, save_checkpoint
from sdrl.training.config import TrainConfig

UNWRITABLE = ["{file}/below-a-file", "/proc/sdrl-test/out", "/sys/sdrl-test/out"]
"""Places no one can write, root included: under a regular file, under /proc, under /sys."""


def one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


@pytest.fixture
def places(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "file").write_text("a file\n")
    return {"file": str(tmp_path / "file"), "tmp": str(tmp_path)}


@pytest.fixture(scope="module")
def best(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An untrained simple-fixed PPO policy's best.pt (what export and evaluate read)."""
    config = TrainConfig(algo="ppo")
    obs_dim = config.env.make_vec(1).single_observation_space.shape[-1]
    actor = Actor(obs_dim, (16,), torch.Generator().manual_seed(0))
    path = tmp_path_factory.mktemp("run") / "best.pt"
    save_checkpoint(Checkpoint(config=config, global_step=0, policy=actor.payload(),
                               progress=RunProgress()), path)
    return path


@pytest.mark.parametrize("place", UNWRITABLE)
def test_folders_and_files_no_one_can_create_are_refused(place, places):
    path = Path(place.format(**places))
    with pytest.raises(TrainConfigError, match="--out"):
        check_output_dir(path, "--out")
    with pytest.raises(TrainConfigError, match="--rrd"):
        check_output_file(path / "x.rrd", "--rrd")


def test_a_device_is_not_taken_for_an_output_file():
    # the atomic write would rename its file over the device
    with pytest.raises(TrainConfigError, match="not a regular file"):
        check_output_file(Path("/dev/null"), "--summary")


@pytest.mark.parametrize("place", UNWRITABLE)
def test_train_refuses_an_unwritable_out_before_any_work(place, places, capsys):
    started = time.monotonic()
    out = place.format(**places)
    assert train_main(["--algo", "ppo", "--scenario", "simple-fixed", "--out", out]) == 2
    assert f"--out {out}" in one_line(capsys)
    assert time.monotonic() - started < 5


def test_train_refuses_a_file_as_its_tensorboard_folder(places, capsys):
    args = ["--algo", "ppo", "--scenario", "simple-fixed", "--out", f"{places['tmp']}/run",
            "--tensorboard", places["file"]]
    assert train_main(args) == 2
    assert f"--tensorboard {places['file']} is a file" in one_line(capsys)
    assert not Path(places["tmp"], "run").exists()


@pytest.mark.parametrize("place", UNWRITABLE)
def test_benchmark_refuses_an_unwritable_out_before_any_work(place, places, capsys):
    out = place.format(**places)
    args = ["--policy", "random", "--suite", "small", "--episodes", "1", "--out", out]
    assert benchmark_main(args) == 2
    assert f"--out {out}" in one_line(capsys)


def test_export_refuses_a_folder_as_its_onnx_file(best, tmp_path, capsys):
    assert export_main([str(best), "--onnx", str(tmp_path)]) == 2
    assert f"--onnx {tmp_path} is a directory" in one_line(capsys)


def test_evaluate_refuses_a_summary_under_proc(best, capsys):
    assert evaluate_main([str(best), "--summary", "/proc/sdrl-test/summary.json"]) == 2
    assert "--summary /proc/sdrl-test/summary.json is not writable" in one_line(capsys)


def test_a_full_device_is_one_error_naming_the_file():
    target = Path("/dev/full")
    with pytest.raises(SdrlError, match=r"^cannot write /dev/full: disk full"), \
            disk_errors(target), target.open("wb") as handle:
        torch.save({"weights": torch.zeros(4096)}, handle)


def _namespaces_work() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "true"],
                           capture_output=True)
    return probe.returncode == 0


needs_namespaces = pytest.mark.skipif(not _namespaces_work(),
                                      reason="no user namespaces to mount a small tmpfs in")
FILL = ("import sys\nfrom pathlib import Path\nFULL = Path(sys.argv[1])\n"
        "try:\n    (FULL / 'filler').write_bytes(bytes(1 << 20))\nexcept OSError:\n    pass\n")
"""Python that fills the tmpfs (its path is argv[1]) before the code under test runs."""


def on_full_disk(full: Path, code: str, *args: str) -> subprocess.CompletedProcess[str]:
    """Run ``FILL + code`` with ``full`` a 64 kB tmpfs of its own, then full."""
    script = 'mount -t tmpfs -o size=64k tmpfs "$1" && exec "$0" -c "$2" "$1" "${@:3}"'
    full.mkdir(exist_ok=True)
    return subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "bash", "-c",
                           script, sys.executable, str(full), FILL + code, *args],
                          capture_output=True, text=True, timeout=300)


@needs_namespaces
def test_a_checkpoint_on_a_full_disk_is_one_error_and_leaves_nothing(best, tmp_path):
    code = ("from sdrl.errors import SdrlError\n"
            "from sdrl.training.checkpoint import load_checkpoint, save_checkpoint\n"
            "try:\n    save_checkpoint(load_checkpoint(Path(sys.argv[2])), FULL / 'best.pt')\n"
            "except SdrlError as exc:\n    print(exc)\n"
            "print(sorted(p.name for p in FULL.iterdir()))\n")
    done = on_full_disk(tmp_path / "full", code, str(best))
    assert done.returncode == 0, done.stderr
    error, listing = done.stdout.splitlines()
    assert error.startswith(f"cannot write {tmp_path / 'full' / 'best.pt'}: disk full")
    assert listing == "['filler']"


@needs_namespaces
def test_an_onnx_export_to_a_full_disk_is_one_line_and_exit_2(best, tmp_path):
    code = ("from sdrl.export import main\n"
            "code = main([sys.argv[2], '--onnx', str(FULL / 'policy.onnx')])\n"
            "print(sorted(p.name for p in FULL.iterdir()))\nraise SystemExit(code)\n")
    done = on_full_disk(tmp_path / "full", code, str(best))
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith("python -m sdrl.export: error: cannot write ")
    assert "disk full" in done.stderr
    assert done.stdout.strip() == "['filler']"


@needs_namespaces
def test_an_evaluation_summary_on_a_full_disk_is_one_line_and_exit_2(best, tmp_path):
    code = ("from sdrl.evaluate import main\n"
            "raise SystemExit(main([sys.argv[2], '--summary', str(FULL / 's.json'),\n"
            "                       '--eval.episodes', '1', '--eval.no-optimality-gap']))\n")
    done = on_full_disk(tmp_path / "full", code, str(best))
    assert done.returncode == 2, done.stderr
    assert done.stderr == (f"python -m sdrl.evaluate: error: cannot write "
                           f"{tmp_path / 'full' / 's.json'}: disk full or unwritable (No space "
                           "left on device); free some space or give another path\n")


@needs_namespaces
def test_a_figure_on_a_full_disk_is_one_error(tmp_path):
    code = ("from sdrl.errors import SdrlError\n"
            "from sdrl.reporting.figures import plt, save_figure\n"
            "try:\n    save_figure(plt.figure(), FULL / 'plot.png')\n"
            "except SdrlError as exc:\n    print(exc)\n")
    done = on_full_disk(tmp_path / "full", code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"cannot write {tmp_path / 'full' / 'plot.png'}: disk full")


def _heed_ctrl_c() -> None:
    """In the child: SIGINT as a terminal gives it, even when pytest was started in the
    background (where the shell ignores SIGINT, and children inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize(("command", "args"), [
    ("sdrl.train", ["--algo", "ppo", "--scenario", "simple-fixed"]),
    ("sdrl.benchmark", ["--policy", "random", "--suite", "small"]),
])
@pytest.mark.parametrize("delay", [0.5, 1.5])
def test_ctrl_c_during_start_up_is_one_line_and_exit_130(command, args, delay, tmp_path):
    process = subprocess.Popen([sys.executable, "-m", command, *args, "--out",
                                str(tmp_path / "out")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=_heed_ctrl_c)
    time.sleep(delay)  # within the imports (the sdrl package, torch: a second or more)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert (process.returncode, err) == (130, f"python -m {command}: interrupted\n")


def test_ctrl_c_during_start_up_of_a_console_script_names_the_script(tmp_path):
    script = Path(sys.executable).with_name("sdrl-train")
    process = subprocess.Popen([str(script), "--algo", "ppo", "--scenario", "simple-fixed",
                                "--out", str(tmp_path / "out")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=_heed_ctrl_c)
    time.sleep(0.5)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert (process.returncode, err) == (130, "sdrl-train: interrupted\n")


def test_a_fifo_as_the_config_file_is_refused_at_once(tmp_path):
    fifo = tmp_path / "config.json"
    os.mkfifo(fifo)
    done = subprocess.run([sys.executable, "-m", "sdrl.train", "--config", str(fifo)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"python -m sdrl.train: error: {fifo}: not a regular file (a FIFO); give the config "
        "as a file"]
