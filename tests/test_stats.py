"""services/stats.py on cases counted by hand, against an independent implementation
(scipy's), and by simulation: each interval covers the truth about as often as it says."""
import itertools
import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from services import stats


# --- A group's mean: Student's t interval ---------------------------------------------------------
@pytest.mark.parametrize("df", [1, 2, 3, 4, 5, 9, 19, 30])
def test_the_t_distribution_in_closed_form_is_scipys(df):
    for t in (-4.0, -1.3, 0.0, 0.7, 2.5):
        assert stats.t_cdf(t, df) == pytest.approx(scipy_stats.t.cdf(t, df), abs=1e-12)
    assert stats.t_quantile(0.975, df) == pytest.approx(scipy_stats.t.ppf(0.975, df), rel=1e-9)


def test_the_t_interval_of_three_seeds_by_hand():
    # Mean 2, sd 1, t(0.975, 2) = 4.303: 2 ± 4.303 / √3.
    low, high = stats.t_interval([1.0, 2.0, 3.0])
    assert (low, high) == pytest.approx((2 - 4.302653 / math.sqrt(3), 2 + 4.302653 / math.sqrt(3)))
    assert stats.t_interval([2.0]) is None                     # no spread at n = 1
    assert stats.t_interval([1.0, 1.0]) == (1.0, 1.0)


def test_the_t_interval_covers_the_mean_of_five_normal_seeds_95_times_in_100():
    rng = np.random.default_rng(3)
    hits = [low <= 2.0 <= high for low, high in
            (stats.t_interval(rng.normal(2.0, 0.5, 5)) for _ in range(4000))]
    assert np.mean(hits) == pytest.approx(0.95, abs=0.012)     # 3 binomial sd of 4000 draws


# --- P(X > Y) and Newcombe's interval ------------------------------------------------------------
def test_probability_of_improvement_counts_the_pairs_a_run_of_x_wins_ties_half():
    # Pairs (1, 2) (1, 3) (2, 2) (2, 3): X wins none, ties one: 0.5 / 4.
    assert stats.probability_of_improvement([1, 2], [2, 3]) == 0.125
    assert stats.probability_of_improvement([5, 6], [1, 2]) == 1.0
    assert stats.probability_of_improvement([1, 2, 3], [1, 2, 3]) == 0.5
    x, y = [0.3, 2.0, 1.1], [0.9, 1.5]
    assert stats.probability_of_improvement(x, y) + stats.probability_of_improvement(y, x) == 1.0


def newcombe_variance(theta, n, m):
    half_n = (n + m) / 2
    return theta * (1 - theta) / (n * m) * (1 + (half_n - 1) * ((1 - theta) / (2 - theta)
                                                                + theta / (1 + theta)))


def test_newcombes_interval_does_not_collapse_when_the_groups_part_completely():
    # θ̂ = 1 at 2 against 2: the upper end is 1, the lower end solves (1 − θ)² = z² V(θ).
    low, high = stats.newcombe_interval([5, 6], [1, 2])
    assert high == 1.0 and 0.3 < low < 0.5
    assert (1 - low) ** 2 == pytest.approx(stats.Z_95 ** 2 * newcombe_variance(low, 2, 2))
    # More seeds, narrower, still short of 1 at the bottom: at 10 against 10, above 0.8.
    low10, _ = stats.newcombe_interval(range(10, 20), range(10))
    assert low < low10 < 1.0 and low10 > 0.8


def test_newcombes_interval_is_one_interval_whatever_the_order_of_the_groups():
    rng = np.random.default_rng(4)
    x, y = rng.normal(0.5, 1, 7), rng.normal(0, 1, 5)
    low, high = stats.newcombe_interval(x, y)
    assert low < stats.probability_of_improvement(x, y) < high
    assert stats.newcombe_interval(y, x) == pytest.approx((1 - high, 1 - low), abs=1e-12)
    for end in (low, high):
        gap = (stats.probability_of_improvement(x, y) - end) ** 2
        assert gap == pytest.approx(stats.Z_95 ** 2 * newcombe_variance(end, 7, 5))


