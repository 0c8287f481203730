"""The paper's claims are judged from run data, for sdrl and sdrl+bc separately."""

from __future__ import annotations

from sdrl.reporting.claims import (
    CLAIMS,
    NOT_RUN,
    RunData,
    Score,
    Verdict,
    claims_table,
    combine,
    mean_reach,
    ranked,
    stability,
    standing,
)
from sdrl.reporting.results import across_rows, evaluation_rows, headline, spread, tables

CLAIM = {claim.key: claim for claim in CLAIMS}


def run(completions: list[float], seed: int = 1, steps_per_episode: float = 100.0,
        collisions: float = 0.0, eval_completion: float = 1.0,
        returns: list[float] | None = None) -> RunData:
    """A run whose episodes end every 100 env steps with these completions."""
    metrics = [{"global_step": 100.0 * (i + 1), "completion_rate": c,
                "return": (returns or completions)[i], "steps": steps_per_episode - i * 0.1,
                "collisions": collisions} for i, c in enumerate(completions)]
    summary = {"seed": seed, "completion_rate": eval_completion, "return": 1.0, "steps": 10.0,
               "collisions_per_episode": collisions, "optimality_gap": 1.0,
               "fully_completed": float(eval_completion == 1.0), "episodes": 20,
               "global_step": metrics[-1]["global_step"]}
    return RunData(seed, summary, metrics)


def ramp(reach_at: int, episodes: int = 100) -> list[float]:
    """Completion 0 until episode ``reach_at``, then 1."""
    return [1.0 if i >= reach_at else 0.0 for i in range(episodes)]


def test_steps_to_target_count_a_seed_that_never_gets_there_with_its_budget() -> None:
    steps, reached = mean_reach([run(ramp(30)), run(ramp(1000, 100))])
    assert reached == 1
    # 18 of the last 20 episodes complete at episode 48 (step 4,800); the other seed: 10,000
    assert steps == (4800.0 + 10000.0) / 2


def test_stability_is_the_spread_after_first_reaching_the_target() -> None:
    steady = run(ramp(10))
    shaky = run([0.0] * 10 + [1.0] * 20 + [1.0, 0.5] * 35)  # reaches 0.9, then sags
    assert stability([steady]).value < 0.05 < stability([shaky]).value


def test_fastest_is_judged_on_equal_footing_per_column() -> None:
    results = {"dynamic": {
        "sdrl": [run(ramp(40))], "ppo": [run(ramp(20))],
        "sdrl+bc": [run(ramp(5))], "ppo+bc": [run(ramp(10))],
    }}
    assert CLAIM["R1"].judge(results, "sdrl").status == "did not hold"
    warm = CLAIM["R1"].judge(results, "sdrl+bc")
    assert warm.status == "held" and "ppo " not in warm.evidence.replace("ppo+bc", "")


def test_claims_about_baselines_read_their_own_runs() -> None:
    results = {"dynamic": {"sdrl": [run(ramp(10))], "gail": [run([0.5] * 100)],
                           "sac": [run([0.2] * 100, eval_completion=0.3)],
                           "bc": [run(ramp(5), eval_completion=0.1)]}}
    assert CLAIM["R5"].judge(results, "sdrl").status == "held"  # GAIL never reaches 0.9
    assert CLAIM["R7"].judge(results, "sdrl").status == "held"
    assert CLAIM["R8"].judge(results, "sdrl").status == "held"  # BC's eval is the lowest
    assert CLAIM["R11"].judge(results, "sdrl").status == "not run"  # no complex-fixed runs


def test_gail_degrading_needs_an_early_peak() -> None:
    falling = run([1.0] * 100, returns=[100.0 - i for i in range(100)])
    rising = run([1.0] * 100, returns=[float(i) for i in range(100)])
    for runs, status in (([falling], "held"), ([rising], "did not hold")):
        verdict = CLAIM["R6"].judge({"dynamic": {"gail": runs}}, "sdrl")
        assert verdict.status == status, verdict


def test_the_table_has_a_row_per_claim_and_both_columns() -> None:
    lines = claims_table({"dynamic": {"sdrl": [run(ramp(10))], "ppo": [run(ramp(20))]}})
    assert len(lines) == 2 + len(CLAIMS) >= 2 + 11
    r1 = next(line for line in lines if line.startswith("| R1 |"))
    cells = [c.strip() for c in r1.strip("|").split("|")]
    assert cells[2].startswith("**held**") and cells[3] == "**not run**"


# -- tie rules, not reached, and the claims as the paper states them -------------------------

