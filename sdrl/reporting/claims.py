"""The paper's claims (its Section 3), each judged from run data.

A claim is judged twice: once with SDRL as the paper's Algorithm 1 alone (``sdrl``, against
the baselines without a warm start) and once with the behaviour-cloning warm start
(``sdrl+bc``, against ``ppo+bc``, and ``gail+bc`` where it ran). BC and SAC have no warm
start and appear in both; claims about GAIL itself read ``gail+bc`` in the second column
where it ran, else ``gail``. Definitions, over a run's ``metrics.csv`` (training episodes) and
``summary.json`` (the final evaluation of the final policy):

* **steps to 0.9**: the first env step at which the mean completion of the last
  ``WINDOW`` training episodes reaches 0.9 (:func:`sdrl.reporting.figures.steps_to_completion`),
  mean over seeds, a seed that never does counted with its whole budget. A run none of whose
  seeds reaches 0.9 is **not reached**.
* **stability**: the standard deviation of that rolling completion after a seed first
  reaches 0.9 (smaller is more stable), mean over the seeds that reach it; not reached when
  none does.
* speed and stability leave BC out: its env steps are a monitoring schedule (an epoch of
  cloning per slice of the budget), not samples it learns from.
* **average reward**: the mean return of all training episodes.

Verdicts: **held**, **held in part**, **tied**, **did not hold**, **not run**. Every
comparison of two figures has one tie rule (:func:`standing`): within :data:`TIE` of the
larger magnitude they are **tied**, whichever leads; a tie never counts toward held. A run
that is not reached ranks after every run that is, and ties with another that is not. Over
scenarios (:func:`combine`) a claim is held where it held in every one, held in part where
it held beyond the margin in at least one, tied where it tied in all. A claim of several
parts (:func:`conjunction`: R4, R9, R10) holds when every part holds and fails when any part
fails; otherwise it is tied. Counts against the paper's "none" or "all" (R5, R7 and R11's
seeds or episodes) are exact: one completed episode is not none.

R6 ("GAIL starts high, then degrades") compares the best binned return of the first half
of training with the last bin, tied within a tenth of the curve's range. R7 and R9 are
judged as the paper states them (Section 3.2, the dynamic scenario only): SAC "fails to
complete the cargo transportation task in any episode" (none of its training or evaluation
episodes collects all the cargo), and GAIL's and BC's collisions are larger than those of
SDRL and PPO, which "achieve low collision times".
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sdrl.reporting.figures import bin_curve, steps_to_completion
from warehouse.scenarios import PAPER_SCENARIOS

WINDOW = 20
"""Training episodes in the rolling completion mean (as ``sdrl.compare``)."""
TIE = 0.05
"""Relative margin: two figures within 5% of the larger magnitude are tied."""
DEGRADE = 0.1
"""R6's margin: a fall (or rise) of at most this fraction of the return curve's range is a
tie."""
SCENARIOS = PAPER_SCENARIOS
"""The paper's scenarios, the ones its claims are about."""

Status = Literal["held", "held in part", "tied", "did not hold", "not run"]
STATUSES: tuple[Status, ...] = ("held", "held in part", "tied", "did not hold", "not run")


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
    """A claim's status and the figures behind it."""

    status: Status
    evidence: str


