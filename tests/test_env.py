"""The slope-handling env: spaces, action mapping, reward (eq. 4), termination, faults."""
import itertools
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs.gait import trot_targets
from envs.laelaps_env import (AUTHORS_Y_C_RANGE, INIT_Y_NOISE, INIT_YAW_NOISE, Y_C_RANGE,
                              LaelapsEnv, action_to_centres, centres_to_action, reward_terms)

NEUTRAL = np.zeros(8, dtype=np.float32)


@pytest.fixture(scope="module")
def flat():
    env = LaelapsEnv("flat")
    yield env
    env.close()


def test_spaces_are_six_observations_and_eight_actions(flat):
    assert flat.observation_space.shape == (6,)
    assert flat.action_space.shape == (8,)
    assert np.all(flat.action_space.low == -1) and np.all(flat.action_space.high == 1)


def test_actions_map_to_the_paper_centre_bounds():
    x_c, y_c = action_to_centres(np.array([-1, -1, 1, 1, 0, 0, 0.5, -0.5]))
    np.testing.assert_allclose(x_c, [-0.1, 0.1, 0.0, 0.05])
    np.testing.assert_allclose(y_c, [-0.55, -0.52, -0.535, -0.5425])


def test_every_registered_id_makes_the_scenario_it_names():
    for env_id, (scenario, steps) in envs.ENV_IDS.items():
        env = gym.make(env_id)
        assert env.unwrapped.scenario.name == scenario
        assert env.spec.max_episode_steps == steps
        env.close()


@pytest.mark.lab3
def test_reward_is_eq_4_recomputed_from_the_com_over_an_episode():
    env = gym.make("Laelaps-Ramp10-v0")
    _, info = env.reset(seed=3)
    com_prev, rng = info["com"], np.random.default_rng(0)
    for step in range(4):
        _, r, terminated, truncated, info = env.step(rng.uniform(-0.3, 0.3, 8))
        dx, dy = info["com"][0] - com_prev[0], info["com"][1] - com_prev[1]
        assert r == pytest.approx(1.0 * dx - 2.0 * dy), (                # w_f = 1, w_d = 2
            f"step {step}: r = {r:.3f}, but the CoM moved dx = {dx:.3f}, dy = {dy:.3f} m in "
            f"this step, so eq. (4) gives {dx - 2 * dy:.3f}. The reward is this step's "
            "progress, x_t − x_{t−1}: the env must remember each step's CoM as the next "
            "step's x_{t−1}, or every step is paid again for the whole way from the start")
        assert r == pytest.approx(info["reward_forward"] + info["reward_drift"])
        com_prev = info["com"]
        if terminated or truncated:
            break
    env.close()


def test_literal_drift_term_rewards_drifting_right_and_authors_variant_punishes_both():
    right, left = np.array([0.0, -0.1, 0]), np.array([0.0, 0.1, 0])
    origin = np.zeros(3)
    assert sum(reward_terms(right, origin)) > 0 > sum(reward_terms(left, origin))
    assert sum(reward_terms(right, origin, variant="authors")) == \
        sum(reward_terms(left, origin, variant="authors")) == pytest.approx(-0.2)


def test_authors_drift_term_is_the_change_of_the_distance_from_the_centre_line():
    # −w_d (|y_t| − |y_{t−1}|): coming back towards y = 0 earns a reward, from either side;
    # a step across the line from y = −0.05 to y = +0.03 earns 2 · 0.02 (|Δy| would cost 0.16).
    for y_prev, y in ((0.1, 0.05), (-0.1, -0.05)):
        _, drift = reward_terms(np.array([0.0, y, 0]), np.array([0.0, y_prev, 0]), variant="authors")
        assert drift == pytest.approx(0.1)
    _, across = reward_terms(np.array([0.0, 0.03, 0]), np.array([0.0, -0.05, 0]), variant="authors")
    assert across == pytest.approx(0.04)


