"""Generate replay-verified expert datasets with the planners (Minari format).

Example: ``python tools/gen_experts.py --scenario dynamic --episodes 200 --out DATA_DIR``
writes ``DATA_DIR/warehouse/dynamic-cbs-v0``; open it with
``MINARI_DATASETS_PATH=DATA_DIR`` and ``minari.load_dataset("warehouse/dynamic-cbs-v0")``.
An interrupted run resumes when the same command is run again. ``--backend ray`` runs the
attempts as Ray tasks (a local instance, or ``--ray-address`` of a cluster); the dataset is
the same as the local backend's.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from planners.sampling import SAMPLING_PLANNERS
from sdrl.backends import BACKENDS
from sdrl.errors import SdrlError
from sdrl.experts import MOTIONS, PLANNERS, Backend, ExpertSpec, default_planner, generate
from warehouse import SCENARIOS, WarehouseError
from warehouse.layout import load_layout


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (and exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = _Parser(prog="gen_experts.py", description=__doc__.splitlines()[0])
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scenario", choices=SCENARIOS, help="built-in scenario (default dynamic)")
    where.add_argument("--layout", type=Path, help="a layout file (.yaml, .json, .map)")
    parser.add_argument("--episodes", type=int, default=200, help="verified episodes to keep")
    parser.add_argument("--out", type=Path, required=True, help="DATA_DIR for the dataset")
    parser.add_argument("--planner", choices=PLANNERS, default=None,
                        help="tour planner (default: cbs on the lattice, ompl for continuous)")
    parser.add_argument("--motion", choices=MOTIONS, default="lattice", help="motion model")
    parser.add_argument("--sampler", choices=SAMPLING_PLANNERS, default="bitstar",
                        help="OMPL planner of --planner ompl")
    parser.add_argument("--seed", type=int, default=0, help="base seed of the episode resets")
    parser.add_argument("--workers", type=int, default=1, help="planning processes (local)")
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="local processes, or Ray tasks (pip install '.[ray]')")
    parser.add_argument("--ray-address", default=None,
                        help="Ray cluster: 'auto', 'ray://HOST:10001'; default: a local instance")
    parser.add_argument("--batch-size", type=int, default=8,
                        help="attempts per Ray task (--backend ray)")
    parser.add_argument("--time-limit", type=float, default=10.0, help="planning s per episode")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        if args.layout is not None:
            load_layout(args.layout)
        spec = ExpertSpec(
            scenario=None if args.layout else (args.scenario or "dynamic"),
            layout=str(args.layout) if args.layout else None,
            planner=args.planner or default_planner(args.motion),
            motion=args.motion,
            sampler=args.sampler,
            episodes=args.episodes,
            seed=args.seed,
            time_limit=args.time_limit,
        )
        if args.workers < 1:
            raise SdrlError(f"--workers must be >= 1, got {args.workers}")
        backend = Backend(args.backend, args.workers, args.ray_address, args.batch_size)
        summary = generate(
            spec, args.out, overwrite=args.overwrite, show_progress=not args.quiet,
            backend=backend,
        )
    except (SdrlError, WarehouseError) as exc:
        print(f"gen_experts.py: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gen_experts.py: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    print(json.dumps(asdict(summary), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
