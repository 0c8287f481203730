"""The paper's claims (its Section 3), each judged from run data.

A claim is judged twice: once with SDRL as the paper's Algorithm 1 alone (``sdrl``, against
the baselines without a warm start) and once with the behaviour-cloning warm start
(``sdrl+bc``, against ``ppo+bc``, and ``gail+bc`` where it ran). BC and SAC have no warm
start and appear in both; claims about GAIL itself read ``gail+bc`` in the second column
where it ran, else ``gail``. Definitions, over a run's ``metrics.csv`` (training episodes) and
``summary.json`` (the final evaluation):

* **steps to 0.9**: the first env step at which the mean completion of the last
  ``WINDOW`` training episodes reaches 0.9 (:func:`sdrl.compare.steps_to_completion`); a seed
  that never does counts with its whole budget.
* **stability**: the standard deviation of that rolling completion after a seed first
  reaches 0.9 (smaller is more stable), mean over the seeds that reach it.
* speed and stability leave BC out: its env steps are a monitoring schedule (an epoch of
  cloning per slice of the budget), not samples it learns from.
* **tied**: SDRL is best but the runner-up is within 5% (:data:`TIE`).
* **SAC fails**: its final evaluation completes less than 0.9 of the cargo.
* **average reward**: the mean return of all training episodes.
* **degrades**: the best binned return (20 bins) in the first half of training exceeds
  the last bin by more than a tenth of the curve's range.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sdrl.reporting.figures import bin_curve, steps_to_completion

WINDOW = 20
"""Training episodes in the rolling completion mean (as ``sdrl.compare``)."""
TIE = 0.05
"""Relative margin within which the best and the runner-up are called tied."""


@dataclass(frozen=True)
class RunData:
    """One finished run: its training seed, evaluation summary and training episodes."""

    seed: int
    summary: Mapping[str, Any]
    metrics: Sequence[Mapping[str, float]]


Results = Mapping[str, Mapping[str, Sequence[RunData]]]
"""Scenario to run label to its seeds."""


@dataclass(frozen=True)
class Verdict:
    """``held``, ``held in part``, ``did not hold`` or ``not run``, and the figures behind it."""

    status: str
    evidence: str


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and how the data decide it."""

    key: str
    text: str
    judge: Callable[[Results, str], Verdict]


NOT_RUN = Verdict("not run", "")


def peers(results: Results, scenario: str, sdrl: str) -> dict[str, Sequence[RunData]]:
    """The runs compared with ``sdrl`` on one footing: cold baselines with ``sdrl``, the
    warm-started ones (where run) with ``sdrl+bc``; bc and sac in both."""
    runs = results.get(scenario, {})
    suffix = "+bc" if sdrl.endswith("+bc") else ""
    chosen = {name: runs[name] for name in (sdrl, "ppo" + suffix, "gail" + suffix, "bc", "sac")
              if runs.get(name)}
    return chosen


def gail_of(results: Results, scenario: str, sdrl: str) -> str:
    """The GAIL run a claim about GAIL reads beside ``sdrl``."""
    warm = sdrl.endswith("+bc") and results.get(scenario, {}).get("gail+bc")
    return "gail+bc" if warm else "gail"


def _reach(run: RunData) -> float:
    hit = steps_to_completion(run.metrics, window=WINDOW)
    if hit is not None:
        return float(hit)
    return float(run.metrics[-1]["global_step"]) if run.metrics else float("inf")


def mean_reach(runs: Sequence[RunData]) -> tuple[float, int]:
    """Mean steps to 0.9 (budget for a seed that never gets there) and the seeds that do."""
    reached = sum(steps_to_completion(r.metrics, window=WINDOW) is not None for r in runs)
    return float(np.mean([_reach(r) for r in runs])), reached


def stability(runs: Sequence[RunData]) -> float:
    """Mean over the seeds that reach 0.9 of their rolling completion's spread afterwards."""
    spreads = []
    for run in runs:
        completion = np.array([r["completion_rate"] for r in run.metrics])
        if len(completion) < WINDOW:
            continue
        rolling = np.convolve(completion, np.ones(WINDOW) / WINDOW, mode="valid")
        hits = np.flatnonzero(rolling >= 0.9 - 1e-9)
        if len(hits):
            spreads.append(float(rolling[hits[0]:].std()))
    return float(np.mean(spreads)) if spreads else float("inf")


