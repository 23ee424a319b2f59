"""services/peer.py: ours against Stable-Baselines3 by the plan's secondary family
(docs/results/plan.md, addendum (b)), on made-up mean returns whose verdicts are plain."""
import numpy as np
import pytest

from services import peer, stats


def groups(sac_gap=0.0, ddpg_gap=0.0, ppo_gap=0.0, tuning_gap=0.0, spread=0.01, seed=0):
    """Mean returns of the seven groups: ours 10 runs, SB3's 5, each gap ours minus SB3's."""
    rng = np.random.default_rng(seed)
    draw = lambda centre, n: list(centre + spread * rng.standard_normal(n))   # noqa: E731
    return {"ours: sac": draw(2.4 + sac_gap, 10), "ours: ddpg": draw(2.6 + ddpg_gap, 10),
            "ours: ppo": draw(3.2 + ppo_gap, 10), "SB3: sac": draw(2.4, 5),
            "SB3: ddpg": draw(2.6, 5), "SB3: ppo": draw(3.2, 5),
            "SB3: sac-default": draw(2.4 + tuning_gap, 5)}


def test_groups_wholly_apart_are_ahead_or_behind_after_holm_over_the_four():
    rows = peer.family(groups(sac_gap=-0.5, ddpg_gap=0.5, ppo_gap=-0.5, tuning_gap=1.0))
    assert [(r.name, r.verdict) for r in rows] == [
        ("SAC", "ours behind"), ("DDPG", "ours ahead"), ("PPO", "ours behind"),
        ("SB3's entropy tuning", "tuned ahead")]
    # Wholly apart: the smallest p, 1/3003 of 10 against 5 and 2/252 of SB3's 5 against 5;
    # Holm: the three smallest times 4, 3, 2, made non-decreasing, the largest times 1.
    assert [r.p_equal for r in rows] == pytest.approx([1 / 3003] * 3 + [2 / 252])
    assert [r.holm_equal for r in rows] == pytest.approx([4 / 3003] * 3 + [2 / 252])
    assert rows[0].improvement == 0.0 and rows[1].improvement == 1.0
    assert rows[0].interval[0] == 0.0 and 0.0 < rows[0].interval[1] < 0.5   # no collapse at 0
    assert rows[0].n == "10 against 5" and rows[0].difference == pytest.approx(-0.5, abs=0.02)


def test_groups_on_top_of_each_other_within_delta_are_level():
    rows = peer.family(groups(spread=0.01))
    assert {r.verdict for r in rows} == {"level"}
    assert all(r.holm_equal > stats.ALPHA and r.holm_level <= stats.ALPHA for r in rows)


def test_groups_that_spread_over_more_than_delta_are_not_settled():
    # A spread of 0.45 over seeds, as the paper's SAC and DDPG have: 5 runs cannot say.
    rows = peer.family(groups(spread=0.45, seed=4))
    assert [r.verdict for r in rows] == ["not settled at n = 10 against 5"] * 3 + [
        "not settled at n = 5 against 5"]


def test_a_comparison_runs_only_where_both_its_groups_are_and_holm_counts_those():
    values = groups(sac_gap=-0.5, ddpg_gap=0.5, ppo_gap=-0.5)
    del values["SB3: sac-default"]
    rows = peer.family(values)
    assert [r.name for r in rows] == ["SAC", "DDPG", "PPO"]
    assert [r.holm_equal for r in rows] == pytest.approx([3 / 3003] * 3)


def test_a_groups_mean_is_above_or_below_the_neutral_action_only_when_its_interval_is():
    assert peer.NEUTRAL == 2.855
    assert peer.against_neutral([3.1, 3.2, 3.3]) == "above"
    assert peer.against_neutral([2.4, 2.5, 2.6]) == "below"
    assert peer.against_neutral([2.5, 3.2, 2.9]) == "neither"
    assert peer.against_neutral([3.5]) == "neither"           # one run: no interval


def test_the_tables_print_each_row_with_its_numbers():
    values = groups(sac_gap=-0.5)
    table = peer.groups_table(values).splitlines()
    low, high = stats.t_interval(values["ours: sac"])
    assert table[2] == (f"| ours: sac | 10 | {np.mean(values['ours: sac']):.3f} [{low:.3f}, "
                        f"{high:.3f}] | below |")
    sac = peer.comparison_table(peer.family(values)).splitlines()[2]
    assert sac.startswith("| SAC | ours: sac − SB3: sac | 10 against 5 | -0.") and \
        sac.endswith("| ours behind |")