def test_authors_variant_measures_progress_along_the_slope():
    forward, _ = reward_terms(np.array([1.0, 0, 0]), np.zeros(3), variant="authors",
                              slope=np.radians(10))
    assert forward == pytest.approx(1 / np.cos(np.radians(10)))


def test_authors_y_c_range_and_the_authors_env_id():
    x_c, y_c = action_to_centres(np.array([0, -1, 0, 1, 0, 0, 0, 0.5]), AUTHORS_Y_C_RANGE)
    np.testing.assert_allclose(y_c, [-0.55, -0.50, -0.525, -0.5125])
    np.testing.assert_allclose(centres_to_action(x_c, y_c, AUTHORS_Y_C_RANGE),
                               [0, -1, 0, 1, 0, 0, 0, 0.5], atol=1e-6)
    env = gym.make("Laelaps-Ramp10-Authors-v0")
    assert (env.unwrapped.reward_variant, env.unwrapped.y_c_range) == ("authors", AUTHORS_Y_C_RANGE)
    _, info = env.reset(seed=0)
    _, _, _, _, info = env.step(np.tile([0.0, 1.0], 4))
    np.testing.assert_allclose(info["toe_centres"][1::2], -0.50)
    env.close()


@pytest.mark.parametrize("y_c_range", [Y_C_RANGE, AUTHORS_Y_C_RANGE])
def test_every_action_of_the_box_is_within_the_legs_reach(y_c_range):
    # The authors' reward is −1 when their IK fails; here it cannot: the IK reaches every
    # toe target of a step at each corner of the action box (leg_ik raises otherwise).
    for corner in itertools.product((-1.0, 1.0), repeat=2):
        x_c, y_c = action_to_centres(np.tile(corner, 4), y_c_range)
        targets = trot_targets(0.0, 400, 0.0025, x_c, y_c)
        assert np.all(np.isfinite(targets))


def test_neutral_trot_on_flat_ground_ends_within_a_centimetre_past_the_goal(flat):
    # Termination is checked every 10 ms inside the 1 s step, as in the authors' env: the
    # episode ends as the CoM crosses the goal, not up to a second of trotting later.
    _, info = flat.reset(seed=0)
    ret = 0.0
    for _ in range(20):
        _, r, terminated, truncated, info = flat.step(NEUTRAL)
        ret += r
        if terminated:
            break
    assert info["termination_reason"] == "goal" and info["reached_goal"]
    assert 0.0 <= info["distance"] - flat.scenario.goal_distance < 0.01
    assert info["t_sim"] % 1.0 > 0.0                    # it ended inside a step
    # Eq. (4) summed over the episode: the forward distance less twice the net drift to +y.
    assert ret == pytest.approx(info["distance"] - 2.0 * (info["com"][1] - flat.com_start[1]))


def test_reset_drops_the_robot_into_the_trot_from_the_authors_spawn_pose(flat):
    _, info = flat.reset(seed=0)
    np.testing.assert_allclose(info["toe_centres"], [0.0, -0.58] * 4)    # every toe at (0, -0.58)
    assert info["t_sim"] == 0.0                                          # the gait starts now
    assert 0.0 <= flat.gait_phase < flat.gait.T_traj


def test_seeds_vary_heading_placement_and_the_trots_phase(flat):
    starts = []
    for seed in range(5):
        obs, info = flat.reset(seed=seed)
        starts.append((obs[2], info["com"][1], flat.gait_phase))
    yaw, y, phase = np.array(starts).T
    assert len(set(np.round(yaw, 6))) == len(set(np.round(y, 6))) == len(set(phase)) == 5
    assert np.abs(yaw).max() <= INIT_YAW_NOISE + 0.01 and np.abs(y).max() <= INIT_Y_NOISE + 0.01


def place(env, xyz=None, rpy=(0.0, 0.0, 0.0), velocity=None):
    r = env.robot
    pos, _ = p.getBasePositionAndOrientation(r.body, physicsClientId=r.client)
    p.resetBasePositionAndOrientation(r.body, xyz or pos, p.getQuaternionFromEuler(rpy),
                                      physicsClientId=r.client)
    if velocity is not None:
        p.resetBaseVelocity(r.body, velocity, velocity, physicsClientId=r.client)


