"""The checks of the labs' "Build it" exercises: they test a student's own code.

Marked `build`, they stay out of the default run: on the repository as shipped, the
student's part is a skeleton and they fail (`python -m labs.check N --build` runs them).
tests/test_lab_exercises.py shows in CI that each fails on the skeleton and passes on
the answer key's code (docs/labs/answers/).
"""
from pathlib import Path

import gymnasium as gym
import matplotlib.figure
import numpy as np
import pytest

import envs
from algos.core import episode
from envs.terrain import BLOCK_LENGTH, SCENARIOS
from services.folder_contract import read_progress

# The rerun's seed-0 runs of Fig. 5a, whose first rows docs/algorithms/*.md quote.
DIAGNOSTICS = Path(__file__).resolve().parents[1] / "docs" / "results" / "rerun" / "fig5a"
STEER_SEEDS = range(50_000, 50_020)    # docs/env.md's baseline episodes
STEER_GOALS = 15      # neutral: 11 of 20; the best searched constant (docs/env.md) 13; hand-made 18


@pytest.mark.lab3
@pytest.mark.build
def test_your_steering_law_climbs_the_ramp_more_often_than_any_constant_action():
    from labs.steering import steer
    action = np.asarray(steer(np.zeros(6, np.float32)))
    assert action.shape == (8,) and np.all(np.abs(action) <= 1), (
        f"steer(obs) returned {action!r}: the env takes 8 numbers in [-1, 1]")
    env = gym.make("Laelaps-Ramp10-v0")
    goals = sum(episode(env, steer, seed)[2]["reached_goal"] for seed in STEER_SEEDS)
    assert goals >= STEER_GOALS, (
        f"your law reached the top in {goals} of {len(STEER_SEEDS)} episodes; the neutral "
        f"trot does in 11, the best constant of docs/env.md's search in 13, and this check asks for "
        f"{STEER_GOALS}. Each start turns the robot a little (docs/env.md, 'Reset and "
        "randomness'), and a trot that goes straight leaves the corridor: read the yaw, and "
        "lean the robot against it with the legs' depth (y_c)")


def two_runs():
    return [DIAGNOSTICS / "ddpg-Laelaps-Ramp10-v0-s0", DIAGNOSTICS / "sac-Laelaps-Ramp10-v0-s0"]


@pytest.mark.lab4
@pytest.mark.build
def test_your_plot_draws_one_labelled_line_per_run_with_the_columns_values(tmp_path):
    from labs.diagnostic import plot_column
    fig = plot_column(two_runs(), "q_mean", tmp_path / "q.png")
    assert (tmp_path / "q.png").read_bytes()[:4] == b"\x89PNG", "no PNG written to path"
    assert isinstance(fig, matplotlib.figure.Figure), (
        f"plot_column returned {type(fig).__name__}, not the matplotlib Figure it drew: "
        "return the `fig` of plt.subplots(), so that a caller can look at its lines")
    lines = [line for ax in fig.axes for line in ax.get_lines()]
    assert len(lines) == 2, f"{len(lines)} lines drawn for 2 runs"
    for line, run in zip(lines, two_runs()):
        rows = read_progress(run)
        assert line.get_label() == run.name, (
            f"the line of {run.name} is labelled {line.get_label()!r}: label it with the run "
            "folder's name, so that a reader knows which run is which")
        np.testing.assert_array_equal(line.get_xdata(), [row["step"] for row in rows],
                                      err_msg="x must be each row's step")
        np.testing.assert_array_equal(line.get_ydata(), [row["q_mean"] for row in rows],
                                      err_msg="y must be the column's values")


@pytest.mark.lab4
@pytest.mark.build
def test_your_plot_refuses_a_column_a_run_does_not_have_naming_both(tmp_path):
    from labs.diagnostic import plot_column
    ppo = DIAGNOSTICS / "ppo-Laelaps-Ramp10-v0-s0"           # PPO has no Q network
    with pytest.raises(ValueError) as err:
        plot_column([*two_runs(), ppo], "q_mean", tmp_path / "q.png")
    assert "q_mean" in str(err.value) and ppo.name in str(err.value), (
        f"the message {str(err.value)!r} must name the column and the run without it")


@pytest.mark.lab8
@pytest.mark.build
def test_your_ramp12_scenario_is_a_12_degree_ramp_two_blocks_long():
    assert "ramp12" in SCENARIOS, "envs/terrain.py: SCENARIOS has no scenario 'ramp12'"
    ramp = SCENARIOS["ramp12"]
    assert ramp.name == "ramp12"
    # The whole profile, not its top alone: one block at 24.6° reaches the same height.
    dx, dz = np.diff(ramp.profile(), axis=0).T
    angles, lengths = np.degrees(np.arctan2(dz, dx)), np.hypot(dx, dz)
    assert np.allclose(angles, 12.0), (
        f"'ramp12' rises at {np.round(angles, 1).tolist()} degrees: a 12 degree ramp rises at "
        "12 degrees from its foot to its top")
    assert lengths.sum() == pytest.approx(2 * BLOCK_LENGTH), (
        f"'ramp12' is {lengths.sum():.3f} m long along the slope: two blocks are "
        f"{2 * BLOCK_LENGTH:.3f} m, as the training ramp's")


@pytest.mark.lab8
@pytest.mark.build
def test_your_ramp12_scenario_has_an_env_id_with_the_training_time_limit():
    ids = [env_id for env_id, (scenario, _) in envs.ENV_IDS.items() if scenario == "ramp12"]
    assert ids == ["Laelaps-Ramp12-v0"], (
        f"envs/__init__.py: ENV_IDS names 'ramp12' in {ids}; give it one id, "
        "Laelaps-Ramp12-v0, so that `evaluate.py --scenario ramp12` finds it")
    env = gym.make("Laelaps-Ramp12-v0")
    assert env.spec.max_episode_steps == 30, "the training ramp's time limit: 30 steps"
    env.reset(seed=0)
    assert env.unwrapped.scenario.name == "ramp12"
    env.close()
