"""Lifelong operation measured: learned fleets under the shield against RHCR and PIBT.

    python examples/lifelong.py --runs runs/lifelong --out docs/results/lifelong \\
        --doc docs/results/lifelong.md

On the ``lifelong`` suite (the MovingAI warehouse map and held-out 64 x 64 racks, 32 to 256
vehicles, 500 steps, 5 episodes on the same env seeds, so the same task streams, for every
method) it scores ``rhcr`` (windowed prioritized planning, window 10, period 5, 1 s per
replan), ``pibt`` (guided PIBT), and each seed's final policy of every learner trained with
``python -m sdrl.train --scenario lifelong`` (``RUNS/<algo>-seedK/checkpoints/latest.pt``,
sampled actions) under the PIBT shield (``<algo>+pibt-seedK``), SDRL also without it, and,
where ``--collect-runs`` holds them, the cargo-collection SDRL policies under the shield
(``sdrl-collect+pibt``: the same network trained on the other task). On ``lifelong-large``
(1,000 vehicles on held-out 128 x 128 racks) it scores the planners and seed 1's shielded
SDRL policy. Every result is kept in ``OUT/<suite>``, so an interrupted run resumes where it
stopped; the document is written from those files.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from sdrl.benchmark.cli import main as benchmark_main
from sdrl.common.runfiles import read_metrics
from sdrl.reporting.claims import TIE, standing
from sdrl.reporting.figures import steps_to_completion
from warehouse.atomic import write_atomic

ALGOS = ("sdrl", "ppo", "gail", "bc")
COLUMNS = (("throughput", "throughput", 3), ("throughput_per_vehicle", "per vehicle", 4),
           ("service_time", "service time", 1), ("collisions_per_vehicle", "collisions / vehicle",
                                                  3),
           ("idle_fraction", "idle", 3), ("time_per_step_ms", "ms / step", 2),
           ("planner_share", "planner-driven share", 3))
MAP_GROUP = "warehouse-10-20-10-2-1-k{k}-c{k}"
CONVERGED = 0.7
"""Rolling training completion (delivered / issued tasks, last 20 episodes) a run must reach
to count as converged: fixed before the runs were read, below every learner's plateau."""


def run(out: Path, suite: str, name: str, *flags: str) -> None:
    """One benchmark invocation into ``out/suite`` unless its result is already there."""
    folder = out / suite
    if (folder / "results" / f"{name}.json").is_file():
        return
    args = ["--task", "lifelong", "--suite", suite, "--name", name, "--out", str(folder),
            "--record", "1" if name in ("rhcr", "sdrl+pibt-seed1") else "0", *flags]
    if benchmark_main(args) != 0:
        raise SystemExit(f"benchmark failed: {' '.join(args)}")


def finished(run_dir: Path) -> Path | None:
    """The final checkpoint of a finished run (its summary written), else None."""
    checkpoint = run_dir / "checkpoints" / "latest.pt"
    return checkpoint if (run_dir / "summary.json").is_file() and checkpoint.is_file() else None


def measure(runs: Path, collect_runs: Path | None, out: Path, seeds: list[int]) -> None:
    """Every method of the module doc whose training run has finished."""
    for suite in ("lifelong", "lifelong-large"):
        run(out, suite, "rhcr", "--planner", "rhcr")
        run(out, suite, "pibt", "--planner", "pibt")
    for algo in ALGOS:
        for seed in seeds:
            checkpoint = finished(runs / f"{algo}-seed{seed}")
            if checkpoint is not None:
                run(out, "lifelong", f"{algo}+pibt-seed{seed}", "--checkpoint", str(checkpoint),
                    "--shield", "pibt")
    for seed in seeds:
        checkpoint = finished(runs / f"sdrl-seed{seed}")
        if checkpoint is not None:
            run(out, "lifelong", f"sdrl-seed{seed}", "--checkpoint", str(checkpoint))
        if collect_runs is not None:
            collect = finished(collect_runs / f"sdrl-seed{seed}")
            if collect is not None:
                run(out, "lifelong", f"sdrl-collect+pibt-seed{seed}", "--checkpoint",
                    str(collect), "--shield", "pibt")
    checkpoint = finished(runs / "sdrl-seed1")
    if checkpoint is not None:
        run(out, "lifelong-large", "sdrl+pibt-seed1", "--checkpoint", str(checkpoint),
            "--shield", "pibt")


def results(out: Path, suite: str) -> dict[str, list[dict[str, Any]]]:
    """The suite's results by label (a label's seeds together)."""
    found: dict[str, list[dict[str, Any]]] = {}
    for path in sorted((out / suite / "results").glob("*.json")):
        result = json.loads(path.read_text())
        found.setdefault(result["method"].rsplit("-seed", 1)[0], []).append(result)
    return found