@pytest.mark.parametrize("reason, pose", [
    ("roll", {"rpy": (0.6, 0.0, 0.0)}),
    ("pitch", {"xyz": (0.0, 0.0, 6.0), "rpy": (0.0, 0.8, 0.0)}),          # in free fall
    ("yaw", {"rpy": (0.0, 0.0, 0.3)}),
    ("lateral", {"xyz": (0.0, 0.3, 0.56)}),
    ("physics", {"velocity": [float("nan")] * 3}),
])
def test_each_termination_reason_can_be_triggered(flat, reason, pose):
    flat.reset(seed=0)
    place(flat, **pose)
    obs, _, terminated, truncated, info = flat.step(NEUTRAL)
    assert terminated and not truncated
    assert info["termination_reason"] == reason
    assert flat.observation_space.contains(obs)


def test_the_fast_termination_check_decides_as_the_rule_on_the_whole_robot_com():
    # _check_termination takes the trunk's CoM where the whole robot's cannot matter; at
    # every check of these episodes (they end at the goal, by yaw and laterally) it must agree
    # with the rule given the whole-robot CoM itself.
    env = LaelapsEnv("ramp10")
    fast, reasons, checks = env._check_termination, set(), [0]

    def both():
        reason = fast()
        assert reason == env._termination_reason(env.robot.com(), env.robot.rpy())
        checks[0] += 1
        return reason

    env._check_termination = both
    rng = np.random.default_rng(5)
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        scale = 0.1 * seed                           # from the neutral trot to wild actions
        for _ in range(8):
            obs, _, terminated, _, info = env.step(rng.uniform(-scale, scale, 8))
            if terminated:
                reasons.add(info["termination_reason"])
                break
    env.close()
    assert checks[0] > 1000 and {"goal", "yaw", "lateral"} <= reasons


def test_time_limit_truncates():
    env = gym.make("Laelaps-Flat-v0", max_episode_steps=2)
    env.reset(seed=0)
    env.step(NEUTRAL)
    _, _, terminated, truncated, _ = env.step(NEUTRAL)
    assert truncated and not terminated
    env.close()


def test_same_seed_and_actions_give_identical_trajectories():
    def episode():
        env = LaelapsEnv("ramp10")
        obs, _ = env.reset(seed=7)
        trace = [obs]
        for k in range(3):
            trace.append(env.step(np.full(8, 0.2 * k, np.float32))[0])
        env.close()
        return np.array(trace)

    np.testing.assert_array_equal(episode(), episode())


@pytest.mark.parametrize("bad, match", [(np.full(8, np.nan), "finite"), (np.zeros(7), "shape"),
                                        (np.zeros((2, 4)), "shape")])
def test_bad_actions_raise_naming_the_problem(flat, bad, match):
    flat.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        flat.step(bad)


def test_actions_outside_the_box_are_clipped(flat):
    flat.reset(seed=1)
    big = flat.step(np.full(8, 5.0))[4]["toe_centres"]
    flat.reset(seed=1)
    one = flat.step(np.full(8, 1.0))[4]["toe_centres"]
    np.testing.assert_array_equal(big, one)


def test_info_carries_what_the_figures_need(flat):
    flat.reset(seed=0)
    info = flat.step(NEUTRAL)[4]
    for key in ("com", "rpy", "reward_forward", "reward_drift", "reached_goal",
                "termination_reason", "motor_torques", "toe_centres"):
        assert key in info
    assert info["motor_torques"].shape == (8,) and info["toe_centres"].shape == (8,)


def test_sampling_records_the_step_at_the_asked_rate():
    env = LaelapsEnv("flat", sample_every=0.05)
    env.reset(seed=0)
    samples = env.step(NEUTRAL)[4]["samples"]
    assert samples["t"].shape == (20,) and samples["motor_torques"].shape == (20, 8)
    assert np.abs(samples["motor_torques"]).max() <= 50.0
    env.close()


