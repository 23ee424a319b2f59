"""evaluate.py: rollouts of a run, the baseline row, videos, policy files, sliders."""
import dataclasses
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import evaluate
import train
from services.policies import load_policy, rollout, rollout_env
from algos import ALGOS
from envs.laelaps_env import action_to_centres, centres_to_action
from tests import forked

run = forked.run    # train.py / evaluate.py / figures.py, forked (tests/forked.py)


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


def fake_run(folder, algo="sac", **config):
    """A run folder with config.json alone, as a run planned and never started has it."""
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({
        "algo": algo, "env": "Laelaps-Ramp10-v0",
        "config": dataclasses.asdict(ALGOS[algo].config(**config))}))
    return folder


def refused(argv, capsys, main=evaluate.main):
    """(exit status, stderr) of a command's main (evaluate.py's) in this process."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exit:           # argparse's own errors
        code = exit.code
    return code, capsys.readouterr().err


# Bad input, by class: one line on stderr, exit status 2, before any rollout.
BAD_INPUT = {
    "options": [
        (["nowhere"], "is not a run folder"),
        ([], "give a run folder"),
        (["--episodes", "0", "--policy", "neutral"], "--episodes must be positive"),
        (["--seed", "-1", "--policy", "neutral"], "--seed must be non-negative"),
        (["--policy", "neutral", "--env", "Nope-v1"], "unknown env id"),
        (["--policy", "neutral", "--env", "Laelaps-Flat-v0", "--scenario", "long"], "not both"),
        (["--policy", "feedback", "--env", "Pendulum-v1"], "not a Laelaps env"),
        (["--policy", "neutral", "--env", "CartPole-v1"], "action space is Discrete(2), not a Box"),
        (["--policy", "neutral", "--interactive"], "do different things"),
        (["{sac}", "--policy", "neutral"], "--policy takes no run folder"),
    ],
    "output paths": [
        (["--policy", "neutral", "--video", "x.avi"], "name the file .gif, or .mp4"),
        (["--policy", "neutral", "--video", "v.gif", "--fps", "0"], "--fps must lie in [1, 100]"),
        (["--policy", "neutral", "--video", "v.gif", "--speed", "0"], "--speed must lie in"),
        (["--policy", "neutral", "--env", "Pendulum-v1", "--video", "v.gif"], "films Laelaps II"),
        (["--policy", "neutral", "--video", "v.gif", "--gui"], "give one of them"),
        (["--policy", "neutral", "--video", "/nowhere/v.gif"], "the folder /nowhere does not exist"),
        (["--policy", "neutral", "--video", "{gif_folder}"], "is a folder, not a file name"),
        (["--policy", "neutral", "--video", "{tmp}/" + "x" * 300 + ".gif"], "longer than 255 bytes"),
    ],
    "run folders": [
        (["{sac}", "--env", "CartPole-v1"], "trained on Laelaps-Ramp10-v0, whose observation_space"),
        (["{sac}", "--env", "Pendulum-v1"], "trained on Laelaps-Ramp10-v0, whose observation_space"),
        (["{planned}"], "no checkpoint at"),
    ],
    "policy files": [
        (["{sac}", "--export-policy", "{tmp}/p.txt"], "p.txt: name the file .pt"),
        (["{sac}", "{ppo}", "--export-policy", "{tmp}/p.pt"], "takes one run folder"),
        (["{sac}", "--export-policy", "/nowhere/p.pt"], "the folder /nowhere does not exist"),
        (["{sac}", "--export-policy", "{tmp}/p.pt", "--policy", "neutral"], "do different things"),
        (["{sac}/checkpoint.pt"], "is not a policy file"),
        (["{module_policy}"], "is not a registered env id"),
        (["{pickled_policy}"], "cannot read policy"),
        (["{weightless}"], "it holds no weights (its part 'policy' is missing"),
    ],
}


@pytest.fixture(scope="module")
def policies(runs):
    """Each run's policy file, written by --export-policy."""
    files = {algo: runs / f"{algo}.pt" for algo in ("sac", "ppo")}
    for algo, path in files.items():
        assert evaluate.main([str(runs / algo), "--export-policy", str(path)]) == 0
    return files


@pytest.fixture
def folders(runs, policies, tmp_path):
    (tmp_path / "v.gif").mkdir()
    exported = torch.load(policies["sac"], weights_only=True)
    torch.save({**exported, "env": "hook:Laelaps-Ramp10-v0"}, tmp_path / "module.pt")
    torch.save({**exported, "extra": Path("pickled")}, tmp_path / "pickled.pt")
    torch.save({k: v for k, v in exported.items() if k != "policy"}, tmp_path / "weightless.pt")
    return {"sac": runs / "sac", "ppo": runs / "ppo", "tmp": tmp_path,
            "planned": fake_run(tmp_path / "planned"), "gif_folder": tmp_path / "v.gif",
            "sac_policy": policies["sac"], "module_policy": tmp_path / "module.pt",
            "pickled_policy": tmp_path / "pickled.pt", "weightless": tmp_path / "weightless.pt"}


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_an_exported_policy_is_under_a_megabyte_and_acts_as_its_run(runs, policies, algo):
    assert policies[algo].stat().st_size < 1e6          # SAC's 500-400 network: about 0.85 MB
    env = rollout_env("Laelaps-Ramp10-v0")
    from_run, _ = rollout(env, load_policy(runs / algo)[0], seed=100)
    from_file, _ = rollout(env, load_policy(policies[algo])[0], seed=100)
    env.close()
    assert from_file == from_run


