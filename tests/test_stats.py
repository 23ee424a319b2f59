"""services/stats.py on cases whose answers are known by hand (docs/results/plan.md)."""
import math

import numpy as np
import pytest

from services import stats


def test_probability_of_improvement_counts_the_pairs_a_run_of_x_wins_ties_half():
    # Pairs (1, 2) (1, 3) (2, 2) (2, 3): X wins none, ties one: 0.5 / 4.
    assert stats.probability_of_improvement([1, 2], [2, 3]) == 0.125
    assert stats.probability_of_improvement([5, 6], [1, 2]) == 1.0
    assert stats.probability_of_improvement([1, 2, 3], [1, 2, 3]) == 0.5
    x, y = [0.3, 2.0, 1.1], [0.9, 1.5]
    assert stats.probability_of_improvement(x, y) + stats.probability_of_improvement(y, x) == 1.0


def test_the_exact_permutation_test_of_three_seeds_against_three_cannot_go_below_a_tenth():
    # C(6, 3) = 20 splits; the observed one and its mirror are the only two as extreme.
    assert stats.permutation_p([1, 2, 3], [4, 5, 6]) == pytest.approx(2 / 20)
    assert stats.smallest_p(3, 3) == pytest.approx(0.1)
    assert stats.smallest_p(5, 5) == pytest.approx(2 / 252)
    assert stats.permutation_p([5, 6, 7, 8, 9], [0, 1, 2, 3, 4]) == pytest.approx(2 / 252)
    assert stats.permutation_p([1, 2, 3], [1, 2, 3]) == 1.0       # no difference at all


def test_the_permutation_p_of_a_small_case_counted_by_hand():
    # x = (0, 3), y = (1, 2): |mean diff| 0. All 6 splits are at least as far: p = 1.
    assert stats.permutation_p([0, 3], [1, 2]) == 1.0
    # x = (0, 1), y = (2, 4): observed |0.5 - 3| = 2.5. Splits of {0, 1, 2, 4} by the pair
    # taken as x: (0,1) 2.5, (0,2) 1.5, (0,4) 0.5, (1,2) 0.5, (1,4) 1.5, (2,4) 2.5: 2 of 6.
    assert stats.permutation_p([0, 1], [2, 4]) == pytest.approx(2 / 6)


def test_a_bootstrap_interval_over_seeds_lies_within_their_range_and_is_one_value_for_one():
    assert stats.bootstrap_interval([2.0]) == (2.0, 2.0)
    assert stats.bootstrap_interval([1.0, 1.0, 1.0]) == (1.0, 1.0)
    low, high = stats.bootstrap_interval([0.0, 1.0, 2.0])
    assert 0.0 <= low < 1.0 < high <= 2.0
    assert stats.bootstrap_interval([0.0, 1.0, 2.0]) == (low, high)   # from a fixed seed


def test_the_bootstrap_interval_of_a_mean_narrows_as_seeds_are_added():
    rng = np.random.default_rng(1)
    widths = [np.subtract(*stats.bootstrap_interval(rng.normal(0, 1, n))[::-1])
              for n in (5, 50, 500)]
    assert widths[0] > widths[1] > widths[2]
    # About 2 × 1.96 / √n for a unit normal: 0.35 at n = 500, within sampling error.
    assert widths[2] == pytest.approx(2 * 1.96 / math.sqrt(500), rel=0.25)


def test_the_interval_of_p_of_improvement_is_one_point_when_the_groups_part_completely():
    # Every resample keeps X above Y: the bootstrap is sure, which is why the verdict also
    # asks the permutation test, which at 3 against 3 is not.
    assert stats.improvement_interval([4, 5, 6], [1, 2, 3]) == (1.0, 1.0)
    low, high = stats.improvement_interval([1, 3, 5], [2, 4, 6])
    assert low < 0.5 < high


def test_the_interquartile_mean_drops_a_quarter_from_each_end():
    assert stats.iqm([1, 2, 3, 4, 100]) == 3.0        # one cut from each end of five
    assert stats.iqm([0, 1, 2, 3, 4, 5, 6, 7]) == 3.5  # two of eight
    assert stats.iqm([1, 2, 6]) == 3.0                # under four: the mean