@pytest.mark.parametrize("env_id", list(envs.ENV_IDS))
def test_every_registered_id_passes_the_checker_and_forgets_its_past(env_id):
    # check_env resets with a seed after episodes, and wants what a fresh env gives. Here,
    # the same: one step after reset(seed=123) on a fresh env, and on one that has walked
    # three random steps first (the downhill start used to remember them, docs/robot.md).
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    used, fresh = gym.make(env_id), gym.make(env_id)
    used.reset(seed=5)
    used.action_space.seed(5)
    for _ in range(3):
        used.step(used.action_space.sample())
    action = np.zeros(8, np.float32)
    after = [e.reset(seed=123)[0] for e in (used, fresh)] + [e.step(action)[0] for e in (used, fresh)]
    np.testing.assert_array_equal(after[0], after[1])
    np.testing.assert_array_equal(after[2], after[3])
    for e in (env, used, fresh):
        e.close()


def test_rgb_array_renders_headless_following_the_robot():
    env = LaelapsEnv("ramp10", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (360, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 10                         # an image, not a blank
    chase = LaelapsEnv("ramp10", render_mode="rgb_array", camera="chase", frame_size=(320, 240))
    chase.reset(seed=0)
    assert chase.render().shape == (240, 320, 3) and not np.array_equal(chase.render()[:240, :320],
                                                                        frame[:240, :320])
    for e in (env, chase):
        e.close()


@pytest.mark.parametrize("kwargs, message", [
    ({"camera": "top"}, "camera must be one of"),
    ({"frame_size": (640,)}, "frame_size must be (width, height)"),
    ({"frame_size": (8, 8)}, "16 to 4096 pixels"),
    ({"frame_every": 0.04}, "frame_every needs render_mode='rgb_array'"),
    ({"render_mode": "rgb_array", "frame_every": 0}, "a positive number of s"),
])
def test_bad_rendering_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        LaelapsEnv("flat", **kwargs)


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def test_two_hundred_resets_keep_memory_flat(flat):
    for seed in range(20):
        flat.reset(seed=seed)
    before = rss_mb()
    for seed in range(200):
        flat.reset(seed=seed)
    assert rss_mb() - before < 5.0


def test_an_action_shorter_than_one_physics_tick_is_refused():
    with pytest.raises(ValueError, match="shorter than one physics tick"):
        LaelapsEnv("flat", action_duration=0.001)


def test_unknown_scenario_and_reward_raise():
    with pytest.raises(ValueError, match="scenario"):
        LaelapsEnv("moon")
    with pytest.raises(ValueError, match="reward"):
        LaelapsEnv("flat", reward="fast")


def test_reset_option_start_yaw_sets_the_heading_and_keeps_the_other_draws():
    # bench_baselines sweeps the start heading: only the heading may change, the placement
    # and the trot's phase must come from the same draws as without the option.
    env = LaelapsEnv("ramp10")
    env.reset(seed=4)
    drawn_phase = env.gait_phase
    obs, _ = env.reset(seed=4, options={"start_yaw": 0.08})
    assert env.gait_phase == drawn_phase
    assert abs(obs[2] - 0.08) < 0.005          # the 10 ms drop barely turns the trunk
    env.close()


@pytest.mark.parametrize("options, match", [({"start_yaw": 0.2}, "yaw limit"),
                                            ({"start_yaw": "0.1"}, "start_yaw"),
                                            ({"yaw": 0.1}, "unknown reset option")])
def test_bad_reset_options_raise_naming_the_problem(flat, options, match):
    with pytest.raises(ValueError, match=match):
        flat.reset(seed=0, options=options)


def test_loading_the_env_prints_nothing_not_even_pybullets_build_time():
    # PyBullet writes "pybullet build time: ..." to stderr as it loads; robot/__init__.py
    # shuts stderr for that moment, so a command's output is its own.
    done = subprocess.run([sys.executable, "-c", "import envs, robot.sim"], capture_output=True,
                          text=True, cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0, done.stderr
    assert (done.stdout, done.stderr) == ("", "")