def average_reward(runs: Sequence[RunData]) -> float:
    """Mean return of all training episodes, mean over seeds."""
    means = [np.mean([r["return"] for r in run.metrics]) for run in runs if run.metrics]
    return float(np.mean(means)) if means else float("-inf")


def final(runs: Sequence[RunData], key: str) -> float:
    """Mean over seeds of an evaluation figure (``completion_rate``, ...)."""
    return float(np.mean([float(run.summary[key]) for run in runs]))


def binned(runs: Sequence[RunData], metric: str, bins: int = 20) -> np.ndarray | None:
    """Mean over seeds of the binned training curve of ``metric`` (None: no run, or no
    episodes)."""
    runs = [run for run in runs if run.metrics]
    if not runs:
        return None
    last = max(float(r["global_step"]) for run in runs for r in run.metrics)
    edges = np.linspace(0.0, max(last, 1.0), bins + 1)
    with np.errstate(all="ignore"):
        return np.nanmean(np.stack([bin_curve(list(run.metrics), metric, edges)
                                    for run in runs]), axis=0)


def _fmt(value: float) -> str:
    if value == float("inf"):
        return "never"
    return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.2f}"


def _best(scenario: str, sdrl: str, results: Results,
          score: Callable[[Sequence[RunData]], float], lower: bool, what: str,
          learners_only: bool = False) -> Verdict:
    group = peers(results, scenario, sdrl)
    if learners_only:
        group.pop("bc", None)
    if sdrl not in group or len(group) < 2:
        return NOT_RUN
    scores = {name: score(runs) for name, runs in group.items()}
    ranked = sorted(scores, key=lambda n: scores[n] if lower else -scores[n])
    evidence = f"{scenario} {what}: " + ", ".join(f"{n} {_fmt(scores[n])}" for n in ranked)
    if ranked[0] != sdrl:
        return Verdict("did not hold", evidence)
    best, runner_up = scores[ranked[0]], scores[ranked[1]]
    tied = abs(best - runner_up) <= TIE * max(abs(best), abs(runner_up))
    return Verdict("tied" if tied else "held", evidence)


def fastest(results: Results, sdrl: str) -> Verdict:
    verdicts = [_best(s, sdrl, results, lambda runs: mean_reach(runs)[0], True,
                      "env steps to 0.9", learners_only=True)
                for s in ("dynamic", "simple-fixed", "complex-fixed")]
    return combine(verdicts)


def most_stable(results: Results, sdrl: str) -> Verdict:
    verdicts = [_best(s, sdrl, results, stability, True, "spread after 0.9",
                      learners_only=True) for s in ("dynamic", "simple-fixed", "complex-fixed")]
    return combine(verdicts)


def highest_reward(results: Results, sdrl: str) -> Verdict:
    verdicts = [_best(s, sdrl, results, average_reward, False, "average training return")
                for s in ("dynamic", "simple-fixed", "complex-fixed")]
    return combine(verdicts)


def combine(verdicts: Sequence[Verdict]) -> Verdict:
    """One verdict over scenarios: held everywhere it ran (tied where it tied everywhere),
    nowhere, or in part."""
    ran = [v for v in verdicts if v.status != "not run"]
    if not ran:
        return NOT_RUN
    held = sum(v.status in ("held", "tied") for v in ran)
    if held == len(ran):
        status = "tied" if all(v.status == "tied" for v in ran) else "held"
    else:
        status = "did not hold" if held == 0 else "held in part"
    return Verdict(status, "; ".join(v.evidence for v in ran))