@pytest.mark.parametrize("n", [5, 10])
@pytest.mark.parametrize("shift", [0.0, 1.0, 2.5])
def test_newcombes_interval_covers_p_of_improvement_about_95_times_in_100(n, shift):
    # X ~ N(shift, 1), Y ~ N(0, 1): P(X > Y) = Φ(shift / √2), up to 0.96 at shift 2.5.
    truth = 0.5 * (1 + math.erf(shift / 2))
    rng = np.random.default_rng(5)
    hits = [low <= truth <= high for low, high in
            (stats.newcombe_interval(rng.normal(shift, 1, n), rng.normal(0, 1, n))
             for _ in range(2000))]
    assert np.mean(hits) == pytest.approx(0.95, abs=0.017)     # 3.5 binomial sd of 2000


def test_newcombes_interval_covers_goal_rates_with_their_ties():
    # Goal rates of 10 episodes, as Fig. 5b's policies: many ties. X ~ B(10, 0.6) / 10,
    # Y ~ B(10, 0.4) / 10, P(X > Y) + ½ P(X = Y) summed over the two binomials exactly.
    k = np.arange(11)
    px = np.array([math.comb(10, i) * 0.6 ** i * 0.4 ** (10 - i) for i in k])
    py = px[::-1]
    truth = sum(px[i] * py[j] * (1.0 if i > j else 0.5 if i == j else 0.0)
                for i in k for j in k)
    rng = np.random.default_rng(6)
    hits = [low <= truth <= high for low, high in
            (stats.newcombe_interval(rng.binomial(10, 0.6, 10) / 10, rng.binomial(10, 0.4, 10) / 10)
             for _ in range(2000))]
    assert np.mean(hits) == pytest.approx(0.95, abs=0.02)


# --- Exact tests of two groups ---------------------------------------------------------------------
def test_the_exact_test_of_three_seeds_against_three_cannot_go_below_a_tenth():
    # C(6, 3) = 20 splits; the observed one and its mirror are the only two as extreme.
    assert stats.means_test([1, 2, 3], [4, 5, 6]) == (-3.0, pytest.approx(2 / 20))
    assert stats.smallest_p(3, 3) == pytest.approx(0.1)
    assert stats.smallest_p(5, 5) == pytest.approx(2 / 252)
    assert stats.smallest_p(10, 10) == pytest.approx(2 / 184_756)
    assert stats.means_test(range(10, 20), range(10)) == (10.0, pytest.approx(2 / 184_756))
    assert stats.means_test([1, 2, 3], [1, 2, 3]).p == 1.0       # no difference at all


def test_the_means_test_of_a_small_case_counted_by_hand():
    # x = (0, 3), y = (1, 2): difference 0; every split is at least as far: p = 1.
    assert stats.means_test([0, 3], [1, 2]) == (0.0, 1.0)
    # x = (0, 1), y = (2, 4): observed 0.5 - 3 = -2.5. Splits of {0, 1, 2, 4} by the pair
    # taken as x: (0,1) 2.5, (0,2) 1.5, (0,4) 0.5, (1,2) 0.5, (1,4) 1.5, (2,4) 2.5: 2 of 6.
    assert stats.means_test([0, 1], [2, 4]) == (-2.5, pytest.approx(2 / 6))


@pytest.mark.parametrize("n, m", [(5, 5), (4, 6), (3, 7)])
def test_the_means_test_is_scipys_exact_permutation_test(n, m):
    rng = np.random.default_rng(n * 10 + m)
    x, y = rng.normal(0.8, 1, n), rng.normal(0, 1, m)
    # Two-sided as |difference| at least the observed: scipy's one-sided test of |d|.
    theirs = scipy_stats.permutation_test(
        (x, y), lambda a, b, axis: np.abs(a.mean(axis=axis) - b.mean(axis=axis)),
        permutation_type="independent", n_resamples=np.inf, alternative="greater", vectorized=True)
    ours = stats.means_test(x, y)
    assert ours.p == pytest.approx(theirs.pvalue, abs=1e-12)
    assert ours.difference == pytest.approx(x.mean() - y.mean())