def at_step(step: int, episodes: int = 100) -> list[float]:
    """Completions that first average 0.9 over the last 20 episodes at env step ``step``."""
    return ramp(step // 100 - 18, episodes)


def test_a_tie_is_symmetric_and_never_held() -> None:
    # 4,800 against 4,900 steps is within 5% whichever run leads: tied both ways.
    for sdrl_at, ppo_at in ((4800, 4900), (4900, 4800)):
        results = {"dynamic": {"sdrl": [run(at_step(sdrl_at))], "ppo": [run(at_step(ppo_at))]}}
        for claim in ("R1", "R4"):
            assert CLAIM[claim].judge(results, "sdrl").status == "tied", (claim, sdrl_at)
    # beyond the margin the leader decides
    ahead = {"dynamic": {"sdrl": [run(at_step(3000))], "ppo": [run(at_step(6000))]}}
    behind = {"dynamic": {"sdrl": [run(at_step(6000))], "ppo": [run(at_step(3000))]}}
    assert CLAIM["R1"].judge(ahead, "sdrl").status == "held"
    assert CLAIM["R1"].judge(behind, "sdrl").status == "did not hold"


def test_standing_ties_within_the_margin_of_the_larger_figure() -> None:
    assert standing(100.0, 104.0, lower=True) == standing(104.0, 100.0, lower=True) == "tied"
    assert standing(0.0, 0.0, lower=False) == "tied"
    assert standing(100.0, 110.0, lower=True) == "held"
    assert standing(110.0, 100.0, lower=True) == "did not hold"
    assert standing(None, None, lower=True) == "tied"
    assert standing(None, 1e9, lower=True) == "did not hold"
    assert standing(1e9, None, lower=True) == "held"


def test_ties_everywhere_are_tied_and_held_in_part_needs_a_clear_win() -> None:
    tied = Verdict("tied", "a")
    held, lost = Verdict("held", "b"), Verdict("did not hold", "c")
    assert combine([tied, tied]).status == "tied"
    assert combine([tied, lost]).status == "did not hold"  # a tie does not count toward held
    assert combine([held, tied]).status == "held in part"
    assert combine([held, lost]).status == "held in part"
    assert combine([held, held]).status == "held"
    assert combine([NOT_RUN]).status == "not run"


def test_held_in_part_across_scenarios_needs_sdrl_best_beyond_the_margin() -> None:
    close = {"sdrl": [run(at_step(4800))], "ppo": [run(at_step(4900))]}
    slow = {"sdrl": [run(at_step(6000))], "ppo": [run(at_step(3000))]}
    clear = {"sdrl": [run(at_step(3000))], "ppo": [run(at_step(6000))]}
    assert CLAIM["R1"].judge({"dynamic": close, "simple-fixed": slow}, "sdrl").status == (
        "did not hold")
    assert CLAIM["R1"].judge({"dynamic": clear, "simple-fixed": slow}, "sdrl").status == (
        "held in part")


def test_runs_that_never_reach_the_target_never_win() -> None:
    never = [0.5] * 100
    # everyone not reached: SDRL first in the dict, yet only tied (R1 and R2)
    results = {"dynamic": {"sdrl": [run(never)], "ppo": [run(never)], "sac": [run(never)]}}
    for claim in ("R1", "R2"):
        verdict = CLAIM[claim].judge(results, "sdrl")
        assert verdict.status == "tied" and "not reached" in verdict.evidence, verdict
    # SDRL not reached, a slow rival reached: the rival wins, even at its whole budget
    late = {"dynamic": {"sdrl": [run(never)], "ppo": [run(at_step(9900))]}}
    for claim in ("R1", "R2"):
        assert CLAIM[claim].judge(late, "sdrl").status == "did not hold", claim
    assert ranked({"a": Score(None, ""), "b": Score(1e9, "")}, lower=True) == ["b", "a"]


def test_r7_needs_sac_to_complete_no_episode_and_shows_the_fractions() -> None:
    def sac(fully: float, completions: list[float]) -> RunData:
        base = run(completions)
        return RunData(base.seed, {**base.summary, "fully_completed": fully}, base.metrics)

    failing = {"dynamic": {"sac": [sac(0.0, [0.4] * 50)] * 2}}
    verdict = CLAIM["R7"].judge(failing, "sdrl")
    assert verdict.status == "held" and "0%, 0% of its 20 evaluation" in verdict.evidence
    # completing a quarter of its evaluation episodes is not "no episode"
    some = {"dynamic": {"sac": [sac(0.25, [0.4] * 50), sac(0.0, [0.4] * 50)]}}
    verdict = CLAIM["R7"].judge(some, "sdrl")
    assert verdict.status == "did not hold" and "25%, 0%" in verdict.evidence, verdict
    # and so is one completed training episode
    trained = {"dynamic": {"sac": [sac(0.0, [0.4] * 49 + [1.0])]}}
    verdict = CLAIM["R7"].judge(trained, "sdrl")
    assert verdict.status == "did not hold" and "1/50 training" in verdict.evidence
    # the paper states it for the dynamic scenario only
    assert CLAIM["R7"].judge({"simple-fixed": failing["dynamic"]}, "sdrl") == NOT_RUN


def test_r9_everyone_at_zero_collisions_is_a_tie_not_a_win() -> None:
    def collide(gail: float, bc: float, sdrl: float, ppo: float) -> dict:
        return {"dynamic": {"gail": [run(ramp(5), collisions=gail)],
                            "bc": [run(ramp(5), collisions=bc)],
                            "sdrl": [run(ramp(5), collisions=sdrl)],
                            "ppo": [run(ramp(5), collisions=ppo)]}}

    assert CLAIM["R9"].judge(collide(0.0, 0.0, 0.0, 0.0), "sdrl").status == "tied"
    assert CLAIM["R9"].judge(collide(8.0, 4.0, 0.3, 0.3), "sdrl").status == "held"
    assert CLAIM["R9"].judge(collide(8.0, 0.3, 0.3, 0.3), "sdrl").status == "tied"
    assert CLAIM["R9"].judge(collide(8.0, 0.1, 0.3, 0.3), "sdrl").status == "did not hold"


def test_r10_ties_480_against_487_steps() -> None:
    results = {"complex-fixed": {
        "sdrl+bc": [run(at_step(4800))], "ppo+bc": [run(at_step(4870), eval_completion=0.99)],
        "gail": [run(at_step(60000, 700), eval_completion=0.89)],
    }}
    verdict = CLAIM["R10"].judge(results, "sdrl+bc")
    assert verdict.status == "tied", verdict
    assert "[tied] env steps to 0.9" in verdict.evidence
    assert "[held] gail poorest completion" in verdict.evidence
    faster = {"complex-fixed": {**results["complex-fixed"],
                                "sdrl+bc": [run(at_step(2400))],
                                "ppo+bc": [run(at_step(4870), eval_completion=0.8)]}}
    assert CLAIM["R10"].judge(faster, "sdrl+bc").status == "did not hold"  # GAIL not poorest


def test_every_claim_ties_on_identical_runs() -> None:
    # The same figures for SDRL and its rivals can never be held for SDRL.
    same = run(at_step(3000))
    labels = ("sdrl", "ppo", "gail", "bc", "sac", "sdrl+bc", "ppo+bc")
    results = {s: {label: [same] for label in labels}
               for s in ("dynamic", "simple-fixed", "complex-fixed")}
    for claim in ("R1", "R2", "R3", "R4", "R10"):
        for sdrl in ("sdrl", "sdrl+bc"):
            assert CLAIM[claim].judge(results, sdrl).status == "tied", (claim, sdrl)


def test_the_evaluation_table_uses_the_sample_deviation_and_counts_missing_seeds() -> None:
    assert spread([1.0, 2.0, 3.0]) == "2.00 ± 1.00"  # ddof=1; the population's would be 0.82
    assert spread([1.15], runs=3) == "1.15 (1/3 seeds)"
    assert spread([1.0, 2.0], runs=3) == "1.50 ± 0.71 (2/3 seeds)"
    assert spread([], runs=3) == "n/a"
    runs = [run(ramp(10), seed=k) for k in (1, 2, 3)]
    runs[2] = RunData(3, {**runs[2].summary, "optimality_gap": None}, runs[2].metrics)
    rows = evaluation_rows({"dynamic": {"sdrl": runs}})
    cells = [c.strip() for c in rows[2].strip("|").split("|")]
    assert cells[2] == "3" and cells[9] == "1.00 ± 0.00 (2/3 seeds)", cells


def test_the_tables_give_the_iqm_over_seeds_beside_the_mean() -> None:
    # Completions 0, 0.5, 0.6, 0.7, 1 over five seeds: the mean 0.56, the IQM 0.6.
    runs = [run(ramp(10), seed=k, eval_completion=c)
            for k, c in enumerate((0.0, 0.5, 0.6, 0.7, 1.0), 1)]
    cells = [c.strip() for c in evaluation_rows({"dynamic": {"sdrl": runs}})[2].strip("|")
             .split("|")]
    assert cells[4] == "0.56 ± 0.36" and cells[5].startswith("0.60 ["), cells
    # Across scenarios the seeds are resampled within each one: two scenarios whose seeds
    # agree give a zero-width interval (pooled 0.5, 0.5, 1, 1, 1: the IQM of the middle
    # three); the gap counts the runs that have one.
    full = run(ramp(10), seed=3)
    lone = RunData(3, {**full.summary, "optimality_gap": None}, full.metrics)
    results = {"dynamic": {"sdrl": [run(ramp(10), seed=k, eval_completion=0.5)
                                    for k in (1, 2)]},
               "simple-fixed": {"sdrl": [run(ramp(10), seed=k) for k in (1, 2)] + [lone],
                                "ppo": [run(ramp(10))]}}
    rows = across_rows(results)
    assert rows[2] == ("| sdrl | 2 | 2-3 | 0.83 [0.83, 0.83] | 1.00 [1.00, 1.00] "
                       "(4/5 runs) |"), rows
    assert rows[3] == "| ppo | 1 | 1 | 1.00 | 1.00 |", rows  # one seed: no interval
    assert "Agarwal et al. 2021" in "".join(tables(results))


def test_the_pages_name_the_policy_they_score() -> None:
    results = {"dynamic": {"sdrl": [run(ramp(10))], "ppo": [run(ramp(20))]}}
    assert "final policy" in tables(results)[0] and "ddof=1" in tables(results)[0]
    lines = headline(results)
    assert "final policy" in lines[0]
    assert "| dynamic | 1.00 / 2,800 | 1.00 / 3,800 |" in lines