def ppo_slower(results: Results, sdrl: str) -> Verdict:
    group = peers(results, "dynamic", sdrl)
    ppo = "ppo+bc" if sdrl.endswith("+bc") else "ppo"
    if sdrl not in group or ppo not in group:
        return NOT_RUN
    (p_steps, p_ok), (s_steps, _) = mean_reach(group[ppo]), mean_reach(group[sdrl])
    held = p_ok == len(group[ppo]) and p_steps > s_steps
    tied = held and p_steps - s_steps <= TIE * p_steps
    return Verdict("tied" if tied else "held" if held else "did not hold",
                   f"dynamic env steps to 0.9: {ppo} {_fmt(p_steps)} ({p_ok}/{len(group[ppo])} "
                   f"seeds), {sdrl} {_fmt(s_steps)}")


def gail_no_dynamic(results: Results, sdrl: str) -> Verdict:
    gail = gail_of(results, "dynamic", sdrl)
    runs = results.get("dynamic", {}).get(gail)
    if not runs:
        return NOT_RUN
    steps, ok = mean_reach(runs)
    return Verdict("held" if ok == 0 else "did not hold" if ok == len(runs) else "held in part",
                   f"{gail} on dynamic reaches 0.9 on {ok}/{len(runs)} seeds "
                   f"(mean {_fmt(steps)} env steps)")