def group_mean(parts: list[dict[str, Any]], key: str, group: str | None) -> float | None:
    """The mean over seeds of an aggregate's mean (of one group, or of all episodes)."""
    values = []
    for result in parts:
        part = result if group is None else next(
            (g for g in result["groups"] if g["group"] == group), None)
        value = None if part is None else part.get(key)
        if value is None and part is not None and key == "planner_share":
            value = _episode_mean(result, key, group)
        if isinstance(value, dict):
            value = value.get("mean")
        if value is not None:
            values.append(float(value))
    return float(np.mean(values)) if values else None


def _episode_mean(result: dict[str, Any], key: str, group: str | None) -> dict[str, Any] | None:
    rows = [r for r in result["instances"] if group is None or r["group"] == group]
    values = [r[key] for r in rows if r.get(key) is not None]
    return {"mean": float(np.mean(values))} if values else None


def fmt(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def table(by_label: dict[str, list[dict[str, Any]]], group: str | None) -> list[str]:
    """Markdown rows: one per label, means over its seeds."""
    head = "| method | policy seeds | " + " | ".join(t for _, t, _ in COLUMNS) + " |"
    rows = [head, "| --- " * (len(COLUMNS) + 2) + "|"]
    for label, parts in by_label.items():
        cells = [fmt(group_mean(parts, key, group), digits) for key, _, digits in COLUMNS]
        seeds = "-" if parts[0]["kind"] == "planner" else str(len(parts))
        rows.append(f"| {label} | {seeds} | " + " | ".join(cells) + " |")
    return rows


def check(name: str, value: float | None, bound: float, at_most: bool = False) -> str:
    """A target line: met or missed, and by how much."""
    if value is None:
        return f"- {name}: not measured"
    met = value <= bound if at_most else value >= bound
    verdict = "met" if met else f"missed by {abs(value - bound):.3g}"
    return f"- {name}: {value:.3g} (target {'<=' if at_most else '>='} {bound:g}): {verdict}"


def ratio(by_label: dict[str, list[dict[str, Any]]], label: str, base: str, key: str,
          group: str | None) -> float | None:
    top = group_mean(by_label.get(label, []), key, group)
    bottom = group_mean(by_label.get(base, []), key, group)
    return None if top is None or not bottom else top / bottom


def targets(out: Path) -> list[str]:
    """The issue's targets against the measured means."""
    suite = results(out, "lifelong")
    lines = []
    for k, bound in ((32, 0.9), (64, 0.9), (256, 1.0)):
        group = MAP_GROUP.format(k=k)
        lines.append(check(f"sdrl+pibt throughput / rhcr's, MovingAI map, {k} vehicles",
                           ratio(suite, "sdrl+pibt", "rhcr", "throughput", group), bound))
    lines.append(check("sdrl+pibt decision time / rhcr's per step (all groups)",
                       ratio(suite, "sdrl+pibt", "rhcr", "time_per_step_ms", None), 0.05,
                       at_most=True))
    shielded = [label for label in suite if "+pibt" in label]
    worst = max((group_mean(suite[label], "collisions_per_vehicle", None) or 0.0)
                for label in shielded) if shielded else None
    lines.append(check("collisions per vehicle of every shielded run (worst label)", worst,
                       0.0, at_most=True))
    large = results(out, "lifelong-large")
    group = "racks-128x128-k1000-c1000"
    lines.append(check("sdrl+pibt ms per step at 1,000 vehicles (128 x 128 racks)",
                       group_mean(large.get("sdrl+pibt", []), "time_per_step_ms", group), 50.0,
                       at_most=True))
    for label in ("rhcr", "pibt", "sdrl+pibt"):
        value = group_mean(large.get(label, []), "throughput", group)
        lines.append(f"- {label} throughput at 1,000 vehicles: {fmt(value, 3)}")
    return lines


def learning(runs: Path, seeds: list[int]) -> dict[str, dict[str, float | None]]:
    """Per learner, means over its finished seeds: env steps to ``CONVERGED`` (a seed that
    never reaches it counted with its whole budget; None when none does), the final rolling
    completion (last 20 training episodes), and the final evaluation's completion and
    collisions per episode (``summary.json``, 20 held-out episodes, no shield)."""
    table: dict[str, dict[str, float | None]] = {}
    for algo in ALGOS:
        reach, final, evaluated, collisions, done, reached = [], [], [], [], 0, False
        for seed in seeds:
            run_dir = runs / f"{algo}-seed{seed}"
            if finished(run_dir) is None:
                continue
            done += 1
            rows = read_metrics(run_dir)
            summary = json.loads((run_dir / "summary.json").read_text())
            steps = steps_to_completion(rows, CONVERGED)
            reach.append(steps if steps is not None else summary["global_step"])
            final.append(float(np.mean([r["completion_rate"] for r in rows[-20:]])))
            evaluated.append(summary["completion_rate"])
            collisions.append(summary["collisions_per_episode"])
            reached = reached or steps is not None
        if done:
            table[algo] = {"seeds": done, "steps": float(np.mean(reach)) if reached else None,
                           "final": float(np.mean(final)), "eval": float(np.mean(evaluated)),
                           "collisions": float(np.mean(collisions))}
    return table


def learning_lines(runs: Path, out: Path, seeds: list[int]) -> list[str]:
    """The training table and the two claims (fastest to converge, most deliveries)."""
    table = learning(runs, seeds)
    if not table:
        return []
    suite = results(out, "lifelong")
    lines = ["| learner | seeds | env steps to completion 0.7 | final training completion | "
             "evaluation completion | evaluation collisions / episode | shielded throughput "
             "(lifelong suite) |", "| --- " * 7 + "|"]
    delivered = {algo: group_mean(suite.get(f"{algo}+pibt", []), "throughput", None)
                 for algo in table}
    for algo, row in table.items():
        lines.append(f"| {algo} | {row['seeds']:.0f} | {fmt(row['steps'], 0)} | "
                     f"{fmt(row['final'], 3)} | {fmt(row['eval'], 3)} | "
                     f"{fmt(row['collisions'], 2)} | {fmt(delivered[algo], 3)} |")
    if "sdrl" in table:
        lines += ["", f"Claims (a tie is within {TIE:.0%} of the larger figure, whichever "
                  "side leads; BC is left out of the speed claim, its env steps being a "
                  "monitoring schedule):", ""]
        for name, lower, scores, skip in (
                ("SDRL converges fastest (env steps to 0.7)", True,
                 {a: r["steps"] for a, r in table.items()}, ("bc",)),
                ("SDRL delivers most under the shield (lifelong suite throughput)", False,
                 delivered, ())):
            verdicts = {other: standing(scores["sdrl"], scores[other], lower)
                        for other in scores if other not in ("sdrl", *skip)}
            overall = ("held" if verdicts and all(v == "held" for v in verdicts.values())
                       else "did not hold" if any(v == "did not hold" for v in verdicts.values())
                       else "tied")
            against = ", ".join(f"{v} against {o}" for o, v in verdicts.items())
            lines.append(f"- {name}: **{overall}** ({against})")
    return lines


def document(out: Path, runs: Path, seeds: list[int]) -> str:
    """The markdown document of every result in ``out``."""
    parts = ["# Lifelong operation: learned fleets against RHCR and PIBT", "",
             "Generated by `python examples/lifelong.py --runs runs/lifelong --out "
             "docs/results/lifelong --doc docs/results/lifelong.md` from the result files in "
             "`docs/results/lifelong/`. Checkpoints: each seed's final `latest.pt` of "
             "`python -m sdrl.train --scenario lifelong --algo ALGO --seed K` (default budget, "
             "500k env steps on generated 16-32 cell worlds with 8 vehicles), sampled actions; "
             "`+pibt`: under the CS-PIBT shield with the planner fallback; "
             "`sdrl-collect`: the cargo-collection policy of `runs/procedural` under the "
             "shield. Numbers are means over a label's episodes (5 per group, the same env "
             "seeds and so the same task streams for every method), then over its seeds. "
             "Decision times (ms per executed step: a planner's replans included, a policy's "
             "forward pass and shield) are from 2 cores: `rhcr`, `pibt` and `sdrl+pibt` ran "
             "alone on the machine, the other rows while training jobs shared it.", ""]
    for suite in ("lifelong", "lifelong-large"):
        by_label = results(out, suite)
        if not by_label:
            continue
        parts += [f"## {suite}: all groups", "", *table(by_label, None), ""]
        groups = sorted({g["group"] for r in next(iter(by_label.values()))
                         for g in r["groups"]},
                        key=lambda name: (name.split("-k")[0], int(name.split("-k")[1]
                                                                   .split("-")[0])))
        for group in groups:
            parts += [f"### {group}", "", *table(by_label, group), ""]
    parts += ["## Learning on lifelong tasks", "",
              "Every learner trained with `python -m sdrl.train --scenario lifelong --algo "
              "ALGO --seed K` on its defaults (the same budget, worlds and expert data); "
              "training completion is the share of issued tasks delivered.", "",
              *learning_lines(runs, out, seeds), ""]
    parts += ["## Targets", "", *targets(out), ""]
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    """Measure what is missing, then write the document."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/lifelong"))
    parser.add_argument("--collect-runs", type=Path, default=Path("runs/procedural"))
    parser.add_argument("--out", type=Path, default=Path("docs/results/lifelong"))
    parser.add_argument("--doc", type=Path, default=Path("docs/results/lifelong.md"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--document-only", action="store_true",
                        help="write the document from the results already in --out")
    args = parser.parse_args(argv)
    if not args.document_only:
        collect = args.collect_runs if args.collect_runs.is_dir() else None
        measure(args.runs, collect, args.out, args.seeds)
    write_atomic(args.doc, document(args.out, args.runs, args.seeds))
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