@pytest.mark.parametrize("args, message", [case for cases in BAD_INPUT.values() for case in cases],
                         ids=[f"{kind}: {' '.join(args)[:60]}" for kind, cases in BAD_INPUT.items()
                              for args, _ in cases])
def test_bad_input_is_one_line_before_any_rollout(folders, capsys, args, message):
    code, err = refused([a.format(**folders) for a in args], capsys)
    assert code == 2 and message in err
    assert len([line for line in err.splitlines() if "error" in line]) == 1     # one line


def broken_copy(run, tmp_path, name, change):
    """A copy of a run folder with one file changed by change(path)."""
    copy = tmp_path / name
    shutil.copytree(run, copy)
    change(copy)
    return copy


def edit_config(edit):
    def change(run):
        settings = json.loads((run / "config.json").read_text())
        (run / "config.json").write_text(json.dumps(edit(settings)))
    return change


def edit_checkpoint(edit):
    def change(run):
        state = torch.load(run / "checkpoint.pt", weights_only=True)
        torch.save(edit(state), run / "checkpoint.pt")
    return change


def without(d, key):
    return {k: v for k, v in d.items() if k != key}


UNTRUSTED = [
    (edit_config(lambda s: [s]), "holds a list, not the settings of a run"),
    (edit_config(lambda s: {**s, "algo": "a2c"}), "'algo' is 'a2c'"),
    (edit_config(lambda s: {**s, "config": without(s["config"], "gamma")}),
     "missing field(s) ['gamma']"),
    (edit_config(lambda s: {**s, "config": {**s["config"], "zeta": 1}}), "unknown field(s) ['zeta']"),
    (edit_config(lambda s: {**s, "config": {**s["config"], "hidden": "big"}}),
     "SACConfig.hidden must be one or more positive integers"),
    (edit_config(lambda s: {**s, "config": {**s["config"], "gamma": "high"}}),
     "SACConfig.gamma must be a finite number"),
    (lambda run: (run / "config.json").write_text("{not json"), "cannot read"),
    (edit_checkpoint(lambda s: {**s, "config": {**s["config"], "ou_theta": 0.15}}),
     "its checkpoint.pt is not of the run that its config.json describes"),
    (edit_checkpoint(lambda s: {**s, "agent": {**s["agent"], "pi": {}}}),
     "the checkpoint does not fit this config's networks"),
    (edit_checkpoint(lambda s: {**s, "agent": {**s["agent"], "pi": {
        k: torch.zeros(3, 3) for k in s["agent"]["pi"]}}}),
     "the checkpoint does not fit this config's networks"),
    (edit_checkpoint(lambda s: without(s, "agent")), "the checkpoint does not fit"),
    (edit_checkpoint(lambda s: {**s, "agent": {**s["agent"], "pi": {
        k: torch.full_like(v, float("nan")) for k, v in s["agent"]["pi"].items()}}}),
     "the weights of its pi are not all finite (nan or inf)"),
]
@pytest.mark.parametrize("change, message", UNTRUSTED)
def test_a_broken_or_foreign_run_folder_is_one_line(runs, tmp_path, capsys, change, message):
    run = broken_copy(runs / "sac", tmp_path, "run", change)
    code, err = refused([run, "--episodes", "1"], capsys)
    assert code == 2 and message in err, err


def test_a_window_without_a_display_is_refused_not_hung(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    for args in (["--policy", "neutral", "--gui"], ["--interactive"]):
        code, err = refused(args, capsys)
        assert code == 2 and "the PyBullet window needs a display: DISPLAY is not set" in err


def test_slider_values_map_back_to_the_action_that_gives_them():
    # The interactive mode's sliders are in metres; the env wants actions in [-1, 1].
    action = np.array([0.5, -1.0, -0.2, 0.3, 1.0, 0.0, -1.0, 1.0], dtype=np.float32)
    x_c, y_c = action_to_centres(action)
    np.testing.assert_allclose(centres_to_action(x_c, y_c), action, atol=1e-6)


def test_wilson_interval_of_a_goal_rate_by_hand_and_at_the_edges():
    from services.stats import wilson_interval
    # 11 of 20: centre (0.55 + 1.96²/40) / (1 + 1.96²/20), half-width from the same terms.
    low, high = wilson_interval(11, 20)
    assert (round(low, 3), round(high, 3)) == (0.342, 0.742)
    assert wilson_interval(0, 20)[0] == 0.0 < wilson_interval(0, 20)[1]
    assert wilson_interval(20, 20)[1] == 1.0 > wilson_interval(20, 20)[0]
    # With 100 episodes the interval is about half as wide as with 20.
    assert np.ptp(wilson_interval(55, 100)) < 0.55 * np.ptp(wilson_interval(11, 20))


def needs_a_missing_package():
    raise gym.error.DependencyNotInstalled("Box9D is not installed, pip install box9d")


gym.register("NeedsAMissingPackage-v0", entry_point=needs_a_missing_package)


@pytest.mark.parametrize("main, args", [
    (evaluate.main, ["{sac}", "--env", "NeedsAMissingPackage-v0"]),
    (train.main, ["--algo", "sac", "--env", "NeedsAMissingPackage-v0", "--out", "{tmp}/r"]),
])
def test_an_env_this_machine_cannot_make_is_one_line(folders, capsys, main, args):
    # gymnasium's own error for an env whose package is missing (Box2D's, MuJoCo's): a
    # usage error that names the env and the package, not "unexpected ..., a bug".
    code, err = refused([a.format(**folders) for a in args], capsys, main)
    assert code == 2 and "env 'NeedsAMissingPackage-v0' cannot be made here: Box9D is not " \
                         "installed" in err, err
    assert not (folders["tmp"] / "r").exists()