@dataclass(frozen=True)
class Score:
    """A run label's figure (None: not reached) and how the evidence writes it."""

    value: float | None
    text: str


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and how the data decide it."""

    key: str
    text: str
    judge: Callable[[Results, str], Verdict]


NOT_RUN = Verdict("not run", "")


def standing(mine: float | None, other: float | None, lower: bool) -> Status:
    """``mine`` against ``other`` (``lower``: smaller is better): held when ahead by more than
    :data:`TIE`, did not hold when behind by more, tied within it. None is not reached: behind
    every figure, tied with another None."""
    if mine is None or other is None:
        return "tied" if mine is other else "did not hold" if mine is None else "held"
    lead = other - mine if lower else mine - other
    if abs(lead) <= TIE * max(abs(mine), abs(other)):
        return "tied"
    return "held" if lead > 0 else "did not hold"


def ranked(scores: Mapping[str, Score], lower: bool) -> list[str]:
    """Names best first, the not reached last."""
    def key(name: str) -> tuple[bool, float]:
        value = scores[name].value
        return (value is None, 0.0 if value is None else value if lower else -value)
    return sorted(scores, key=key)


def combine(verdicts: Sequence[Verdict]) -> Verdict:
    """One verdict over scenarios: held in all that ran, held in part where it held beyond the
    margin somewhere, tied where it tied everywhere, else did not hold."""
    ran = [v for v in verdicts if v.status != "not run"]
    if not ran:
        return NOT_RUN
    statuses = {v.status for v in ran}
    if statuses == {"held"}:
        status: Status = "held"
    elif statuses & {"held", "held in part"}:
        status = "held in part"
    else:
        status = "tied" if statuses == {"tied"} else "did not hold"
    if len(ran) == 1:
        return Verdict(status, ran[0].evidence)
    return Verdict(status, "; ".join(f"[{v.status}] {v.evidence}" for v in ran))


def conjunction(parts: Sequence[Status], evidence: str) -> Verdict:
    """A claim of several parts: held when all hold, did not hold when any fails, else tied."""
    if all(p == "held" for p in parts):
        return Verdict("held", evidence)
    return Verdict("did not hold" if "did not hold" in parts else "tied", evidence)


def peers(results: Results, scenario: str, sdrl: str) -> dict[str, Sequence[RunData]]:
    """The runs compared with ``sdrl`` on one footing: cold baselines with ``sdrl``, the
    warm-started ones (where run) with ``sdrl+bc``; bc and sac in both."""
    runs = results.get(scenario, {})
    suffix = "+bc" if sdrl.endswith("+bc") else ""
    return {name: runs[name] for name in (sdrl, "ppo" + suffix, "gail" + suffix, "bc", "sac")
            if runs.get(name)}


def gail_of(results: Results, scenario: str, sdrl: str) -> str:
    """The GAIL run a claim about GAIL reads beside ``sdrl``."""
    warm = sdrl.endswith("+bc") and results.get(scenario, {}).get("gail+bc")
    return "gail+bc" if warm else "gail"


def ppo_of(sdrl: str) -> str:
    """The PPO run compared with ``sdrl``."""
    return "ppo+bc" if sdrl.endswith("+bc") else "ppo"


def _fmt(value: float) -> str:
    return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.2f}"


def _seeds(done: int, runs: Sequence[RunData]) -> str:
    return f" ({done}/{len(runs)} seeds)" if done < len(runs) else ""


def _reach(run: RunData) -> float:
    hit = steps_to_completion(run.metrics, window=WINDOW)
    if hit is not None:
        return float(hit)
    return float(run.metrics[-1]["global_step"]) if run.metrics else float("inf")


def mean_reach(runs: Sequence[RunData]) -> tuple[float, int]:
    """Mean steps to 0.9 (budget for a seed that never gets there) and the seeds that do."""
    reached = sum(steps_to_completion(r.metrics, window=WINDOW) is not None for r in runs)
    return float(np.mean([_reach(r) for r in runs])), reached


def reach(runs: Sequence[RunData]) -> Score:
    """Steps to 0.9 as a :class:`Score` (not reached when no seed gets there)."""
    steps, reached = mean_reach(runs)
    if not reached:
        return Score(None, "not reached")
    return Score(steps, _fmt(steps) + _seeds(reached, runs))


def stability(runs: Sequence[RunData]) -> Score:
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
    if not spreads:
        return Score(None, "not reached")
    value = float(np.mean(spreads))
    return Score(value, f"{value:.3f}" + _seeds(len(spreads), runs))


def average_reward(runs: Sequence[RunData]) -> Score:
    """Mean return of all training episodes, mean over seeds (None: no episode)."""
    means = [np.mean([r["return"] for r in run.metrics]) for run in runs if run.metrics]
    if not means:
        return Score(None, "no episodes")
    return Score(float(np.mean(means)), _fmt(float(np.mean(means))))


def final(runs: Sequence[RunData], key: str) -> float:
    """Mean over seeds of an evaluation figure (``completion_rate``, ...)."""
    return float(np.mean([float(run.summary[key]) for run in runs]))


def evaluated(key: str) -> Callable[[Sequence[RunData]], Score]:
    """The :class:`Score` of the final evaluation's ``key``."""
    def score(runs: Sequence[RunData]) -> Score:
        value = final(runs, key)
        return Score(value, f"{value:.2f}")
    return score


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


