"""A replay served by the Rerun web viewer, drawn by headless Chromium (CDP over a pipe).

Chromium's ``--screenshot --virtual-time-budget`` captures the page before the viewer's
WebAssembly has loaded (virtual time does not wait for it), so the test drives Chromium
through the DevTools protocol on ``--remote-debugging-pipe`` and takes screenshots in real
time until the scene is drawn.
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image

from sdrl.common.runfiles import read_metrics
from sdrl.reporting import viz
from sdrl.reporting.webview import grpc_url, serve_web, stop_server, viewer_url
from sdrl.training import registry

DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "replay.png"
WIDTH, HEIGHT = 1600, 900




def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class Chromium:
    """Headless Chromium driven over ``--remote-debugging-pipe`` (fds 3 and 4)."""

    def __init__(self, profile: Path):
        to_browser, self._write = os.pipe()
        self._read, from_browser = os.pipe()

        def wire() -> None:  # in the child: its fd 3 reads commands, fd 4 writes replies
            inbound, outbound = os.dup(to_browser), os.dup(from_browser)
            os.dup2(inbound, 3)
            os.dup2(outbound, 4)

        self.process = subprocess.Popen(
            ["chromium", "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run",
             f"--user-data-dir={profile}", f"--window-size={WIDTH},{HEIGHT}",
             "--remote-debugging-pipe", "about:blank"],
            preexec_fn=wire, close_fds=False, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True)
        os.close(to_browser)
        os.close(from_browser)
        self._buffer, self._id = b"", 0
        targets = self.call("Target.getTargets")["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", targetId=page["targetId"],
                                 flatten=True)["sessionId"]

    def call(self, method: str, session: str | None = None, **params: object) -> dict:
        """Send one DevTools command and wait for its result."""
        self._id += 1
        message: dict[str, object] = {"id": self._id, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        os.write(self._write, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    assert "error" not in reply, reply
                    return reply["result"]
            chunk = os.read(self._read, 1 << 20)
            assert chunk, "chromium closed the DevTools pipe"
            self._buffer += chunk

    def screenshot(self) -> bytes:
        """The page as PNG bytes."""
        return base64.b64decode(self.call("Page.captureScreenshot", self.session,
                                          format="png")["data"])

    def close(self) -> None:
        """End Chromium and every process it started (its renderer and GPU processes would
        otherwise outlive it and keep drawing, starving the tests that follow)."""
        os.killpg(self.process.pid, signal.SIGTERM)
        self.process.wait(timeout=10)
        os.close(self._write)
        os.close(self._read)


def _pixels(png: bytes) -> np.ndarray:
    return (image.imread(io.BytesIO(png), format="png")[..., :3] * 255).astype(int)


def _count(pixels: np.ndarray, colour: tuple[int, int, int], tolerance: int = 30) -> int:
    return int((np.abs(pixels - np.array(colour)).max(axis=-1) <= tolerance).sum())


def _wait_for(browser: Chromium, url: str, drawn: Callable[[np.ndarray], bool],
              timeout: float = 60.0) -> bytes:
    browser.call("Page.navigate", browser.session, url=url)
    deadline = time.monotonic() + timeout
    while True:
        time.sleep(1.0)
        png = browser.screenshot()
        if drawn(_pixels(png)) or time.monotonic() > deadline:
            return png


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Chromium]:
    assert shutil.which("chromium"), "install chromium (apt-get install -y chromium)"
    chromium = Chromium(tmp_path_factory.mktemp("chromium-profile"))
    yield chromium
    chromium.close()


def _wait_for_port(port: int, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as sock:
            if sock.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"nothing listens on 127.0.0.1:{port}")


def _map_drawn(pixels: np.ndarray) -> bool:
    left = pixels[:, : WIDTH // 2]
    expert, policy = left[: HEIGHT // 2], left[HEIGHT // 2:]
    vehicle = tuple(int(c) for c in viz.VEHICLE_COLOURS[0])
    return (_count(expert, vehicle) > 50 and _count(policy, vehicle) > 50
            and _count(expert, viz.TREE_COLOURS["expert"]) > 200)


def _curve_drawn(pixels: np.ndarray) -> bool:
    return _count(pixels[:, WIDTH // 2:], registry.learner("ppo").colour) > 100


def _replay_cli(checkpoint: Path, rrd: Path) -> tuple[subprocess.Popen, str]:
    """``python -m sdrl.replay CHECKPOINT --web`` and the URL it prints."""
    web, grpc = _free_port(), _free_port()
    cli = subprocess.Popen(
        [sys.executable, "-m", "sdrl.replay", str(checkpoint), "--episodes", "1", "--rrd",
         str(rrd), "--web", "--web-port", str(web), "--grpc-port", str(grpc)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert cli.stdout is not None
    for line in cli.stdout:
        if line.startswith("serving at "):
            url = line.split()[2]
            break
    else:
        raise AssertionError(f"sdrl.replay --web exited with {cli.wait()} before serving")
    assert url.startswith(f"http://127.0.0.1:{web}/?url=")
    _wait_for_port(web)
    return cli, url


@pytest.mark.browser
@pytest.mark.slow
def test_replay_and_curves_are_drawn(browser: Chromium, tmp_path: Path, trained_run: Path) -> None:
    run = trained_run
    cli, url = _replay_cli(run / "checkpoints" / "best.pt", tmp_path / "replay.rrd")
    try:
        png = _wait_for(browser, url, _map_drawn)
    finally:
        cli.send_signal(signal.SIGINT)  # Ctrl-C: the CLI stops its server and exits
        assert cli.wait(timeout=20) == 0
    (tmp_path / "replay.png").write_bytes(png)
    assert _map_drawn(_pixels(png)), f"map views not drawn (see {tmp_path / 'replay.png'})"
    if os.environ.get("SDRL_UPDATE_DOCS") == "1":  # regenerate the README's screenshot
        DOCS_SCREENSHOT.write_bytes(png)

    curves = tmp_path / "curves.rrd"
    recording = viz.open_recording(curves, [("simple-fixed", "ppo", 1)], timeline="global_step")
    viz.log_curves(recording, "simple-fixed", "ppo", 1, read_metrics(run))
    viz.close_recording(recording)
    web, grpc = _free_port(), _free_port()
    server = serve_web(curves, web_port=web, grpc_port=grpc)
    try:
        _wait_for_port(web)
        png = _wait_for(browser, viewer_url(web, grpc_url(grpc)), _curve_drawn)
    finally:
        stop_server(server)
    (tmp_path / "curves.png").write_bytes(png)
    assert _curve_drawn(_pixels(png)), f"no curve drawn (see {tmp_path / 'curves.png'})"