def gail_degrades(results: Results, sdrl: str) -> Verdict:
    verdicts = []
    for scenario in ("dynamic", "simple-fixed"):
        gail = gail_of(results, scenario, sdrl)
        curve = binned(results.get(scenario, {}).get(gail, []), "return")
        if curve is None:
            continue
        early, last = float(np.nanmax(curve[: len(curve) // 2])), float(curve[-1])
        span = float(np.nanmax(curve) - np.nanmin(curve))
        verdicts.append(Verdict("held" if early - last > 0.1 * span else "did not hold",
                                f"{scenario} {gail} return: best of first half {_fmt(early)}, "
                                f"last {_fmt(last)}"))
    return combine(verdicts)


def sac_fails(results: Results, sdrl: str) -> Verdict:
    verdicts = []
    for scenario in ("dynamic", "simple-fixed"):
        runs = results.get(scenario, {}).get("sac")
        if runs:
            _, ok = mean_reach(runs)
            completion = final(runs, "completion_rate")
            verdicts.append(Verdict("held" if completion < 0.9 else "did not hold",
                                    f"{scenario}: sac eval completion {completion:.2f} (training "
                                    f"reaches 0.9 on {ok}/{len(runs)} seeds)"))
    return combine(verdicts)


def bc_poorest(results: Results, sdrl: str) -> Verdict:
    return combine([_worst(s, sdrl, results, "bc", "completion_rate", lower=True)
                    for s in ("dynamic", "simple-fixed")])


def _worst(scenario: str, sdrl: str, results: Results, name: str, key: str,
           lower: bool) -> Verdict:
    group = peers(results, scenario, sdrl)
    if name not in group or len(group) < 2:
        return NOT_RUN
    scores = {n: final(runs, key) for n, runs in group.items()}
    ranked = sorted(scores, key=lambda n: scores[n] if lower else -scores[n])
    held = scores[name] == scores[ranked[0]]
    return Verdict("held" if held else "did not hold",
                   f"{scenario} eval {key}: " + ", ".join(f"{n} {scores[n]:.2f}" for n in ranked))


def gail_bc_collide_most(results: Results, sdrl: str) -> Verdict:
    verdicts = []
    for scenario in ("dynamic", "simple-fixed"):
        gail = gail_of(results, scenario, sdrl)
        group = {**peers(results, scenario, sdrl)}
        if results.get(scenario, {}).get(gail):
            group[gail] = results[scenario][gail]
        if gail not in group or "bc" not in group or len(group) < 3:
            continue
        scores = {n: final(runs, "collisions_per_episode") for n, runs in group.items()}
        ranked = sorted(scores, key=lambda n: -scores[n])
        top = {n for n in ranked if scores[n] >= scores[ranked[1]]}
        held = {gail, "bc"} <= top
        verdicts.append(Verdict("held" if held else "did not hold",
                                f"{scenario} eval collisions/episode: "
                                + ", ".join(f"{n} {scores[n]:.2f}" for n in ranked)))
    return combine(verdicts)


def complex_ranking(results: Results, sdrl: str) -> Verdict:
    gail, ppo = gail_of(results, "complex-fixed", sdrl), "ppo+bc" if "+bc" in sdrl else "ppo"
    group = {**peers(results, "complex-fixed", sdrl)}
    if results.get("complex-fixed", {}).get(gail):
        group[gail] = results["complex-fixed"][gail]
    if not {sdrl, gail, ppo} <= set(group):
        return NOT_RUN
    completion = {n: final(group[n], "completion_rate") for n in (sdrl, ppo, gail)}
    steps = {n: mean_reach(group[n])[0] for n in (sdrl, ppo, gail)}
    held = (completion[sdrl] >= max(completion.values()) and completion[gail] <= min(
        completion.values()) and steps[sdrl] < min(steps[ppo], steps[gail]))
    return Verdict("held" if held else "did not hold",
                   "complex-fixed eval completion / env steps to 0.9: " + ", ".join(
                       f"{n} {completion[n]:.2f} / {_fmt(steps[n])}" for n in (sdrl, ppo, gail)))


def ppo_complete_complex(results: Results, sdrl: str) -> Verdict:
    ppo = "ppo+bc" if sdrl.endswith("+bc") else "ppo"
    runs = results.get("complex-fixed", {}).get(ppo)
    if not runs:
        return NOT_RUN
    last = [float(np.mean([r["completion_rate"] for r in run.metrics[-WINDOW:]]))
            for run in runs if run.metrics]
    if not last:
        return NOT_RUN
    full = sum(v >= 1.0 - 1e-9 for v in last)
    return Verdict("held" if full == len(runs) else "did not hold" if not full else
                   "held in part", f"{ppo} on complex-fixed: last {WINDOW} training episodes "
                   f"at 100% on {full}/{len(runs)} seeds (mean {np.mean(last):.3f}); budget "
                   f"{int(runs[0].summary['global_step']):,} env steps")


def steps_fall(results: Results, sdrl: str) -> Verdict:
    verdicts = []
    for scenario in ("dynamic", "simple-fixed", "complex-fixed"):
        curve = binned(results.get(scenario, {}).get(sdrl, []), "steps")
        if curve is None:
            continue
        first, last = float(curve[0]), float(curve[-1])
        verdicts.append(Verdict("held" if last < first else "did not hold",
                                f"{scenario} {sdrl} steps/episode: first bin {first:.1f}, "
                                f"last {last:.1f}"))
    return combine(verdicts)


CLAIMS = (
    Claim("R1", "SDRL converges fastest", fastest),
    Claim("R2", "SDRL converges most stably", most_stable),
    Claim("R3", "SDRL has the highest average reward", highest_reward),
    Claim("R4", "PPO converges, more slowly than SDRL (dynamic)", ppo_slower),
    Claim("R5", "GAIL does not converge in the dynamic scenario", gail_no_dynamic),
    Claim("R6", "GAIL starts high, then degrades", gail_degrades),
    Claim("R7", "SAC fails the task", sac_fails),
    Claim("R8", "BC has the poorest completion rate", bc_poorest),
    Claim("R9", "GAIL and BC collide most", gail_bc_collide_most),
    Claim("R10", "complex-fixed: SDRL best and fastest, GAIL poorest completion",
          complex_ranking),
    Claim("R11", "PPO eventually reaches 100% completion on complex-fixed",
          ppo_complete_complex),
    Claim("R12", "steps per episode fall as SDRL trains", steps_fall),
)
"""The claims of the paper's Section 3, in its order."""


def claims_table(results: Results) -> list[str]:
    """Markdown rows: each claim with its verdict for ``sdrl`` and for ``sdrl+bc``."""
    lines = ["| | claim (paper, Section 3) | sdrl (Algorithm 1) | sdrl+bc (warm start) |",
             "| --- | --- | --- | --- |"]
    for claim in CLAIMS:
        cells = []
        for sdrl in ("sdrl", "sdrl+bc"):
            verdict = claim.judge(results, sdrl)
            cells.append(f"**{verdict.status}**" + (f": {verdict.evidence}"
                                                    if verdict.evidence else ""))
        lines.append(f"| {claim.key} | {claim.text} | {cells[0]} | {cells[1]} |")
    return lines
