"""Score the procedural policies and the planners on warehouses none of them trained on.

Runs ``python -m sdrl.benchmark`` for every method on every suite, into
``OUT/<suite>/`` (``results/<method>.json``, ``table.md``, ``table.csv`` and the plots of
success and cost against fleet size), reusing a method's results when they are there. The
methods: each checkpoint given with ``--runs`` (``runs/procedural/<label>-seed<k>``, its
``best.pt``, named ``<label>-seed<k>``), the prioritized planner ``pp``, LaCAM and the
uniform-random policy. Train the checkpoints first, e.g. ``python -m sdrl.train
--scenario procedural --algo sdrl --seed 1 --out runs/procedural/sdrl-seed1``.

Run: ``python examples/generalisation.py --runs runs/procedural/*-seed*/
--out docs/results/generalisation``.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from sdrl.benchmark.report import method_table, redraw, table_note
from sdrl.common.commands import run_cli
from sdrl.common.runfiles import write_atomic
from sdrl.errors import SdrlError
from sdrl.reporting.results import update_readme

SUITES = ("procedural-32", "procedural-64", "movingai", "fleet")
"""The suites every method is scored on (``sdrl.benchmark.suites``)."""
PLANNERS = (("pp", ["--planner", "pp"]), ("lacam", ["--planner", "lacam"]),
            ("random", ["--policy", "random"]))
"""The reference methods: name and benchmark flags."""


@dataclass(frozen=True)
class GeneralisationArgs:
    """Score checkpoints and planners on every held-out suite."""

    runs: tuple[Path, ...] = ()
    """Run directories of ``--scenario procedural`` training (their best.pt is scored)."""
    out: Path = Path("runs/generalisation")
    """One benchmark output directory per suite under it."""
    suites: tuple[str, ...] = SUITES
    """Suites to score on."""
    record: int = 0
    """Instances per group recorded to Rerun (``OUT/<suite>/rrd``)."""
    readme: Path | None = None
    """Put ``OUT/summary.md`` into this README between its ``--block`` markers."""
    block: str = "generalisation"
    """The README block (``<!-- BLOCK:begin -->`` to ``<!-- BLOCK:end -->``) it replaces."""


def methods(runs: tuple[Path, ...]) -> list[tuple[str, list[str]]]:
    """(name, flags) of every method: the checkpoints, then the planners and random.

    Raises:
        SdrlError: a ``--runs`` entry without ``checkpoints/best.pt`` (a log file a glob
            caught, an unfinished run), before anything is scored.
    """
    missing = [str(run) for run in runs if not (run / "checkpoints" / "best.pt").is_file()]
    if missing:
        raise SdrlError(f"--runs {', '.join(missing)}: no checkpoints/best.pt (give run "
                        "directories, e.g. runs/procedural/*-seed*/)")
    found = [(run.name, ["--checkpoint", str(run / "checkpoints" / "best.pt")])
             for run in sorted(runs)]
    return [*found, *((name, list(flags)) for name, flags in PLANNERS)]


def score(args: GeneralisationArgs) -> int:
    todo = [(suite, name, flags) for suite in args.suites for name, flags in methods(args.runs)
            if not (args.out / suite / "results" / f"{name}.json").is_file()]
    for suite, name, flags in tqdm(todo, desc="benchmark runs", unit="run"):
        command = [sys.executable, "-m", "sdrl.benchmark", *flags, "--suite", suite,
                   "--name", name, "--out", str(args.out / suite), "--record",
                   str(args.record)]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            print(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}", file=sys.stderr)
            return 1
    summary = args.out / "summary.md"
    write_atomic(summary, "\n".join(overview(args.out, args.suites)) + "\n")
    print(summary.read_text())
    if args.readme is not None:
        update_readme(args.readme, summary, args.block)
        print(f"updated {args.readme}")
    return 0


def overview(out: Path, suites: tuple[str, ...]) -> list[str]:
    """Every suite's method table (the aggregate over its instances), one after another;
    each suite's tables and plots are redrawn from its saved results on the way."""
    lines = []
    for suite in suites:
        results = redraw(out / suite, suite)
        lines += [f"**{suite}** ({table_note(results)})", "", method_table(results), ""]
    return lines


def main(argv: list[str] | None = None) -> int:
    return run_cli(GeneralisationArgs, sys.argv[1:] if argv is None else argv,
                   "generalisation.py", score)


if __name__ == "__main__":
    raise SystemExit(main())
