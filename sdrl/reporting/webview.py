"""Serving a recording in the Rerun web viewer on loopback, safely.

``python -m sdrl.replay --web`` serves its ``.rrd`` with the ``rerun`` binary on 127.0.0.1:
the ports are checked first (in range, distinct, free), "serving" is reported only once both
accept connections, and on Linux the server dies with its parent (``PR_SET_PDEATHSIG``), so
no orphan keeps the ports after a kill.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path

from sdrl.errors import SdrlError, TrainConfigError


def viewer_url(web_port: int, rrd_url: str) -> str:
    """The web viewer's address with a recording to open in its ``url=`` parameter."""
    return f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(rrd_url, safe='')}"


def check_ports(web_port: int, grpc_port: int) -> None:
    """Refuse ports the viewer server could not bind: out of range, equal, or taken on
    127.0.0.1 (by binding them here first; e.g. by the server of an earlier killed run).

    Raises:
        TrainConfigError: naming the flag and the fix.
    """
    ports = {"--web-port": web_port, "--grpc-port": grpc_port}
    for flag, port in ports.items():
        if not 1 <= port <= 65535:
            raise TrainConfigError(f"{flag} must be in 1..65535, got {port}")
    if web_port == grpc_port:
        raise TrainConfigError(f"--web-port and --grpc-port must differ, both are {web_port}")
    for flag, port in ports.items():
        with socket.socket() as sock:
            # as the server binds: a closed connection's TIME_WAIT does not hold the port
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind(("127.0.0.1", port))
            except OSError as exc:
                raise TrainConfigError(
                    f"{flag} {port}: 127.0.0.1:{port} is taken ({exc.strerror}); stop what "
                    f"holds it (an earlier viewer server?) or give another {flag}") from None


def _viewer_command() -> list[str]:
    """The Rerun viewer binary of the rerun-sdk wheel itself when there is one: its
    ``rerun`` launcher would stand between this process and the server."""
    spec = importlib.util.find_spec("rerun_cli")
    binary = Path(spec.origin).with_name("rerun") if spec and spec.origin else None
    if binary is not None and binary.is_file():
        return [str(binary)]
    launcher = Path(sys.executable).with_name("rerun")
    return [str(launcher) if launcher.exists() else "rerun"]


def _die_with_parent() -> Callable[[], None] | None:
    """A ``preexec_fn`` by which the kernel sends the child SIGTERM when this process dies,
    even by SIGKILL (Linux ``prctl(PR_SET_PDEATHSIG)``); None on other systems."""
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up here, only called in the child
    parent, sigterm = os.getpid(), int(signal.SIGTERM)

    def preexec() -> None:
        prctl(1, sigterm, 0, 0, 0)  # 1 is PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the parent died before the prctl
            os.kill(os.getpid(), sigterm)

    return preexec


def serve_web(rrd_path: Path, web_port: int = 9090, grpc_port: int = 9876) -> subprocess.Popen:
    """Serve ``rrd_path`` in the Rerun web viewer on 127.0.0.1 (a child process that dies
    with this one, on Linux).

    The child leads its own process group, so :func:`stop_server` ends it and anything it
    started.
    """
    return subprocess.Popen(
        [*_viewer_command(), "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
         "--web-viewer-port", str(web_port), str(rrd_path)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
        preexec_fn=_die_with_parent())


def wait_until_serving(server: subprocess.Popen, ports: tuple[int, ...],
                       timeout: float = 30.0) -> None:
    """Return once ``server`` accepts connections on every port of 127.0.0.1.

    Raises:
        SdrlError: the server exited first, or was not serving within ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    waiting = list(ports)
    while waiting:
        if server.poll() is not None:
            raise SdrlError(f"the Rerun viewer server exited with code {server.returncode} "
                            f"before serving on 127.0.0.1:{waiting[0]}; run 'rerun "
                            "--serve-web' by hand to see why")
        if time.monotonic() > deadline:
            raise SdrlError(f"the Rerun viewer server is not serving on 127.0.0.1:{waiting[0]} "
                            f"after {timeout:.0f} s")
        with socket.socket() as sock:
            if sock.connect_ex(("127.0.0.1", waiting[0])) == 0:
                waiting.pop(0)
                continue
        time.sleep(0.1)


def stop_server(server: subprocess.Popen) -> None:
    """End a :func:`serve_web` server and its children."""
    if server.poll() is None:
        os.killpg(server.pid, signal.SIGTERM)
    server.wait(timeout=10)


def grpc_url(grpc_port: int) -> str:
    """The proxy address the web viewer reads the served recording from."""
    return f"rerun+http://127.0.0.1:{grpc_port}/proxy"


