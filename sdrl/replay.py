"""``python -m sdrl.replay``: a checkpoint's policy beside the planners' expert, into a Rerun
recording (:mod:`sdrl.reporting.recording`), optionally served in the web viewer::

    python -m sdrl.replay runs/x/checkpoints/best.pt --episodes 3 --rrd replay.rrd
    python -m sdrl.replay runs/x/checkpoints/best.pt --rrd replay.rrd --web   # loopback only
"""

from __future__ import annotations

import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from sdrl.common.commands import check_output_file, run_cli
from sdrl.errors import SdrlError
from sdrl.reporting.recording import record_replay
from sdrl.reporting.webview import (
    check_ports,
    grpc_url,
    serve_web,
    stop_server,
    viewer_url,
    wait_until_serving,
)
from sdrl.training.rundir import locked_if_run


@dataclass(frozen=True)
class ReplayArgs:
    """Replay a checkpoint beside the planners' expert into a Rerun recording."""

    checkpoint: Annotated[Path, tyro.conf.Positional]
    """RUN/checkpoints/best.pt or latest.pt."""
    episodes: int = 3
    """Episodes to play."""
    rrd: Path = Path("replay.rrd")
    """The recording to write."""
    seed: int | None = None
    """First env seed (default: the run's evaluation seed)."""
    web: bool = False
    """Serve the recording in the web viewer on 127.0.0.1 until Ctrl-C (the server ends with
    this command, even when it is killed)."""
    web_port: int = 9090
    """Web viewer port (1..65535, free on 127.0.0.1)."""
    grpc_port: int = 9876
    """Recording server port (1..65535, free on 127.0.0.1, not the web port)."""


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Replay a checkpoint into an .rrd (and optionally serve it); 2 on bad input."""
    argv = sys.argv[1:] if argv is None else argv
    return run_cli(ReplayArgs, argv, "python -m sdrl.replay", replay)


def replay(args: ReplayArgs) -> int:
    """The command: record, report the episodes, serve when ``--web``."""
    check_output_file(args.rrd, "--rrd")
    if args.web:  # before the recording, which takes a while
        check_ports(args.web_port, args.grpc_port)
    with locked_if_run(args.rrd):  # into a run's folder: never beside its trainer
        pairs = record_replay(args.checkpoint, args.rrd, args.episodes, args.seed)
    for k, (expert, policy) in enumerate(pairs):
        planned = "no plan" if expert is None else f"{expert.steps} steps"
        print(f"episode {k}: policy {policy.steps} steps, completion "
              f"{policy.metrics.get('completion_rate', 0.0):.2f}; expert {planned}")
    print(f"wrote {args.rrd}; open it with: rerun {args.rrd}")
    if not args.web:
        return 0
    # Ctrl-C (even when started where SIGINT is ignored) and SIGTERM both stop the server.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    server = serve_web(args.rrd, args.web_port, args.grpc_port)
    try:
        wait_until_serving(server, (args.web_port, args.grpc_port))
        print(f"serving at {viewer_url(args.web_port, grpc_url(args.grpc_port))} "
              "(Ctrl-C to stop)", flush=True)
        code = server.wait()
    except KeyboardInterrupt:
        code = 0
    finally:
        stop_server(server)
    if code != 0:
        raise SdrlError(f"the Rerun viewer server exited with code {code}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
