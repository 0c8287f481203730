"""Score the procedural policies and the planners on warehouses none of them trained on.

Runs ``python -m sdrl.benchmark`` for every method on every suite, into
``OUT/<suite>/`` (``results/<method>.json``, ``table.md``, ``table.csv`` and the plots of
success and cost against fleet size), reusing a method's results when they are there, and
writes every suite's method table to ``OUT.md`` beside ``OUT`` (``--page``) and, with
``--headline``, a few rows of success rates for a front page. The methods: each run given
with ``--runs`` (``runs/procedural/<label>-seed<k>``) twice, its final policy
(``latest.pt``, named ``<label>-seed<k>``) and its ``best.pt`` (named
``<label>.best-seed<k>``), then the prioritized planner ``pp``, LaCAM and the
uniform-random policy.
Train the checkpoints first, e.g. ``python -m sdrl.train --scenario procedural --algo sdrl
--seed 1 --out runs/procedural/sdrl-seed1``. Without ``--runs`` (and with every planner's
result saved) nothing is scored: the pages are redrawn from the saved results.

Run: ``python examples/generalisation.py --runs runs/procedural/*-seed*/
--out docs/results/generalisation --headline docs/results/generalisation-headline.md``.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sdrl.benchmark.report import SEED_SUFFIX, label_values, method_table, redraw, table_note
from sdrl.common.commands import run_cli
from sdrl.errors import SdrlError
from sdrl.reporting.results import spread
from warehouse.atomic import write_atomic

SUITES = ("procedural-32", "procedural-64", "movingai", "fleet")
"""The suites every method is scored on (``sdrl.benchmark.suites``)."""
PLANNERS = (("pp", ["--planner", "pp"]), ("lacam", ["--planner", "lacam"]),
            ("random", ["--policy", "random"]))
"""The reference methods: name and benchmark flags."""
HEADLINE_LABELS = ("pp", "sdrl", "sdrl+anneal", "ppo", "random")
"""The rows of the headline table (labels without a result are left out)."""
BEST = ".best"
"""What a method's name carries when it scores a run's ``best.pt`` (``sdrl.best-seed1``)."""
PAGE_NOTE = (
    "Every method on every held-out suite, redrawn from the saved results "
    "(`<suite>/results/*.json`; per-group tables in `<suite>/table.md`); one row per seed. "
    "`<label>-seed<k>` is a run's final policy (`checkpoints/latest.pt`, after its whole "
    "budget); `<label>.best-seed<k>` the same run's `checkpoints/best.pt`, the policy it "
    "saved when the completion, then return, of its recent training episodes was highest "
    "(picked on training episodes; the `checkpoint` column gives the file and the env step "
    "it was saved at). Where a run has only the `.best` row, its final policy was not kept.")
"""The caption of the page: what it scores."""


@dataclass(frozen=True)
class GeneralisationArgs:
    """Score checkpoints and planners on every held-out suite."""

    runs: tuple[Path, ...] = ()
    """Run directories of ``--scenario procedural`` training (their final policy and their
    best.pt are scored)."""
    out: Path = Path("runs/generalisation")
    """One benchmark output directory per suite under it."""
    suites: tuple[str, ...] = SUITES
    """Suites to score on."""
    record: int = 0
    """Instances per group recorded to Rerun (``OUT/<suite>/rrd``)."""
    page: Path | None = None
    """Markdown page of every suite's method table (default: ``OUT.md`` beside ``OUT``)."""
    headline: Path | None = None
    """Also write a few rows of success rates here (e.g.
    docs/results/generalisation-headline.md)."""


def methods(runs: tuple[Path, ...]) -> list[tuple[str, list[str]]]:
    """(name, flags) of every method: the checkpoints, then the planners and random.

    Raises:
        SdrlError: a ``--runs`` entry that is not a finished run (a log file a glob
            caught, an unfinished run), before anything is scored.
    """
    missing = [str(run) for run in runs if not (run / "summary.json").is_file()
               or not all((run / "checkpoints" / f).is_file() for f in ("best.pt", "latest.pt"))]
    if missing:
        raise SdrlError(f"--runs {', '.join(missing)}: not a finished run (no summary.json, "
                        "checkpoints/latest.pt and best.pt; give run directories, e.g. "
                        "runs/procedural/*-seed*/)")
    found = []
    for run in sorted(runs):
        label = SEED_SUFFIX.sub("", run.name)  # run.name is label + "-seed<k>"
        seed = run.name[len(label):]
        found += [(run.name, ["--checkpoint", str(run / "checkpoints" / "latest.pt")]),
                  (f"{label}{BEST}{seed}", ["--checkpoint", str(run / "checkpoints" / "best.pt")])]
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
    found = {suite: redraw(args.out / suite, suite) for suite in args.suites}
    page = args.page or args.out.with_name(f"{args.out.name}.md")
    write_atomic(page, "\n".join(overview(found)) + "\n")
    print(page.read_text())
    if args.headline is not None:
        write_atomic(args.headline, "\n".join(headline(found)) + "\n")
        print(args.headline.read_text())
    return 0


def overview(found: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The page: :data:`PAGE_NOTE`, then every suite's method table (the aggregate over its
    instances)."""
    lines = [PAGE_NOTE, ""]
    for suite, results in found.items():
        lines += [f"**{suite}** ({table_note(results)})", "", method_table(results), ""]
    return lines


def headline(found: dict[str, list[dict[str, Any]]]) -> list[str]:
    """Success rate of the :data:`HEADLINE_LABELS` on every suite: mean ± sample standard
    deviation over a label's seeds (each seed's rate over the suite's instances)."""
    values = {suite: label_values(results, "success_rate") for suite, results in found.items()}
    labels = [label for label in HEADLINE_LABELS if any(label in v for v in values.values())]
    lines = ["Success rate on held-out warehouses: per label, mean ± sample standard deviation "
             "(ddof=1) over its seeds (in brackets) of each seed's rate; each run's final "
             "policy (`latest.pt`; its `best.pt` is beside it in the full tables):", "",
             "| method | " + " | ".join(found) + " |", "|" + " --- |" * (len(found) + 1)]
    for label in labels:
        cells = []
        for suite in found:
            seeds = values[suite].get(label, [])
            cells.append(spread(seeds, 3) + (f" ({len(seeds)})" if len(seeds) > 1 else "")
                         if seeds else "-")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    return run_cli(GeneralisationArgs, sys.argv[1:] if argv is None else argv,
                   "generalisation.py", score)


if __name__ == "__main__":
    raise SystemExit(main())
