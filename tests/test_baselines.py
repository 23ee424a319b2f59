"""The baseline policies: what each does with an observation, and that feedback pays.

The full table (100 seeds, every scenario, the best constant of a four-way search) is a benchmark:
python -m benchmarks.bench_baselines. Here two of its seeds.
"""
import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env ids)
from benchmarks.bench_baselines import ranked, search_cem, search_pairs
from envs.baselines import constant, neutral, random_constants, yaw_feedback
from envs.laelaps_env import action_to_centres

LEFT, RIGHT = [0, 2], [1, 3]         # legs LF, LH and RF, RH in the centres' order


def obs_with_yaw(yaw):
    return np.array([0.0, 0.0, yaw, 0.0, 0.0, 0.0], dtype=np.float32)


def test_feedback_turned_left_extends_the_left_legs_and_shortens_the_right():
    _, y_c = action_to_centres(yaw_feedback(obs_with_yaw(0.02)))
    assert np.all(y_c[LEFT] < -0.535) and np.all(y_c[RIGHT] > -0.535)
    _, y_c_mirror = action_to_centres(yaw_feedback(obs_with_yaw(-0.02)))
    np.testing.assert_allclose(y_c_mirror[LEFT], y_c[RIGHT])       # mirror image


def test_feedback_on_heading_is_the_neutral_action_and_stays_in_the_box():
    np.testing.assert_array_equal(yaw_feedback(obs_with_yaw(0.0)), neutral(None))
    assert np.abs(yaw_feedback(obs_with_yaw(1.0))).max() == 1.0


def test_a_constant_policy_ignores_what_it_sees_and_clips_to_the_box():
    act = constant(np.full(8, 3.0))
    np.testing.assert_array_equal(act(obs_with_yaw(0.1)), act(obs_with_yaw(-0.1)))
    assert act(None).max() == 1.0


def test_random_constants_are_reproducible_and_inside_the_box():
    a = random_constants(100, seed=0)
    np.testing.assert_array_equal(a, random_constants(100, seed=0))
    assert a.shape == (100, 8) and np.abs(a).max() <= 1.0


def outcome(policy, seed):
    env = gym.make("Laelaps-Ramp10-v0")
    obs, _ = env.reset(seed=seed)
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            env.close()
            return info["termination_reason"]


@pytest.mark.parametrize("seed", [50_001, 50_013])
def test_feedback_climbs_where_the_neutral_trot_leaves_the_corridor(seed):
    # Two of the benchmark's seeds: the start's heading error carries the neutral trot
    # sideways out of |y| < 0.2 m; steering against the yaw reaches the top.
    assert outcome(neutral, seed) == "lateral"
    assert outcome(yaw_feedback, seed) == "goal"


class ScoredByDistance:
    """A stand-in for the worker pool: an episode 'reaches the goal' when its constant action
    lies within 0.45 of TARGET in every coordinate, and returns the more the closer it is, so
    a search's mechanics can be checked in a blink without PyBullet."""
    TARGET = np.array([-0.5, -1.0] * 4)

    def map(self, function, tasks, chunksize=1):
        out = []
        for _, action, seed, _, _ in tasks:
            d = np.abs(np.asarray(action) - self.TARGET).max()
            out.append((-d + 0.01 * (seed % 3), 0.0, "goal" if d < 0.45 else "lateral", 0.0))
        return out


def test_ranking_puts_more_goals_first_then_the_higher_return_then_the_earlier_candidate():
    candidates = np.arange(4)[:, None] * np.ones((4, 8))
    order, goals, returns = ranked(candidates, np.array([2, 3, 3, 2]), np.array([9.0, 1.0, 2.0, 9.0]))
    assert list(order[:, 0]) == [2, 1, 0, 3] and list(goals) == [3, 3, 2, 2]


def test_the_pair_grid_moves_front_and_hind_legs_as_two_pairs_and_keeps_its_best():
    candidates, goals, _ = search_pairs(ScoredByDistance(), range(3), {}, 0, screen_seeds=1, kept=5)
    assert len(candidates) == 5 and goals[0] == 3
    front, hind = candidates[:, :4], candidates[:, 4:]
    np.testing.assert_array_equal(front[:, :2], front[:, 2:])      # LF = RF
    np.testing.assert_array_equal(hind[:, :2], hind[:, 2:])        # LH = RH
    np.testing.assert_array_equal(candidates[0], ScoredByDistance.TARGET)   # on the grid


def test_the_cross_entropy_search_homes_in_on_what_scores_and_stays_in_the_box():
    candidates, goals, _ = search_cem(ScoredByDistance(), range(2), {}, 0)
    assert np.abs(candidates).max() <= 1.0
    # from the neutral action, 1.0 away, to within 0.45 in every one of the 8 coordinates
    assert goals[0] == 2 and np.abs(candidates[0] - ScoredByDistance.TARGET).max() < 0.45
    again, _, _ = search_cem(ScoredByDistance(), range(2), {}, 0)
    np.testing.assert_array_equal(candidates, again)                # seeded: reproducible