def test_seeds_to_settle_follow_the_normal_approximation():
    # x = (0, 2), y = (1, 3): difference 1, pooled sd √2, d = 1/√2:
    # n = 2 (1.96 + 0.8416)² · 2 = 31.4, so 32 per group.
    assert stats.seeds_to_settle([0, 2], [1, 3]) == 32
    assert stats.seeds_to_settle([0, 0.1, 0.2], [10, 10.1, 10.2]) == 4   # an exact test's least
    assert stats.seeds_to_settle([1, 2], [1, 2]) is None
    assert stats.seeds_to_settle([1], [2, 3]) is None
    # Equal means that float sums give in their last bits are equal: nothing to settle.
    assert np.mean([0.275, 0.075, 0.1]) != np.mean([0.1, 0.125, 0.225])
    assert stats.seeds_to_settle([0.275, 0.075, 0.1], [0.1, 0.125, 0.225]) is None


def test_a_verdict_needs_both_the_interval_and_the_permutation_test():
    assert stats.verdict([5, 6, 7, 8, 9], [0, 1, 2, 3, 4], ("a", "b")).said == "a ahead"
    assert stats.verdict([0, 1, 2, 3, 4], [5, 6, 7, 8, 9], ("a", "b")).said == "b ahead"
    # What it rests on: every resample keeps 4-6 above 1-3, but 3 seeds against 3 cannot
    # give a p under 0.10, so the interval alone does not settle it.
    assert stats.verdict([4, 5, 6], [1, 2, 3]) == ((1.0, 1.0), pytest.approx(2 / 20),
                                                   "not settled at n = 3, 3")
    assert stats.verdict([1, 5, 2, 8, 3], [4, 2, 6, 1, 7]).said == "not settled at n = 5, 5"


def test_a_run_is_judged_on_its_budget_alone():
    rows = [{"step": s, "eval_return": r} for s, r in
            ((500, 1.0), (1000, 3.1), (1500, 2.0), (2000, 3.0), (2500, 3.5))]
    got = stats.run_statistics(rows, budget=2000, start=1000)
    assert got == {"mean": pytest.approx((3.1 + 2.0 + 3.0) / 3), "share": 0.5, "first": 1000.0}
    never = stats.run_statistics(rows[:1], budget=2000, start=0)
    assert never["first"] == math.inf and never["share"] == 0.0


def test_the_spread_over_seeds_and_its_permutation_test_counted_by_hand():
    # Two groups of two runs, three validations each. a: runs at 0 and 2 everywhere, sd √2;
    # b: both at 1, sd 0. Of the 6 splits of the 4 runs into two pairs, the 2 that keep
    # {0, 2} together differ by √2; the 4 others pair a 1 with each, spreads equal: p = 2/6.
    a, b = [[0, 0, 0], [2, 2, 2]], [[1, 1, 1], [1, 1, 1]]
    assert stats.spread_over_seeds(a) == pytest.approx(math.sqrt(2))
    assert stats.spread_over_seeds(b) == 0.0
    assert stats.spread_permutation_p(a, b) == pytest.approx(1 / 3)
    assert stats.spread_verdict(a, b).said == "not settled at n = 2, 2"
    # The sd is over the seeds at each validation, then averaged: runs that cross count.
    assert stats.spread_over_seeds([[0, 2], [2, 0]]) == pytest.approx(math.sqrt(2))


def test_the_bootstraps_spreads_in_one_array_are_each_resamples_spread():
    # spread_interval computes its 10,000 resamples' spreads at once; each must be exactly
    # what spread_over_seeds gives the resample, or the kept intervals would move.
    rng = np.random.default_rng(2)
    curves = rng.normal(2.5, 0.4, (5, 9))
    rows = [rng.integers(0, 5, 5) for _ in range(200)]
    assert list(stats.resampled_spreads(curves, rows)) == [
        stats.spread_over_seeds(curves[r]) for r in rows]


def test_a_band_three_times_wider_over_five_seeds_is_wider():
    rng = np.random.default_rng(1)
    wide, narrow = rng.normal(0, 3, (5, 40)), rng.normal(0, 1, (5, 40))
    assert stats.spread_permutation_p(wide, narrow) == pytest.approx(2 / 252)  # the least
    low, high = stats.spread_difference_interval(wide, narrow)
    assert 0 < low < stats.spread_over_seeds(wide) - stats.spread_over_seeds(narrow) < high
    assert stats.spread_verdict(wide, narrow, ("wide", "narrow")).said == "wide wider"
    assert stats.spread_verdict(narrow, wide, ("narrow", "wide")).said == "wide wider"
    low, high = stats.spread_interval(wide)
    assert low < stats.spread_over_seeds(wide) <= high
