"""Benchmarks: ``python tools/bench.py {env,planners,sampling,experts,train} [options]``.

Each benchmark takes ``--help``.

Every figure is printed beside a baseline measured in the same run, as a ratio, because
these machines are noisy.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

BENCHMARKS = {
    "env": "benchmarks.env_bench",
    "planners": "benchmarks.planners_bench",
    "sampling": "benchmarks.sampling_bench",
    "experts": "benchmarks.experts_bench",
    "train": "benchmarks.train_bench",
}


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in BENCHMARKS:
        names = ", ".join(BENCHMARKS)
        print(f"usage: bench.py {{{names}}} [options]", file=sys.stderr)
        return 2
    module = importlib.import_module(BENCHMARKS[argv[0]])
    return int(module.main(argv[1:]))


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
