"""Statistics over seeds: what a verdict on an algorithm rests on (docs/results/plan.md).

A training run is one sample of an algorithm; its validations and episodes are not
independent samples of it. So every interval here is over runs (seeds), never over the
episodes of several runs pooled, as Agarwal, Schwarzer, Castro, Courville and Bellemare
argue ("Deep reinforcement learning at the edge of the statistical precipice", NeurIPS
2021): a percentile bootstrap over seeds for a group's estimate, the probability of
improvement P(X > Y) for a comparison, and an exact permutation test, whose smallest
p-value shows what n seeds can say at all (3 against 3: 0.10; 5 against 5: 0.008).
"""
import itertools
import math
from typing import NamedTuple

import numpy as np

BOOTSTRAP = 10_000           # resamples; from a fixed seed, so that every number reproduces
Z_95, Z_80 = 1.959964, 0.841621    # standard normal quantiles: two-sided 5 %, 80 % power
ALPHA = 0.05


def iqm(x):
    """Interquartile mean: the mean of the middle half (a quarter of the values, rounded
    down, cut from each end; Agarwal et al.'s robust aggregate). Of 1-3 values, the mean."""
    x = np.sort(np.asarray(x, float))
    cut = len(x) // 4
    return float(x[cut:len(x) - cut].mean())