def test_the_one_sided_means_test_counts_one_tail_by_hand():
    # The splits of {0, 1, 2, 4} above: -2.5, -1.5, 0.5, -0.5, 1.5, 2.5. At most the
    # observed -2.5: the observed split alone; at least it: all six.
    assert stats.means_test([0, 1], [2, 4], side=-1) == (-2.5, pytest.approx(1 / 6))
    assert stats.means_test([0, 1], [2, 4], side=+1) == (-2.5, 1.0)


@pytest.mark.parametrize("side, alternative", [(+1, "greater"), (-1, "less")])
def test_the_one_sided_means_test_is_scipys(side, alternative):
    rng = np.random.default_rng(3)
    x, y = rng.normal(0.3, 1, 10), rng.normal(0, 1, 5)
    theirs = scipy_stats.permutation_test(
        (x, y), lambda a, b, axis: a.mean(axis=axis) - b.mean(axis=axis),
        permutation_type="independent", n_resamples=np.inf, alternative=alternative,
        vectorized=True)
    assert stats.means_test(x, y, side).p == pytest.approx(theirs.pvalue, abs=1e-12)


def test_equivalence_takes_the_larger_of_two_shifted_one_sided_tests_by_hand():
    # x + 0.1 = (0.1, 1.1) against (0, 1): observed 0.1; of the six splits of
    # {0.1, 1.1, 0, 1} two are at least 0.1 (the observed, and (1.1, 1) at 1.0): 2/6.
    # x − 0.1 = (−0.1, 0.9) against (0, 1): observed −0.1, two at most it: 2/6.
    assert stats.equivalence_test([0, 1], [0, 1], 0.1) == (0.0, pytest.approx(2 / 6))
    # Far inside a wide margin: each tail is the observed split alone, the smallest p.
    assert stats.equivalence_test([0, 1], [0, 1], 10) == (0.0, pytest.approx(1 / 6))
    # A difference larger than the margin is never level.
    assert stats.equivalence_test([5, 6], [0, 1], 1).p == 1.0


def test_equivalence_says_level_at_most_5_times_in_100_when_the_groups_lie_delta_apart():
    # Its size: at a true difference of exactly δ the null holds, and "level" (p ≤ 0.05)
    # must be rare; at a true difference of 0 and a margin of a standard deviation it is
    # common at 10 runs against 5.
    rng = np.random.default_rng(11)
    at_margin = [stats.equivalence_test(rng.normal(1.0, 1, 10), rng.normal(0, 1, 5), 1.0).p <= 0.05
                 for _ in range(400)]
    assert np.mean(at_margin) <= 0.05 + 0.02
    level = [stats.equivalence_test(rng.normal(0, 0.3, 10), rng.normal(0, 0.3, 5), 0.5).p <= 0.05
             for _ in range(200)]
    assert np.mean(level) > 0.5


def test_midranks_share_a_tie_and_rank_never_last():
    assert list(stats.midranks([3, 1, math.inf, 1, math.inf])) == [3, 1.5, 4.5, 1.5, 4.5]


def test_the_rank_test_of_a_censored_first_step_counted_by_hand():
    # x reached the top at 1000 and 2000 steps, y never: ranks 1, 2 against 3.5, 3.5.
    # Of the 6 splits only the observed one and its mirror are as far apart: 2 of 6.
    # Its difference is that of the mean ranks, negative: x earlier.
    assert stats.rank_test([1000, 2000], [math.inf, math.inf]) == (-2.0, pytest.approx(2 / 6))
    # Ranks alone count: how much earlier does not.
    assert stats.rank_test([1, 2], [3, 1e9]) == stats.rank_test([1, 2], [3, 4])


