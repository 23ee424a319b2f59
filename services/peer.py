"""Ours against a peer, Stable-Baselines3, on the training ramp: the plan's secondary family
of four (docs/results/plan.md, addendum (b) of 2026-12-22). What `python -m
benchmarks.peer_sb3 --redraw --out STUDY/peer-sb3 --ours STUDY/fig5a` prints beside its
figure, from our runs of the paper's equations and SB3's runs.

Each comparison is judged in two steps, both exact tests of the means over every split:
first whether the means differ (Holm over the four), then, for those that do not, whether
they lie within δ (two one-sided tests, Holm over the four). A group's mean and its t
interval are set against the neutral action's validation return, descriptive only.
"""
from typing import NamedTuple

from envs.baselines import VALIDATION_LEVELS
from services import folder_contract, stats
from services.claims import DELTA, FIG5A

START = 5000                            # each run's mean validation return over steps 5000-20,000
NEUTRAL = VALIDATION_LEVELS["neutral action, same 10 episodes"]
# (what is compared, first group, second group, the verdicts if they differ)
COMPARISONS = [("SAC", "ours: sac", "SB3: sac", ("ours ahead", "ours behind")),
               ("DDPG", "ours: ddpg", "SB3: ddpg", ("ours ahead", "ours behind")),
               ("PPO", "ours: ppo", "SB3: ppo", ("ours ahead", "ours behind")),
               ("SB3's entropy tuning", "SB3: sac-default", "SB3: sac", ("tuned ahead", "tuned behind"))]


class Comparison(NamedTuple):
    """One comparison of the family, its two tests adjusted (Holm over those compared)."""
    name: str
    first: str
    second: str
    n: str                              # "10 against 5"
    difference: float                   # mean of the first minus mean of the second
    improvement: float                  # P(first > second)
    interval: tuple                     # Newcombe's 95 % interval of it
    p_equal: float
    holm_equal: float
    p_level: float                      # the larger of the two one-sided tests within δ
    holm_level: float
    verdict: str


def mean_returns(groups):
    """Each group's runs summed up by their mean validation return over steps 5000-20,000."""
    return {name: [stats.run_statistics(folder_contract.read_progress(run), FIG5A, START)["mean"]
                   for run in runs] for name, runs in groups.items()}


def verdict(holm_equal, difference, holm_level, ways, n):
    """The plan's verdict: apart if the means differ, else level if within δ, else not settled."""
    if holm_equal <= stats.ALPHA:
        return ways[0] if difference > 0 else ways[1]
    return "level" if holm_level <= stats.ALPHA else f"not settled at n = {n}"


def family(values):
    """The comparisons of COMPARISONS whose two groups are in values ({group: mean returns})."""
    asked = [c for c in COMPARISONS if c[1] in values and c[2] in values]
    equal = [stats.means_test(values[a], values[b]) for _, a, b, _ in asked]
    level = [stats.equivalence_test(values[a], values[b], DELTA) for _, a, b, _ in asked]
    holm_equal, holm_level = stats.holm([t.p for t in equal]), stats.holm([t.p for t in level])
    out = []
    for (name, a, b, ways), e, lv, he, hl in zip(asked, equal, level, holm_equal, holm_level):
        n = f"{len(values[a])} against {len(values[b])}"
        out.append(Comparison(name, a, b, n, e.difference,
                              stats.probability_of_improvement(values[a], values[b]),
                              stats.newcombe_interval(values[a], values[b]), e.p, float(he),
                              lv.p, float(hl), verdict(he, e.difference, hl, ways, n)))
    return out


def against_neutral(x):
    """"above" or "below" the neutral action where the t interval lies wholly on one side."""
    low, high = stats.t_interval(x) or (NEUTRAL, NEUTRAL)
    return "above" if low > NEUTRAL else "below" if high < NEUTRAL else "neither"


def groups_table(values):
    lines = [f"| group | runs | mean return, steps {START}-{FIG5A} [95 % t interval] "
             f"| against the neutral action's {NEUTRAL} |", "|---|---|---|---|"]
    for name, x in values.items():
        low, high = stats.t_interval(x) or (float("nan"), float("nan"))
        lines.append(f"| {name} | {len(x)} | {sum(x) / len(x):.3f} [{low:.3f}, {high:.3f}] "
                     f"| {against_neutral(x)} |")
    return "\n".join(lines) + "\n"


def comparison_table(rows):
    lines = ["| comparison | first − second | n | difference of means | P(first > second) [95 %] "
             f"| p, equal means | Holm p | p, within δ = {DELTA} | Holm p | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c in rows:
        lines.append(f"| {c.name} | {c.first} − {c.second} | {c.n} | {c.difference:+.3f} "
                     f"| {c.improvement:.2f} [{c.interval[0]:.2f}, {c.interval[1]:.2f}] "
                     f"| {c.p_equal:.2g} | {c.holm_equal:.2g} | {c.p_level:.2g} "
                     f"| {c.holm_level:.2g} | {c.verdict} |")
    return "\n".join(lines) + "\n"
