"""Statistics over seeds: what a verdict on an algorithm rests on (docs/results/plan.md).

A training run is one sample of an algorithm; its validations and episodes are not
independent samples of it. So every interval here is over runs (seeds), never over the
episodes of several runs pooled, as Agarwal, Schwarzer, Castro, Courville and Bellemare
argue ("Deep reinforcement learning at the edge of the statistical precipice", NeurIPS
2021). A group's mean carries Student's t interval over its seeds; a comparison of two
groups, the probability of improvement P(X > Y) with Newcombe's score interval and an
exact permutation test, whose smallest p shows what n seeds can say at all (3 against 3:
0.10; 5 against 5: 0.008; 10 against 10: 1.1e-5). A claim's test is one of the family of
the plan, whose p-values are adjusted for their number (Holm; Benjamini-Hochberg beside).
"""
import functools
import itertools
import math
from typing import NamedTuple

import numpy as np

LEVEL = 0.95
Z_95 = 1.959964              # the standard normal's 97.5 % quantile
ALPHA = 0.05                 # a claim is settled when its adjusted p is at most this
RELABELINGS = 100_000        # draws of a test across k > 2 groups, from generator seed 0
CHUNK = 8192                 # splits per array operation: memory stays under ~50 MB


def iqm(x):
    """Interquartile mean: the mean of the middle half (a quarter of the values, rounded
    down, cut from each end; Agarwal et al.'s robust aggregate). Of 1-3 values, the mean."""
    x = np.sort(np.asarray(x, float))
    cut = len(x) // 4
    return float(x[cut:len(x) - cut].mean())


# --- A group's mean over its seeds: Student's t interval ---------------------------------------
# x̄ ± t_{(1+level)/2, n−1} s / √n. Exact for normal values at any n; the percentile
# bootstrap it replaces lies inside the seeds' range and at n = 5 covers about 0.86.
def t_cdf(t, df):
    """P(T ≤ t) for Student's t with an integer df ≥ 1, in closed form (Abramowitz and
    Stegun 26.7.3-4): a finite sum of cos^k θ, θ = atan(t / √df)."""
    theta = math.atan2(t, math.sqrt(df))
    c, s = math.cos(theta), math.sin(theta)
    if df % 2:                            # odd: (2/π) (θ + sin θ Σ_{odd k < df-1} ...)
        term, total = c, c if df > 1 else 0.0
        for k in range(3, df - 1, 2):
            term *= c * c * (k - 1) / k
            total += term
        a = 2 / math.pi * (theta + s * total)
    else:                                 # even: sin θ (1 + Σ ...)
        term, total = 1.0, 1.0
        for k in range(2, df - 1, 2):
            term *= c * c * (k - 1) / k
            total += term
        a = s * total
    return (1 + a) / 2


@functools.cache
def t_quantile(q, df):
    """The q-quantile of Student's t with df degrees of freedom, by bisection of t_cdf
    (t_quantile(0.975, 4) = 2.776)."""
    low, high = -1e3, 1e3
    for _ in range(100):
        mid = (low + high) / 2
        low, high = (mid, high) if t_cdf(mid, df) < q else (low, mid)
    return (low + high) / 2