def test_the_rank_test_is_scipys_permutation_test_of_the_mann_whitney_u():
    rng = np.random.default_rng(7)
    x = rng.choice([500.0, 1000.0, 2000.0, math.inf], 5)
    y = rng.choice([2000.0, 4000.0, math.inf], 5)
    n, m = len(x), len(y)

    def far_from_even(a, b):              # |U − n m / 2|, U by scipy's own ranking
        return abs(scipy_stats.mannwhitneyu(a, b).statistic - n * m / 2)
    theirs = scipy_stats.permutation_test((x, y), far_from_even, permutation_type="independent",
                                          n_resamples=np.inf, alternative="greater")
    assert stats.rank_test(x, y).p == pytest.approx(theirs.pvalue, abs=1e-12)


def test_each_runs_distance_from_its_groups_median_curve_by_hand():
    # Three runs, one validation: median 1; distances 1, 0, 4.
    assert list(stats.median_distances([[0.0], [1.0], [5.0]])) == [1.0, 0.0, 4.0]
    # Averaged over the validations: runs that cross count at every validation.
    assert list(stats.median_distances([[0, 2], [2, 0]])) == [1.0, 1.0]
    # Its median, from one sort, is np.median's to the bit, of an odd and an even count.
    rng = np.random.default_rng(11)
    for runs in (rng.normal(size=(7, 5)), rng.normal(size=(3, 10, 5))):
        assert np.array_equal(stats.median_distances(runs), np.abs(
            runs - np.median(runs, axis=-2, keepdims=True)).mean(axis=-1))


def test_the_distance_test_recomputes_the_medians_in_every_split():
    # a: runs at 0 and 2 everywhere, each 1 from their median; b: both at 1, distance 0.
    # Of the 6 splits into pairs, the 2 that keep {0, 2} together differ by 1; the 4
    # others pair a 1 with a 0 or a 2, whose median lies halfway: both groups at 0.5.
    a, b = [[0, 0, 0], [2, 2, 2]], [[1, 1, 1], [1, 1, 1]]
    assert stats.distance_test(a, b) == (1.0, pytest.approx(2 / 6))


def test_the_distance_test_is_a_plain_count_over_every_split():
    rng = np.random.default_rng(8)
    a, b = rng.normal(0, 2, (4, 6)), rng.normal(0, 1, (4, 6))
    pooled = np.concatenate([a, b])

    def spread_gap(split):
        rest = [i for i in range(8) if i not in split]
        return np.mean([np.mean(np.abs(pooled[i] - np.median(pooled[list(split)], axis=0)))
                        for i in split]) - np.mean(
            [np.mean(np.abs(pooled[i] - np.median(pooled[rest], axis=0))) for i in rest])
    gaps = [spread_gap(split) for split in itertools.combinations(range(8), 4)]
    observed = spread_gap((0, 1, 2, 3))
    ours = stats.distance_test(a, b)
    assert ours.difference == pytest.approx(observed)
    assert ours.p == pytest.approx(np.mean(np.abs(gaps) >= abs(observed) - 1e-12))


# --- Tests across k > 2 groups -------------------------------------------------------------------
def test_the_f_statistic_is_scipys_one_way_anova_and_its_p_is_close_to_scipys():
    rng = np.random.default_rng(9)
    groups = [rng.normal(0.3 * i, 1, 5) for i in range(5)]
    ours = stats.f_test(groups)
    assert ours.difference == pytest.approx(scipy_stats.f_oneway(*groups).statistic)
    theirs = scipy_stats.permutation_test(
        groups, lambda *g, axis: scipy_stats.f_oneway(*g, axis=axis).statistic,
        permutation_type="independent", n_resamples=20_000, alternative="greater", rng=1,
        vectorized=True)
    assert ours.p == pytest.approx(theirs.pvalue, abs=0.01)       # two Monte Carlo estimates
    assert stats.f_test(groups) == ours                            # from generator seed 0


def test_groups_wholly_apart_give_the_smallest_p_a_relabeling_test_can():
    groups = [np.arange(5) + 10 * i for i in range(5)]
    assert stats.f_test(groups).p == 1 / (1 + stats.RELABELINGS)
    assert stats.order_test(groups[::-1]).p == 1 / (1 + stats.RELABELINGS)