def best_of(name: str, group: Mapping[str, Sequence[RunData]],
            score: Callable[[Sequence[RunData]], Score], lower: bool,
            what: str) -> Verdict:
    """Whether ``name`` is best of ``group`` on ``score``: its :func:`standing` against the
    best of the others."""
    scores = {n: score(runs) for n, runs in group.items()}
    order = ranked(scores, lower)
    rival = next(n for n in order if n != name)
    return Verdict(standing(scores[name].value, scores[rival].value, lower),
                   f"{what}: " + ", ".join(f"{n} {scores[n].text}" for n in order))


def _sdrl_best(results: Results, sdrl: str, score: Callable[[Sequence[RunData]], Score],
               lower: bool, what: str, learners_only: bool = False) -> Verdict:
    verdicts = []
    for scenario in SCENARIOS:
        group = peers(results, scenario, sdrl)
        if learners_only:
            group.pop("bc", None)
        if sdrl in group and len(group) >= 2:
            verdicts.append(best_of(sdrl, group, score, lower, f"{scenario} {what}"))
    return combine(verdicts)


def fastest(results: Results, sdrl: str) -> Verdict:
    return _sdrl_best(results, sdrl, reach, True, "env steps to 0.9", learners_only=True)


def most_stable(results: Results, sdrl: str) -> Verdict:
    return _sdrl_best(results, sdrl, stability, True, "spread after 0.9", learners_only=True)


def highest_reward(results: Results, sdrl: str) -> Verdict:
    return _sdrl_best(results, sdrl, average_reward, False, "average training return")


def ppo_slower(results: Results, sdrl: str) -> Verdict:
    group, ppo = peers(results, "dynamic", sdrl), ppo_of(sdrl)
    if sdrl not in group or ppo not in group:
        return NOT_RUN
    _, converged = mean_reach(group[ppo])
    p, s = reach(group[ppo]), reach(group[sdrl])
    parts: list[Status] = ["held" if converged == len(group[ppo]) else "did not hold",
                           standing(s.value, p.value, lower=True)]
    return conjunction(parts, f"dynamic env steps to 0.9: {ppo} {p.text} ({converged}/"
                              f"{len(group[ppo])} seeds reach it), {sdrl} {s.text}")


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
        margin = DEGRADE * float(np.nanmax(curve) - np.nanmin(curve))
        status: Status = ("tied" if abs(early - last) <= margin else
                          "held" if early > last else "did not hold")
        verdicts.append(Verdict(status, f"{scenario} {gail} return: best of first half "
                                        f"{_fmt(early)}, last {_fmt(last)} (tied within "
                                        f"{_fmt(margin)})"))
    return combine(verdicts)


def _completed(run: RunData) -> tuple[int, int]:
    """Training episodes that collected all the cargo, and the episodes."""
    return sum(r["completion_rate"] >= 1.0 - 1e-9 for r in run.metrics), len(run.metrics)


def sac_fails(results: Results, sdrl: str) -> Verdict:
    runs = results.get("dynamic", {}).get("sac")
    if not runs:
        return NOT_RUN
    evaluation = [float(run.summary["fully_completed"]) for run in runs]
    training = [_completed(run) for run in runs]
    none = not any(evaluation) and not any(done for done, _ in training)
    shares = ", ".join(f"{x:.0%}" for x in evaluation)
    train = ", ".join(f"{done}/{total}" for done, total in training)
    return Verdict("held" if none else "did not hold",
                   f"dynamic: sac collects all the cargo in {shares} of its "
                   f"{int(runs[0].summary['episodes'])} evaluation episodes per seed, and in "
                   f"{train} training episodes")