def t_interval(x, level=LEVEL):
    """Student's t interval of the mean of x over its seeds; None at n = 1 (no spread to go by)."""
    x = np.asarray(x, float)
    if len(x) < 2:
        return None
    half = t_quantile((1 + level) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return float(x.mean() - half), float(x.mean() + half)


# --- How two groups compare: P(X > Y) and Newcombe's interval ------------------------------------
# P(X > Y) = (1 / (n m)) Σ_i Σ_j [1(x_i > y_j) + ½ 1(x_i = y_j)]
# The chance that a run of X beats a run of Y (ties count half): the Mann-Whitney U over n m.
def probability_of_improvement(x, y):
    x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[None, :]
    return float(((x > y) + 0.5 * (x == y)).mean())


# V(θ) = θ(1−θ)/(n m) · [1 + (N* − 1)((1−θ)/(2−θ) + θ/(1+θ))],  N* = (n + m)/2
# Newcombe's method 5 (Statistics in Medicine 25, 2006): Hanley and McNeil's variance of
# the Mann-Whitney θ with both group sizes replaced by their mean, so that P(Y > X) gets
# exactly 1 − the interval of P(X > Y). The interval is every θ with |θ̂ − θ| ≤ z √V(θ):
# since V(0) = V(1) = 0 its ends are the two roots, and it does not collapse at θ̂ = 0 or 1.
def newcombe_interval(x, y, z=Z_95):
    theta_hat, nm, half_n = probability_of_improvement(x, y), len(x) * len(y), (len(x) + len(y)) / 2

    def outside(theta):                   # > 0 where θ lies outside the interval
        v = theta * (1 - theta) / nm * (1 + (half_n - 1) * ((1 - theta) / (2 - theta)
                                                            + theta / (1 + theta)))
        return (theta_hat - theta) ** 2 - z * z * v

    def root(inside, out):                # bisection between a point inside and one outside
        for _ in range(60):
            mid = (inside + out) / 2
            inside, out = (inside, mid) if outside(mid) > 0 else (mid, out)
        return (inside + out) / 2

    low = 0.0 if outside(0.0) <= 0 else root(theta_hat, 0.0)
    high = 1.0 if outside(1.0) <= 0 else root(theta_hat, 1.0)
    return low, high


# --- Exact permutation tests of two groups ---------------------------------------------------------
@functools.cache
def splits(n, m):
    """Every way to take n of n + m runs as group X: C(n + m, n) rows of indices."""
    return np.array(list(itertools.combinations(range(n + m), n)), dtype=np.int32).reshape(-1, n)


def smallest_p(n, m):
    """The smallest p an exact test of n runs against m can give: the two splits that part
    the runs completely, of the C(n + m, n) (one of them if n ≠ m)."""
    return (2 if n == m else 1) / math.comb(n + m, n)


class Test(NamedTuple):
    """An exact test's outcome: the observed statistic (X minus Y; its sign is the
    direction) and the two-sided p."""
    difference: float
    p: float


def split_test(pooled, n, statistic, side=0):
    """Exact test: statistic(X rows, Y rows) for every split of the pooled runs (the first n
    are X). side 0, two-sided: p the share of splits at least as far from zero as the
    observed; side +1 (−1), one-sided: the share at least as high (as low). statistic takes
    arrays of shape (splits, n, ...) and (splits, m, ...) and returns one value per split."""
    pooled = np.asarray(pooled, float)
    everyone = np.arange(len(pooled))
    observed = float(statistic(pooled[None, :n], pooled[None, n:])[0])
    rows = splits(n, len(pooled) - n)
    # The complement of each split: the runs left for Y, in order.
    mask = np.ones((len(rows), len(pooled)), bool)
    mask[np.arange(len(rows))[:, None], rows] = False
    rest = np.broadcast_to(everyone, mask.shape)[mask].reshape(len(rows), -1)
    extreme = 0
    for i in range(0, len(rows), CHUNK):
        values = statistic(pooled[rows[i:i + CHUNK]], pooled[rest[i:i + CHUNK]])
        # Trap: the observed split computed in another order differs in its last bits.
        if side == 0:
            extreme += int((np.abs(values) >= abs(observed) - 1e-12).sum())
        else:
            extreme += int((side * values >= side * observed - 1e-12).sum())
    return Test(observed, extreme / len(rows))


def mean_difference(x, y):
    return x.mean(axis=1) - y.mean(axis=1)


def means_test(x, y, side=0):
    """Exact test of mean(X) = mean(Y) over all C(n + m, n) splits of the runs: two-sided
    (side 0), or against mean(X) > mean(Y) (side +1) or mean(X) < mean(Y) (side −1)."""
    return split_test(np.concatenate([np.asarray(x, float), np.asarray(y, float)]), len(x),
                      mean_difference, side)


# --- Equivalence: two one-sided tests (Schuirmann, 1987) ---------------------------------------
# H0: |μ_X − μ_Y| ≥ δ against H1: |μ_X − μ_Y| < δ, "level within δ". H0 is rejected when
# both one-sided tests reject: of X + δ against Y (μ_X − μ_Y > −δ) and of X − δ against Y
# (μ_X − μ_Y < δ). Shifting X by δ puts each boundary of H0 at a difference of 0, where
# every split is equally likely if the groups differ by a shift; p is the larger of the two.
def equivalence_test(x, y, delta):
    """Exact test of "mean(X) and mean(Y) lie within delta"; a small p says they do."""
    x = np.asarray(x, float)
    above, below = means_test(x + delta, y, side=+1), means_test(x - delta, y, side=-1)
    return Test(float(x.mean() - np.mean(y)), max(above.p, below.p))


def midranks(values):
    """Ranks 1..N, tied values sharing their mean rank (inf, a run that never got there,
    ranks last, tied with the other infs)."""
    values = np.asarray(values, float)
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(1, len(values) + 1)
    for v in np.unique(values):
        ranks[values == v] = ranks[values == v].mean()
    return ranks


def rank_test(x, y):
    """Exact Mann-Whitney test: the means test on the pooled midranks. Its difference of
    mean ranks moves with U alone (U = R_x − n(n+1)/2), so it is the Mann-Whitney test;
    a censored value (inf) ranks last, tied with the other censored."""
    ranks = midranks(np.concatenate([np.asarray(x, float), np.asarray(y, float)]))
    return split_test(ranks, len(x), mean_difference)


# --- Reproducibility: each run's distance from its group's median curve ----------------------
# d_i = (1/V) Σ_v |R_iv − median_j R_jv|: how far run i lies from the typical run of its
# group, over its V validations. A statistic of a run, so a group's mean over its runs
# carries a t interval and two groups are compared by the same exact test (the medians
# recomputed in every split, since they depend on who is in the group).
def median_distances(curves):
    """curves: (runs, validations) or (splits, runs, validations); one distance per run."""
    curves = np.asarray(curves, float)
    # The median over the runs, as np.median gives it, from one sort (three times faster
    # over the 184,756 splits of 10 runs against 10).
    ordered, k = np.sort(curves, axis=-2), curves.shape[-2]
    median = (ordered[..., (k - 1) // 2, :] + ordered[..., k // 2, :]) / 2
    return np.abs(curves - median[..., None, :]).mean(axis=-1)


def distance_difference(x, y):
    return median_distances(x).mean(axis=1) - median_distances(y).mean(axis=1)


def distance_test(a, b):
    """Exact test of equal mean distance from the median curve; a, b: one curve per run."""
    return split_test(np.concatenate([np.asarray(a, float), np.asarray(b, float)]), len(a),
                      distance_difference)


# --- Tests across k > 2 groups: 100,000 relabelings from generator seed 0 ---------------------
def relabeling_p(groups, statistic, two_sided):
    """p = (1 + relabelings as extreme as the observed) / (1 + relabelings); statistic maps
    a (draws, N) array of pooled values, ordered as the groups, to one value per draw."""
    pooled = np.concatenate([np.asarray(g, float) for g in groups])
    observed = float(statistic(pooled[None])[0])
    rng = np.random.default_rng(0)
    extreme = 0
    for i in range(0, RELABELINGS, CHUNK):
        draws = pooled[rng.permuted(np.tile(np.arange(len(pooled)), (min(CHUNK, RELABELINGS - i), 1)),
                                    axis=1)]
        values = statistic(draws)
        extreme += int(((np.abs(values) if two_sided else values)
                        >= (abs(observed) if two_sided else observed) - 1e-12).sum())
    return Test(observed, (1 + extreme) / (1 + RELABELINGS))


# F = [Σ_g n_g (x̄_g − x̄)² / (k − 1)] / [Σ_g Σ_i (x_gi − x̄_g)² / (N − k)]
# The one-way analysis of variance: between-group spread over within-group spread.
def f_statistic(values, sizes):
    """F of each row of values (…, N), its columns split into groups of the given sizes."""
    edges = np.cumsum([0, *sizes])
    parts = [values[..., a:b] for a, b in zip(edges[:-1], edges[1:])]
    grand = values.mean(axis=-1)
    between = sum(n * (p.mean(axis=-1) - grand) ** 2 for n, p in zip(sizes, parts)) / (len(sizes) - 1)
    within = sum(((p - p.mean(axis=-1, keepdims=True)) ** 2).sum(axis=-1) for p in parts) \
        / (edges[-1] - len(sizes))
    return between / within


def f_test(groups):
    """Permutation test of the one-way F statistic: do the groups differ at all?
    (No direction: it cannot show that they do not.)"""
    sizes = [len(g) for g in groups]
    return relabeling_p(groups, lambda v: f_statistic(v, sizes), two_sided=False)


# J = Σ_{a < b} Σ_i Σ_j [1(x_ai > x_bj) + ½ 1(x_ai = x_bj)]
# Jonckheere-Terpstra for the order group 1 > group 2 > ...: the Mann-Whitney counts of
# every pair of groups in the claimed order; here centred on its mean under no order,
# Σ_{a<b} n_a n_b / 2, so that its sign is the direction.
def jonckheere(values, sizes):
    edges = np.cumsum([0, *sizes])
    parts = [values[..., a:b] for a, b in zip(edges[:-1], edges[1:])]
    total = 0.0
    for a, b in itertools.combinations(range(len(parts)), 2):
        x, y = parts[a][..., :, None], parts[b][..., None, :]
        total = total + ((x > y) + 0.5 * (x == y)).sum(axis=(-2, -1)) - sizes[a] * sizes[b] / 2
    return total


def order_test(groups):
    """Two-sided permutation test of the Jonckheere-Terpstra statistic for the order of
    `groups` (highest first); difference > 0 when the values fall in that order."""
    sizes = [len(g) for g in groups]
    return relabeling_p(groups, lambda v: jonckheere(v, sizes), two_sided=True)


# --- A claim's test, and the family's -----------------------------------------------------------
def intersection_union(tests):
    """A claim that makes several comparisons holds only if each does (Berger, 1982).
    tests: [(goes the claim's way, p)]. Returns (p, goes the claim's way): the largest p
    when every comparison goes its way; else the smallest p of those that go against,
    times the number of comparisons (Bonferroni), and the claim's way is False."""
    against = [p for way, p in tests if not way]
    if not against:
        return max(p for _, p in tests), True
    return min(1.0, len(tests) * min(against)), False


def holm(ps):
    """Holm's step-down adjusted p-values: the i-th smallest times (m − i + 1), made
    non-decreasing; at most 0.05 keeps the chance of any false verdict at or under 5 %."""
    ps = np.asarray(ps, float)
    order = np.argsort(ps, kind="stable")
    adjusted = np.minimum(1.0, np.maximum.accumulate(ps[order] * (len(ps) - np.arange(len(ps)))))
    out = np.empty(len(ps))
    out[order] = adjusted
    return out


def benjamini_hochberg(ps):
    """Benjamini-Hochberg's adjusted p-values (false discovery rate): the i-th smallest
    times m / i, made non-decreasing from the largest down."""
    ps = np.asarray(ps, float)
    order = np.argsort(ps, kind="stable")
    scaled = ps[order] * len(ps) / np.arange(1, len(ps) + 1)
    adjusted = np.minimum(1.0, np.minimum.accumulate(scaled[::-1])[::-1])
    out = np.empty(len(ps))
    out[order] = adjusted
    return out


def ruling(adjusted_p, claims_way, n):
    """The plan's verdict on a claim from its family-adjusted p and its direction."""
    if adjusted_p > ALPHA:
        return f"not settled at n = {n}"
    return "holds" if claims_way else "does not hold"


def wilson_interval(k, n, z=1.96):
    """Wilson's score interval for a rate from k successes in n trials (95 % for z = 1.96).

    Unlike k/n ± z √(p(1−p)/n), it stays inside [0, 1] and is not empty at k = 0 or n:
    with 20 episodes a goal rate of 0.55 carries an interval of 0.34-0.74.
    """
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


# --- What a training run is summed up by: its validation rows (progress.csv) ------------------
def run_statistics(rows, budget, start, top=3.0):
    """Of a run's validation rows up to step `budget`: the mean validation return from step
    `start` on, the share of validations at or above `top`, and the first step at or
    above it (inf if none), so that runs of different lengths (PPO's 25K steps beside
    20K) are compared on one budget."""
    kept = [r for r in rows if r["step"] <= budget]
    returns = np.array([r["eval_return"] for r in kept])
    late = np.array([r["eval_return"] for r in kept if r["step"] >= start])
    at_top = [r["step"] for r in kept if r["eval_return"] >= top]
    return {"mean": float(late.mean()) if len(late) else math.nan,
            "share": float((returns >= top).mean()) if len(returns) else math.nan,
            "first": float(at_top[0]) if at_top else math.inf}


def window_mean(rows, first, last):
    """A run's mean validation return over the validations at steps first..last."""
    return float(np.mean([r["eval_return"] for r in rows if first <= r["step"] <= last]))
