"""The paper's claims are judged from run data, for sdrl and sdrl+bc separately."""

from __future__ import annotations

from sdrl.reporting.claims import CLAIMS, RunData, claims_table, mean_reach, stability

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
    assert stability([steady]) < 0.05 < stability([shaky]) < float("inf")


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