def bootstrap_interval(x, level=0.95, seed=0):
    """Percentile bootstrap interval of the mean of x over the seeds: resample the seeds
    with replacement. Trap: at n = 3 it lies inside the range of the seeds, and covers
    the truth less often than it says; at n = 1 it is the one value."""
    x = np.asarray(x, float)
    rng = np.random.default_rng(seed)
    values = x[rng.integers(0, len(x), size=(BOOTSTRAP, len(x)))].mean(axis=1)
    low, high = np.quantile(values, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


# P(X > Y) = (1 / (n m)) Σ_i Σ_j [1(x_i > y_j) + ½ 1(x_i = y_j)]
# The chance that a run of X beats a run of Y (ties count half): the Mann-Whitney U over n m.
def probability_of_improvement(x, y):
    x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[None, :]
    return float(((x > y) + 0.5 * (x == y)).mean())


def improvement_interval(x, y, level=0.95, seed=0):
    """Bootstrap interval of P(X > Y): the seeds of each group resampled on their own."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    rng = np.random.default_rng(seed)
    xs = x[rng.integers(0, len(x), size=(BOOTSTRAP, len(x)))]
    ys = y[rng.integers(0, len(y), size=(BOOTSTRAP, len(y)))]
    x_, y_ = xs[:, :, None], ys[:, None, :]
    values = ((x_ > y_) + 0.5 * (x_ == y_)).mean(axis=(1, 2))
    low, high = np.quantile(values, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def permutation_p(x, y):
    """Exact two-sided permutation test of mean(X) = mean(Y): the share of all splits of
    the n + m seeds into groups of n and m whose difference of means is at least as far
    from zero as the observed one."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    pooled, n, m = np.concatenate([x, y]), len(x), len(y)
    splits = np.array(list(itertools.combinations(range(n + m), n)))
    sums = pooled[splits].sum(axis=1)
    diffs = np.abs(sums / n - (pooled.sum() - sums) / m)
    return float((diffs >= abs(x.mean() - y.mean()) - 1e-12).mean())


def smallest_p(n, m):
    """The smallest p-value permutation_p can give for groups of n and m seeds: the two
    splits that part the seeds completely, of the C(n + m, n) (one of them if n ≠ m)."""
    return (2 if n == m else 1) / math.comb(n + m, n)


def seeds_to_settle(x, y):
    """Seeds per group that would settle the comparison at the observed difference and
    spread: 80 % power for a two-sided test at 5 % (normal approximation),
    n = 2 (z_0.975 + z_0.8)² / d², d = |mean(X) − mean(Y)| / pooled sd, and never fewer
    than the 4 an exact permutation test needs to reach p ≤ 0.05 (smallest_p). None if
    the observed difference is zero or a group has one seed (no spread to go by)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    diff = abs(x.mean() - y.mean())
    # Trap: equal means computed in two orders differ in their last bits (0.15 and 0.15
    # from other seeds): below rounding, the difference is zero.
    if diff <= 1e-12 * max(1.0, np.abs(x).max(), np.abs(y).max()) or len(x) < 2 or len(y) < 2:
        return None
    pooled = math.sqrt(((len(x) - 1) * x.var(ddof=1) + (len(y) - 1) * y.var(ddof=1))
                       / (len(x) + len(y) - 2))
    n = 2 * (Z_95 + Z_80) ** 2 * (pooled / diff) ** 2
    return max(4, math.ceil(n))


class Verdict(NamedTuple):
    """A comparison by the plan's rule: the interval and p it rests on, and what it says."""
    interval: tuple
    p: float
    said: str


def verdict(x, y, names=("X", "Y")):
    """How X compares with Y (higher is better): said is "X ahead" when the bootstrap
    interval of P(X > Y) lies above ½ and the exact permutation test gives p ≤ 0.05,
    "Y ahead" the other way round, else "not settled at n = (n, m)"."""
    interval, p = improvement_interval(x, y), permutation_p(x, y)
    return Verdict(interval, p, ruling(p, interval, 0.5, names, "ahead", (len(x), len(y))))


def ruling(p, interval, even, names, word, n):
    """The rule of docs/results/plan.md: p ≤ 0.05 and an interval wholly past `even`."""
    if p <= ALPHA and interval[0] > even:
        return f"{names[0]} {word}"
    if p <= ALPHA and interval[1] < even:
        return f"{names[1]} {word}"
    return f"not settled at n = {n[0]}, {n[1]}"


def wilson_interval(k, n, z=1.96):
    """Wilson's score interval for a rate from k successes in n trials (95 % for z = 1.96).

    Unlike k/n ± z √(p(1−p)/n), it stays inside [0, 1] and is not empty at k = 0 or n:
    with 20 episodes a goal rate of 0.55 carries an interval of 0.34-0.74.
    """
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


# --- How far apart a group's runs lie: the width of Fig. 5a's band ---------------------------
# spread = (1/V) Σ_v sd_i(R_iv): the sd over the seeds i of the validation return R_iv,
# averaged over the V validations. A statistic of the group, not of a run: its interval
# resamples the seeds, and two groups are compared by the difference of their spreads.
def spread_over_seeds(curves):
    """curves: one row of validation returns per seed, on the same steps."""
    curves = np.asarray(curves, float)
    return float(curves.std(axis=0, ddof=1).mean())


def resampled_spreads(curves, rows):
    """The spread of each resample of the seeds, rows[k] the seeds (row numbers) of the
    k-th: spread_over_seeds for all of them in one array operation, the same numbers."""
    return np.asarray(curves, float)[np.asarray(rows)].std(axis=1, ddof=1).mean(axis=1)


def spread_interval(curves, level=0.95, seed=0):
    """Percentile bootstrap interval of the spread, the seeds (rows) resampled. Trap: a
    resample that draws a seed twice looks less spread, so the interval leans low."""
    n = len(curves)
    rng = np.random.default_rng(seed)
    # One draw per resample, in this order: the intervals reproduce as first published.
    values = resampled_spreads(curves, [rng.integers(0, n, n) for _ in range(BOOTSTRAP)])
    low, high = np.quantile(values, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def spread_difference_interval(a, b, level=0.95, seed=0):
    """Bootstrap interval of spread(A) − spread(B), each group's seeds resampled on their own."""
    n, m = len(a), len(b)
    rng = np.random.default_rng(seed)
    rows = [(rng.integers(0, n, n), rng.integers(0, m, m)) for _ in range(BOOTSTRAP)]
    values = (resampled_spreads(a, [rows_a for rows_a, _ in rows])
              - resampled_spreads(b, [rows_b for _, rows_b in rows]))
    low, high = np.quantile(values, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def spread_permutation_p(a, b):
    """Exact two-sided permutation test of equal spreads: the share of all splits of the
    n + m runs into groups of n and m whose spreads differ at least as much as observed."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    pooled, n = np.concatenate([a, b]), len(a)
    observed = abs(spread_over_seeds(a) - spread_over_seeds(b))
    diffs = [abs(spread_over_seeds(pooled[list(split)])
                 - spread_over_seeds(np.delete(pooled, split, axis=0)))
             for split in itertools.combinations(range(len(pooled)), n)]
    return float(np.mean(np.array(diffs) >= observed - 1e-12))


def spread_verdict(a, b, names=("X", "Y")):
    """Which band is wider: said is "X wider" when the interval of spread(X) − spread(Y)
    lies above 0 and the permutation test gives p ≤ 0.05, "Y wider" the other way round,
    else not settled."""
    interval, p = spread_difference_interval(a, b), spread_permutation_p(a, b)
    return Verdict(interval, p, ruling(p, interval, 0.0, names, "wider", (len(a), len(b))))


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
