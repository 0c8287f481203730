"""Benchmarks: ``python tools/bench.py NAME [options]``, NAME one of env, worlds, planners,
sampling, experts, train, ablation, shield, lifelong, distances, fleet, install-sizes.

Each benchmark takes ``--help``; ``python tools/bench.py --help`` lists them.

Every figure is printed beside a baseline measured in the same run, as a ratio, because
these machines are noisy.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

BENCHMARKS = {
    "env": "perf.env_bench",
    "worlds": "perf.worlds_bench",
    "planners": "perf.planners_bench",
    "sampling": "perf.sampling_bench",
    "experts": "perf.experts_bench",
    "train": "perf.train_bench",
    "ablation": "perf.ablation_bench",
    "shield": "perf.shield_bench",
    "lifelong": "perf.lifelong_bench",
    "distances": "perf.distances_bench",
    "fleet": "perf.fleet_bench",
    "install-sizes": "perf.install_sizes",
}
USAGE = f"usage: python tools/bench.py {{{','.join(BENCHMARKS)}}} [options]"


def summary(name: str) -> str:
    """The first paragraph of a benchmark's module docstring, on one line.

    It is read from the source, not imported: the training benchmarks import torch and Ray.
    """
    spec = importlib.util.find_spec(BENCHMARKS[name])
    assert spec is not None and spec.origin is not None
    doc = ast.get_docstring(ast.parse(Path(spec.origin).read_text())) or ""
    return " ".join(doc.split("\n\n")[0].split())


def print_help() -> None:
    """Print the usage and one line per benchmark."""
    print(f"{USAGE}\n\nRun one benchmark; `python tools/bench.py NAME --help` lists its "
          "options.\n\nbenchmarks:")
    for name in BENCHMARKS:
        print(f"  {name:<15}{summary(name)}")


def main(argv: list[str]) -> int:
    """Run the benchmark named by ``argv[0]`` with the rest of ``argv``; its exit status."""
    if argv and argv[0] in ("-h", "--help"):
        print_help()
        return 0
    if not argv or argv[0] not in BENCHMARKS:
        given = f"unknown benchmark {argv[0]!r}" if argv else "no benchmark named"
        print(f"bench.py: error: {given}; choose one of {', '.join(BENCHMARKS)} (see --help)",
              file=sys.stderr)
        return 2
    module = importlib.import_module(BENCHMARKS[argv[0]])
    return int(module.main(argv[1:]))


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
