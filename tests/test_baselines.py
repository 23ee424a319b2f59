"""The baseline policies: what each does with an observation, and that feedback pays.

The full table (20 seeds, every scenario, the best of 100 constants) is a benchmark:
python -m benchmarks.bench_baselines. Here two of its seeds.
"""
import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env ids)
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