def test_the_jonckheere_statistic_counts_pairs_in_the_claimed_order_by_hand():
    # Order (3, 4) > (1, 2) > (0): every pair in order, 4 + 2 + 2 = 8, centred on 8 / 2.
    values, sizes = np.array([3.0, 4.0, 1.0, 2.0, 0.0]), [2, 2, 1]
    assert stats.jonckheere(values, sizes) == 4.0
    assert stats.jonckheere(values[::-1], sizes[::-1]) == -4.0
    # A tie between groups counts half: (1) > (1) > (0): 0.5 + 1 + 1 - 1.5.
    assert stats.jonckheere(np.array([1.0, 1.0, 0.0]), [1, 1, 1]) == 1.0


def test_the_order_test_has_a_direction_and_no_order_gives_a_large_p():
    rng = np.random.default_rng(10)
    falling = [rng.normal(1 - i, 0.3, 5) for i in range(3)]
    assert stats.order_test(falling).difference > 0 and stats.order_test(falling).p < 0.001
    assert stats.order_test(falling[::-1]).difference < 0
    level = [rng.normal(0, 1, 5) for _ in range(3)]
    assert stats.order_test(level).p > 0.05


# --- A claim's test and the family's -------------------------------------------------------------
def test_a_claim_of_several_comparisons_holds_only_if_each_does():
    assert stats.intersection_union([(True, 0.01), (True, 0.03)]) == (0.03, True)
    # One goes against: the smallest of those against, times the 2 comparisons.
    assert stats.intersection_union([(True, 0.01), (False, 0.02)]) == (0.04, False)
    assert stats.intersection_union([(False, 0.3), (False, 0.8)]) == (0.6, False)
    assert stats.intersection_union([(False, 0.9), (True, 0.0)]) == (1.0, False)


def test_holms_adjustment_by_hand():
    # Sorted 0.01, 0.03, 0.04, 0.2 times 4, 3, 2, 1: 0.04, 0.09, 0.08 → 0.09, 0.2.
    assert list(stats.holm([0.01, 0.04, 0.03, 0.2])) == pytest.approx([0.04, 0.09, 0.09, 0.2])
    # 14 claims at the smallest p of 5 seeds against 5: none survives.
    assert stats.holm([stats.smallest_p(5, 5)] * 14).min() > 0.05
    assert stats.holm([stats.smallest_p(10, 10)] * 14).max() < 0.05


def test_benjamini_hochberg_is_scipys():
    ps = [0.001, 0.2, 0.03, 0.04, 0.008, 0.6, 0.041]
    assert list(stats.benjamini_hochberg(ps)) == pytest.approx(
        list(scipy_stats.false_discovery_control(ps, method="bh")))


def test_a_verdict_needs_the_adjusted_p_and_takes_its_direction():
    assert stats.ruling(0.01, True, 10) == "holds"
    assert stats.ruling(0.01, False, 10) == "does not hold"
    assert stats.ruling(0.2, False, 5) == "not settled at n = 5"


# --- What a run is summed up by -------------------------------------------------------------------
def test_a_run_is_judged_on_its_budget_alone():
    rows = [{"step": s, "eval_return": r} for s, r in
            ((500, 1.0), (1000, 3.1), (1500, 2.0), (2000, 3.0), (2500, 3.5))]
    got = stats.run_statistics(rows, budget=2000, start=1000)
    assert got == {"mean": pytest.approx((3.1 + 2.0 + 3.0) / 3), "share": 0.5, "first": 1000.0}
    never = stats.run_statistics(rows[:1], budget=2000, start=0)
    assert never["first"] == math.inf and never["share"] == 0.0
    assert stats.window_mean(rows, 1500, 2000) == 2.5


def test_the_interquartile_mean_drops_a_quarter_from_each_end():
    assert stats.iqm([1, 2, 3, 4, 100]) == 3.0        # one cut from each end of five
    assert stats.iqm([0, 1, 2, 3, 4, 5, 6, 7]) == 3.5  # two of eight
    assert stats.iqm([1, 2, 6]) == 3.0                # under four: the mean
