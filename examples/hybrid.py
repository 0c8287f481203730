"""Hybrid execution measured: the default procedural policy under the collision shields,
with and without the tour planner's assignment, against the planners.

    python examples/hybrid.py --runs runs/procedural --out docs/results/hybrid \\
        --doc docs/results/hybrid.md

For each suite it scores ``pp``, the random policy under the PIBT shield (what the shield's
planner fallback achieves alone), and each seed's final policy (``sdrl-seedK``,
``runs/procedural/sdrl-seedK/checkpoints/latest.pt``) three ways: as trained (no shield),
``+pibt`` (CS-PIBT with the fallback) and ``+pibt+tours`` (also the tour planner's cargo
assignment). The scale suites (128 to 512 vehicles) score seed 1's policy, ``pp`` and
``lacam`` under a 10 s planning limit. Every benchmark result is kept in ``OUT/<suite>``
(tables, plots against fleet size, the JSON files), so an interrupted run resumes where it
stopped; the document is written from those files.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from sdrl.benchmark.cli import main as benchmark_main
from warehouse.atomic import write_atomic

SUITES = ("procedural-32", "procedural-64", "movingai")
SCALE_SUITES = ("scale-64", "scale-128", "scale-movingai")
WAYS = (("", "none", None), ("+pibt", "pibt", None), ("+pibt+tours", "pibt", "tours"))
"""Label suffix, shield and assignment of each way a policy is run."""
SCALE_WAYS = WAYS[1:]
SCALE_LIMIT = 10.0
"""Planning seconds per instance in the scale suites (the issue's limit)."""
COLUMNS = (("success_rate", "success", 3), ("collisions_per_vehicle", "collisions / vehicle", 3),
           ("makespan_ratio", "makespan / pp", 2), ("cost_ratio", "sum of costs / pp", 2),
           ("time_per_step_ms", "ms / step", 2), ("planner_share", "planner-driven share", 3),
           ("handovers", "handovers", 1))


def run(out: Path, suite: str, name: str, *flags: str) -> None:
    """One benchmark invocation into ``out/suite`` unless its result is already there."""
    folder = out / suite
    if (folder / "results" / f"{name}.json").is_file():
        return
    args = ["--suite", suite, "--name", name, "--out", str(folder), "--record", "0", *flags]
    if benchmark_main(args) != 0:
        raise SystemExit(f"benchmark failed: {' '.join(args)}")


def shortest(out: Path, suite: str, *flags: str) -> None:
    """PIBT over shortest paths (no policy), nearest and tour targets: the motion bound."""
    for suffix, _, assignment in SCALE_WAYS:
        extra = ["--assignment", assignment] if assignment else []
        run(out, suite, f"shortest{suffix}", "--policy", "shortest", "--shield", "pibt",
            *extra, *flags)


def measure(runs: Path, out: Path, seeds: list[int], scale_seed: int) -> None:
    """Every invocation the document reads."""
    for suite in SUITES:
        run(out, suite, "pp", "--planner", "pp")
        run(out, suite, "random+pibt", "--policy", "random", "--shield", "pibt")
        shortest(out, suite)
        for seed in seeds:
            checkpoint = runs / f"sdrl-seed{seed}" / "checkpoints" / "latest.pt"
            for suffix, shield, assignment in WAYS:
                flags = ["--checkpoint", str(checkpoint), "--shield", shield]
                flags += ["--assignment", assignment] if assignment else []
                run(out, suite, f"sdrl{suffix}-seed{seed}", *flags)
        for seed in seeds:  # trained through the shield, where such a run exists
            checkpoint = runs / f"sdrl+shield-seed{seed}" / "checkpoints" / "latest.pt"
            for suffix, shield, assignment in WAYS[1:] if checkpoint.is_file() else ():
                flags = ["--checkpoint", str(checkpoint), "--shield", shield]
                flags += ["--assignment", assignment] if assignment else []
                run(out, suite, f"sdrl+shield{suffix}-seed{seed}", *flags)
    checkpoint = runs / f"sdrl-seed{scale_seed}" / "checkpoints" / "latest.pt"
    limit = ["--time-limit", str(SCALE_LIMIT)]
    for suite in SCALE_SUITES:
        for planner in ("pp", "lacam"):
            run(out, suite, planner, "--planner", planner, *limit)
        for suffix, shield, assignment in SCALE_WAYS:
            flags = ["--checkpoint", str(checkpoint), "--shield", shield, *limit]
            flags += ["--assignment", assignment] if assignment else []
            run(out, suite, f"sdrl{suffix}-seed{scale_seed}", *flags)


def results(out: Path, suite: str) -> dict[str, list[dict[str, Any]]]:
    """The suite's results by label (a label's seeds together)."""
    found: dict[str, list[dict[str, Any]]] = {}
    for path in sorted((out / suite / "results").glob("*.json")):
        result = json.loads(path.read_text())
        found.setdefault(result["method"].rsplit("-seed", 1)[0], []).append(result)
    return found


def mean_of(parts: list[dict[str, Any]], key: str) -> float | None:
    """The mean over seeds of an aggregate's mean (None where no seed has a value)."""
    values = [p[key]["mean"] for p in parts if p.get(key) and p[key]["mean"] is not None]
    return float(np.mean(values)) if values else None


def fmt(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def suite_table(by_label: dict[str, list[dict[str, Any]]], group: str | None) -> list[str]:
    """Markdown rows: one per label, means over its seeds (of one group, or of all)."""
    head = "| method | seeds | " + " | ".join(title for _, title, _ in COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (len(COLUMNS) + 2)]
    for label, runs in by_label.items():
        parts = runs if group is None else [g for r in runs for g in r["groups"]
                                            if g["group"] == group]
        cells = [fmt(mean_of(parts, key), digits) for key, _, digits in COLUMNS]
        lines.append(f"| {label} | {len(runs)} | " + " | ".join(cells) + " |")
    return lines


def check(name: str, value: float | None, bound: float, at_most: bool = True) -> str:
    """One target line: met or missed, by how much."""
    if value is None:
        return f"- {name}: no value (nothing succeeded)"
    met = value <= bound if at_most else value >= bound
    sign = "<=" if at_most else ">="
    verdict = "met" if met else f"missed by {abs(value - bound):.3g}"
    return f"- {name}: {value:.3g} (target {sign} {bound:g}): {verdict}"


def targets(out: Path) -> list[str]:
    """The issue's targets, each met or missed, from the saved results."""
    lines = []
    shielded = [r for suite in (*SUITES, *SCALE_SUITES)
                for label, runs in results(out, suite).items() if "+pibt" in label for r in runs]
    worst = max((r["collisions_per_vehicle"]["mean"] for r in shielded), default=None)
    lines.append(check("collisions per vehicle, worst shielded run of every suite", worst, 0.0))
    for suite, success, ratio in (("procedural-32", 1.0, 1.15), ("procedural-64", 0.98, 1.3),
                                  ("movingai", 0.98, 1.3)):
        by_label = results(out, suite)
        for label in ("sdrl+pibt", "sdrl+pibt+tours"):
            runs = by_label.get(label, [])
            lines.append(check(f"{suite} {label} success", mean_of(runs, "success_rate"),
                               success, at_most=False))
            lines.append(check(f"{suite} {label} makespan / pp", mean_of(runs, "makespan_ratio"),
                               ratio))
    for suite in ("procedural-64", "movingai"):
        by_label = results(out, suite)
        pp = mean_of(by_label.get("pp", []), "time_per_step_ms")
        for label in ("sdrl+pibt", "sdrl+pibt+tours"):
            ms = mean_of(by_label.get(label, []), "time_per_step_ms")
            lines.append(check(f"{suite} (32 vehicles) {label} ms / step", ms, 1.0))
            if ms is not None and pp:
                lines.append(check(f"{suite} {label} decision time / pp's planning time per step",
                                   ms / pp, 0.1))
    by_label = results(out, "scale-movingai")
    for label in ("sdrl+pibt", "sdrl+pibt+tours"):
        for group in by_label.get(label, [{}])[0].get("groups", []):
            if group["vehicles"] == 512:
                lines.append(check(f"scale-movingai 512 vehicles {label} ms / step",
                                   group["time_per_step_ms"]["mean"], 20.0))
    for suite in SCALE_SUITES:
        by_label = results(out, suite)
        for size in (256, 512):
            rates = {label: g["success_rate"]["mean"] for label, runs in by_label.items()
                     for g in runs[0]["groups"] if g["vehicles"] == size}
            if not rates:
                continue
            best_planner = max(rates.get("pp", 0.0), rates.get("lacam", 0.0))
            for label in ("sdrl+pibt", "sdrl+pibt+tours"):
                if label in rates:
                    lines.append(check(f"{suite} {size} vehicles {label} success vs the better "
                                       f"of pp and lacam ({best_planner:.2f})", rates[label],
                                       best_planner, at_most=False))
    return lines


def document(out: Path) -> str:
    """The markdown of every table and target."""
    parts = ["# Hybrid execution: results", "",
             "Generated by `python examples/hybrid.py --runs runs/procedural --out "
             "docs/results/hybrid --doc docs/results/hybrid.md`. Policies: the final "
             "checkpoint (`latest.pt`, 500k env steps) of each default procedural SDRL run "
             "(`sdrl-seedK`), sampled actions; `+pibt`: under the CS-PIBT shield with the "
             "planner fallback; `+tours`: with the tour planner's cargo assignment; "
             "`sdrl+shield`: trained through the shield (`--shield pibt`, only the seeds "
             "listed; trained with the fallback's earlier patience of 8 steps); "
             "`random+pibt`: the uniform random policy under the same shield (the fallback "
             "alone); `shortest+pibt`: every vehicle proposing a shortest-path move, i.e. "
             "PIBT itself, a planner with no policy. Numbers are means over instances, "
             "then over seeds (the seeds column); "
             "`makespan / pp` and `sum of costs / pp` are over instances both solved; "
             "`planner-driven share` is the share of vehicle-steps the fallback drove.", ""]
    for suite in (*SUITES, *SCALE_SUITES):
        by_label = results(out, suite)
        if not by_label:
            continue
        parts += [f"## {suite}", "", *suite_table(by_label, None), ""]
        groups = [g["group"] for g in next(iter(by_label.values()))[0]["groups"]]
        if len(groups) > 1:
            for group in groups:
                parts += [f"### {group}", "", *suite_table(by_label, group), ""]
        parts += [f"Plots: `hybrid/{suite}/success_vs_fleet.png`, "
                  f"`makespan_ratio_vs_fleet.png`, `time_per_step_ms_vs_fleet.png`.", ""]
    parts += ["## Targets", "", *targets(out), ""]
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hybrid.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/procedural"))
    parser.add_argument("--out", type=Path, default=Path("docs/results/hybrid"))
    parser.add_argument("--doc", type=Path, default=Path("docs/results/hybrid.md"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--scale-seed", type=int, default=1)
    parser.add_argument("--republish", action="store_true",
                        help="only rewrite the document from the saved results")
    args = parser.parse_args(argv)
    if not args.republish:
        measure(args.runs, args.out, args.seeds, args.scale_seed)
    write_atomic(args.doc, document(args.out))
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
