"""The rliable-style aggregates: IQM against scipy's trimmed mean, the stratified bootstrap on
cases with a known answer."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import trim_mean

from sdrl.errors import SdrlError
from sdrl.reporting.aggregates import Interval, interval_cell, iqm, iqm_interval


@pytest.mark.parametrize("size", [1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 13, 40, 101])
def test_iqm_is_scipys_quarter_trimmed_mean(size: int) -> None:
    rng = np.random.default_rng(size)
    for _ in range(20):
        scores = rng.standard_normal(size) * rng.uniform(0.1, 100.0)
        assert iqm(scores) == pytest.approx(trim_mean(scores, 0.25), rel=1e-12, abs=1e-12)


def test_iqm_pools_tasks_and_ignores_the_outer_quarters() -> None:
    assert iqm([[1.0, 2.0], [3.0, 1000.0]]) == 2.5  # 1 and 1000 are cut
    assert iqm([0.0, 1.0, 2.0, 3.0, 4.0, -1e9, 1e9]) == 2.0  # 7 scores: one cut each end
    with pytest.raises(SdrlError, match="finite"):
        iqm([1.0, float("nan")])
    with pytest.raises(SdrlError, match="finite"):
        iqm([])


def test_equal_seeds_give_a_zero_width_interval() -> None:
    found = iqm_interval([[0.5] * 5, [0.9] * 5, [0.7] * 5])
    assert found is not None
    assert found.low == found.iqm == found.high == pytest.approx(0.7)
    assert (found.seeds, found.tasks, found.scores) == (5, 3, 15)


def test_the_bootstrap_resamples_within_each_task() -> None:
    # Tasks far apart: a resample that mixed seeds across tasks could pool six of one task;
    # within tasks every resample keeps three of each, so the IQM never leaves the middle.
    found = iqm_interval([[0.0, 0.1, 0.2], [10.0, 10.1, 10.2]], resamples=500)
    assert found is not None
    assert 0.0 < found.low <= found.iqm <= found.high < 10.2
    assert found.high - found.low < 10.0


def test_the_interval_covers_a_known_mean_about_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(7)
    trials, covered = 300, 0
    for k in range(trials):
        # symmetric scores, so the IQM's target is the mean 1.0
        scores = rng.normal(1.0, 0.5, size=(3, 10))
        found = iqm_interval(list(scores), resamples=400, seed=k)
        assert found is not None
        covered += found.low <= 1.0 <= found.high
    assert 0.88 <= covered / trials <= 0.99, covered


def test_intervals_are_reproducible_and_skip_empty_tasks() -> None:
    scores = [[0.1, 0.5, 0.9], [], [0.3, 0.4]]
    first, again = iqm_interval(scores), iqm_interval(scores)
    assert first == again and first is not None and first.tasks == 2
    assert iqm_interval([[], []]) is None
    with pytest.raises(SdrlError, match="resamples"):
        iqm_interval(scores, resamples=0)


def test_cells_show_the_interval_only_over_several_seeds() -> None:
    assert interval_cell(Interval(0.5, 0.25, 0.75, 3, 2, 6), 2) == "0.50 [0.25, 0.75]"
    assert interval_cell(Interval(0.5, 0.5, 0.5, 1, 2, 2), 2) == "0.50"
    assert interval_cell(None, 2) == "-"
    assert Interval(0.5, 0.5, 0.5, 1, 2, 2).as_value() == {"mean": 0.5, "ci95": None}
