"""evaluate.py: rollouts of a run, the baseline row, videos, the paper's figures, sliders."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import evaluate
from envs.laelaps_env import action_to_centres, centres_to_action

ROOT = Path(__file__).resolve().parents[1]


def run(script, *args, timeout=300):
    return subprocess.run([sys.executable, script, *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two tiny training runs on the training ramp: SAC and PPO."""
    out = tmp_path_factory.mktemp("runs")
    for algo, extra in (("sac", ["--set", "update_after=5"]),
                        ("ppo", ["--set", "rollout_steps=16", "--set", "minibatch_size=8",
                                 "--set", "epochs=2"])):
        result = run("train.py", "--algo", algo, "--steps", 20, "--out", out / algo,
                     "--set", "eval_every=10", "--set", "eval_episodes=1", *extra)
        assert result.returncode == 0, result.stderr
    return out


def test_rolls_out_a_run_and_reports_each_episode(runs):
    result = run("evaluate.py", runs / "sac", "--episodes", 2)
    assert result.returncode == 0, result.stderr
    assert "trained on Laelaps-Ramp10-v0" in result.stdout
    assert "episode  seed    return  distance [m]  goal   steps  ended by" in result.stdout
    assert "reached the goal" in result.stdout


def test_evaluates_on_another_scenario(runs):
    result = run("evaluate.py", runs / "ppo", "--scenario", "varying", "--episodes", 1)
    assert result.returncode == 0, result.stderr
    assert "Laelaps-VaryingRamp-v0: 1 episode(s)" in result.stdout


def test_neutral_policy_baseline_reaches_the_goal_on_flat_ground():
    # Seed 50000 starts nearly straight; other seeds' heading errors can carry even the flat
    # trot out of the corridor (docs/env.md).
    result = run("evaluate.py", "--policy", "neutral", "--env", "Laelaps-Flat-v0", "--episodes", 1,
                 "--seed", 50_000)
    assert result.returncode == 0, result.stderr
    assert "reached the goal 1/1" in result.stdout


def test_feedback_baseline_runs_on_the_training_ramp():
    result = run("evaluate.py", "--policy", "feedback", "--episodes", 1)
    assert result.returncode == 0, result.stderr
    assert "Laelaps-Ramp10-v0: 1 episode(s)" in result.stdout


def test_writes_a_gif_headless(tmp_path):
    gif = tmp_path / "neutral.gif"
    result = run("evaluate.py", "--policy", "neutral", "--env", "Laelaps-Flat-v0", "--episodes", 1,
                 "--video", gif)
    assert result.returncode == 0, result.stderr
    assert gif.read_bytes()[:6] == b"GIF89a"


def test_summary_reports_each_run_and_each_algorithm(runs):
    result = run("evaluate.py", runs / "sac", runs / "ppo", "--summary")
    assert result.returncode == 0, result.stderr
    assert "first >= 3.0" in result.stdout
    assert "sac: reached 3.0 in" in result.stdout and "ppo: reached 3.0 in" in result.stdout


def test_draws_the_papers_figures_from_runs(runs, tmp_path):
    result = run("evaluate.py", runs / "sac", runs / "ppo", "--fig5a", tmp_path / "fig5a.png",
                 "--fig5b", tmp_path / "fig5b.png")
    assert result.returncode == 0, result.stderr
    result = run("evaluate.py", runs / "sac", "--fig6", tmp_path / "fig6")
    assert result.returncode == 0, result.stderr
    assert "max |RH torque|" in result.stdout
    for name in ("fig5a.png", "fig5b.png", "fig6a.png", "fig6b.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def fake_run(folder, algo="sac", **config):
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({
        "algo": algo, "env": "Laelaps-Ramp10-v0",
        "config": {"seed": 0, "inv_alpha": 150.0, "optimizer": "adam", **config}}))
    return folder


def test_fig4_groups_a_sweep_by_the_field_its_runs_differ_in(tmp_path):
    a500 = fake_run(tmp_path / "a", inv_alpha=500.0)
    a15 = fake_run(tmp_path / "b", inv_alpha=15.0)
    a15_s1 = fake_run(tmp_path / "c", inv_alpha=15.0, seed=1)
    groups = evaluate.group_by_setting([a500, a15, a15_s1])
    assert groups == {"inv_alpha=15.0": [a15, a15_s1], "inv_alpha=500.0": [a500]}   # numeric order


def test_fig4_refuses_runs_that_differ_only_in_seed_or_algorithm(tmp_path):
    s0, s1 = fake_run(tmp_path / "s0"), fake_run(tmp_path / "s1", seed=1)
    with pytest.raises(evaluate.UsageError, match="nothing but the seed"):
        evaluate.group_by_setting([s0, s1])
    with pytest.raises(evaluate.UsageError, match="one algorithm, not ddpg, sac"):
        evaluate.group_by_setting([s0, fake_run(tmp_path / "d", algo="ddpg")])


@pytest.mark.parametrize("args, message", [
    (["nowhere"], "is not a run folder"),
    (["--policy", "neutral", "--env", "Nope-v1"], "unknown env id"),
    (["--policy", "neutral", "--video", "x.mp4"], "name the file .gif"),
    (["--episodes", "0", "--policy", "neutral"], "--episodes must be positive"),
    (["--policy", "feedback", "--env", "Pendulum-v1"], "not a Laelaps env"),
    ([], "give a run folder"),
    (["--fig4", "fig4.png"], "--fig4 needs run folders"),
])
def test_bad_input_is_refused_with_a_clear_error(args, message):
    result = run("evaluate.py", *args)
    assert result.returncode == 2 and message in result.stderr


def test_slider_values_map_back_to_the_action_that_gives_them():
    # The interactive mode's sliders are in metres; the env wants actions in [-1, 1].
    action = np.array([0.5, -1.0, -0.2, 0.3, 1.0, 0.0, -1.0, 1.0], dtype=np.float32)
    x_c, y_c = action_to_centres(action)
    np.testing.assert_allclose(centres_to_action(x_c, y_c), action, atol=1e-6)