def bc_poorest(results: Results, sdrl: str) -> Verdict:
    verdicts = []
    for scenario in ("dynamic",):  # the paper's Figure 6, the dynamic scenario
        group = peers(results, scenario, sdrl)
        if "bc" in group and len(group) >= 2:
            verdicts.append(best_of("bc", group, evaluated("completion_rate"), True,
                                    f"{scenario} eval completion (lowest first)"))
    return combine(verdicts)


def gail_bc_collide_most(results: Results, sdrl: str) -> Verdict:
    runs = results.get("dynamic", {})
    gail, ppo = gail_of(results, "dynamic", sdrl), ppo_of(sdrl)
    if not all(runs.get(n) for n in (gail, "bc", sdrl, ppo)):
        return NOT_RUN
    collisions = {n: final(runs[n], "collisions_per_episode") for n in (gail, "bc", sdrl, ppo)}
    low = max(collisions[sdrl], collisions[ppo])
    parts = [standing(collisions[n], low, lower=False) for n in (gail, "bc")]
    return conjunction(parts, "dynamic eval collisions/episode: " + ", ".join(
        f"{n} {collisions[n]:.2f}" for n in (gail, "bc")) + " against " + ", ".join(
        f"{n} {collisions[n]:.2f}" for n in (sdrl, ppo)))


def complex_ranking(results: Results, sdrl: str) -> Verdict:
    gail, ppo = gail_of(results, "complex-fixed", sdrl), ppo_of(sdrl)
    runs = results.get("complex-fixed", {})
    if not all(runs.get(n) for n in (sdrl, gail, ppo)):
        return NOT_RUN
    group = {n: runs[n] for n in (sdrl, ppo, gail)}
    completion = best_of(sdrl, group, evaluated("completion_rate"), False, "eval completion")
    speed = best_of(sdrl, group, reach, True, "env steps to 0.9")
    poorest = best_of(gail, group, evaluated("completion_rate"), True,
                      f"{gail} poorest completion")
    parts = (completion, speed, poorest)
    return conjunction([p.status for p in parts], "complex-fixed " + "; ".join(
        f"[{p.status}] {p.evidence}" for p in parts))


def ppo_complete_complex(results: Results, sdrl: str) -> Verdict:
    ppo = ppo_of(sdrl)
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
    for scenario in SCENARIOS:
        curve = binned(results.get(scenario, {}).get(sdrl, []), "steps")
        if curve is None:
            continue
        first, last = float(curve[0]), float(curve[-1])
        verdicts.append(Verdict(standing(last, first, lower=True),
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
    Claim("R7", "SAC completes the task in no episode (dynamic)", sac_fails),
    Claim("R8", "BC has the poorest completion rate (dynamic)", bc_poorest),
    Claim("R9", "GAIL and BC collide more than SDRL and PPO (dynamic)", gail_bc_collide_most),
    Claim("R10", "complex-fixed: SDRL best and fastest, GAIL poorest completion",
          complex_ranking),
    Claim("R11", "PPO eventually reaches 100% completion on complex-fixed",
          ppo_complete_complex),
    Claim("R12", "steps per episode fall as SDRL trains", steps_fall),
)
"""The claims of the paper's Section 3, in its order."""


def verdicts(results: Results) -> dict[str, dict[str, Verdict]]:
    """Claim key to its verdict for ``sdrl`` and for ``sdrl+bc``."""
    return {claim.key: {sdrl: claim.judge(results, sdrl) for sdrl in ("sdrl", "sdrl+bc")}
            for claim in CLAIMS}


def claims_table(results: Results) -> list[str]:
    """Markdown rows: each claim with its verdict for ``sdrl`` and for ``sdrl+bc``."""
    lines = ["| | claim (paper, Section 3) | sdrl (Algorithm 1) | sdrl+bc (warm start) |",
             "| --- | --- | --- | --- |"]
    judged = verdicts(results)
    for claim in CLAIMS:
        cells = [f"**{v.status}**" + (f": {v.evidence}" if v.evidence else "")
                 for v in judged[claim.key].values()]
        lines.append(f"| {claim.key} | {claim.text} | {cells[0]} | {cells[1]} |")
    return lines
