"""docs/results/earlier.md, the study's earlier runs, agrees with the run files it reports.

Those runs are kept aside from the verdicts (docs/results.md) and labelled so. The page
quotes `python figures.py RUNS --summary` for each experiment; these tests recompute every
quoted summary from docs/results/runs/, so a number on it cannot drift away from the data
that anyone can redraw the figures from. The final policy of each Fig. 5a run is kept as a
policy file (docs/results/policies/): each one loads and rolls out. The Stable-Baselines3
peer's runs (progress.csv only) are summarised the same way by benchmarks/peer_sb3.py.
"""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from services.summary import summary
from services.policies import load_policy, rollout, rollout_env
from services import folder_contract
from benchmarks import peer_sb3

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
REPORT = RESULTS / "earlier.md"
EXPERIMENTS = {"fig5a": 9, "fig4a": 5, "fig4b": 3, "diag": 1,   # experiment -> its runs
               "fig5a-authors": 9, "ablation": 7, "fig4a-authors": 5, "fig4b-authors": 3,
               "ablation-ddpg": 4, "ablation-ppo": 3}
# Summaries of a part of an experiment's runs: name -> (experiment, run-name prefix).
PARTS = {"fig5a-authors-sac": ("fig5a-authors", "sac-")}
POLICIES = RESULTS / "policies"


def runs_of(experiment):
    return sorted((RESULTS / "runs" / experiment).iterdir())


def quoted_summary(name):
    # In results.md each summary is a fenced block right after "<!-- summary: NAME -->".
    match = re.search(rf"<!-- summary: {name} -->\n```text\n(.*?)```", REPORT.read_text(), re.S)
    assert match, f"no summary block for {name} in {REPORT.name}"
    return match.group(1)


@pytest.mark.parametrize("experiment, n_runs", EXPERIMENTS.items())
def test_every_reported_run_is_kept_complete_and_small(experiment, n_runs):
    runs = runs_of(experiment)
    assert len(runs) == n_runs
    for run in runs:
        assert sorted(p.name for p in run.iterdir()) == ["config.json", "progress.csv"]
        config = json.loads((run / "config.json").read_text())["config"]
        steps = [int(row["step"]) for row in folder_contract.read_progress(run)]
        assert steps == list(range(config["eval_every"], config["total_steps"] + 1,
                                   config["eval_every"])), run.name
        assert config["eval_episodes"] == 10, run.name
        assert sum(p.stat().st_size for p in run.iterdir()) < 20_000


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_the_reports_summary_is_what_figures_prints_from_those_runs(experiment, capsys):
    summary(runs_of(experiment))
    assert capsys.readouterr().out == quoted_summary(experiment)


@pytest.mark.parametrize("name", PARTS)
def test_a_summary_of_part_of_an_experiment_is_what_figures_prints(name, capsys):
    experiment, prefix = PARTS[name]
    summary([run for run in runs_of(experiment) if run.name.startswith(prefix)])
    assert capsys.readouterr().out == quoted_summary(name)


def test_the_peers_summary_is_what_peer_sb3_prints_from_its_runs(capsys):
    runs = runs_of("peer-sb3")
    assert [run.name for run in runs] == ["sb3-ddpg-s0", "sb3-ppo-s0", "sb3-sac-s0"]
    assert all([p.name for p in run.iterdir()] == ["progress.csv"] for run in runs)
    peer_sb3.summary(runs)
    assert capsys.readouterr().out == quoted_summary("peer-sb3")


def test_a_peer_runs_config_says_what_ran_sb3s_version_and_the_numerics():
    # SB3's default SAC beside the paper's settings (docs/results/plan.md, addendum (b)):
    # validated as ours, on our budget, its config.json as provenance-complete as ours.
    settings = peer_sb3.settings("sac-default", 3, 20_000)
    assert (settings["peer"], settings["algo"], settings["seed"], settings["total_steps"]) == \
        ("stable-baselines3", "sac-default", 3, 20_000)
    assert (settings["eval_every"], settings["eval_episodes"]) == (500, 10)
    assert "stable-baselines3" in settings["versions"] and settings["git_commit"]
    assert settings["numerics"]["mode"] == "portable"


def test_there_is_one_kept_policy_per_fig5a_run():
    # sac-Laelaps-Ramp10-v0-s0 -> sac-s0.pt; sac-authors-Laelaps-Ramp10-v0-s0 -> sac-authors-s0.pt
    names = {f"{run.name.split('-Laelaps')[0]}-s{run.name.rsplit('-s', 1)[1]}.pt"
             for experiment in ("fig5a", "fig5a-authors") for run in runs_of(experiment)}
    assert {p.name for p in POLICIES.glob("*.pt")} == names


@pytest.mark.parametrize("policy", sorted(POLICIES.glob("*.pt")), ids=lambda p: p.stem)
def test_every_kept_policy_is_small_loads_and_rolls_out_an_episode(policy):
    assert policy.stat().st_size < 1e6
    act, settings = load_policy(policy)
    env = rollout_env(settings["env"])
    summary, _ = rollout(env, act, seed=100)
    env.close()
    assert summary["steps"] >= 1 and np.isfinite(summary["return"])


def test_the_peer_figure_is_redrawn_from_the_kept_runs_without_training(tmp_path, monkeypatch,
                                                                        capsys):
    # --redraw needs neither Stable-Baselines3 nor any training: the kept files suffice.
    png = tmp_path / "peer.png"
    runs = RESULTS / "runs"
    monkeypatch.setattr("sys.argv", ["peer_sb3", "--redraw", "--out", str(runs / "peer-sb3"),
                                     "--ours", str(runs / "fig5a"), "--png", str(png)])
    peer_sb3.main()
    assert png.stat().st_size > 10_000
    assert "sb3-sac-s0" in capsys.readouterr().out


def test_the_two_sacs_table_is_what_their_progress_files_say():
    # docs/results/earlier.md, section 7: per seed, validations at or above the neutral action's
    # 2.855, and the entropy and q_mean at the last validation.
    def row(experiment, prefix):
        out = []
        for run in runs_of(experiment):
            if run.name.startswith(prefix):
                rows = folder_contract.read_progress(run)
                out.append((sum(r["eval_return"] >= 2.855 for r in rows),
                            round(rows[-1]["entropy"], 2), round(rows[-1]["q_mean"], 2)))
        return out
    assert row("fig5a", "sac") == [(9, -20.31, 5.03), (8, -16.36, 3.02), (14, -18.51, 4.78)]
    assert row("fig5a-authors", "sac") == [(0, 11.35, 0.59), (9, 11.35, 0.55), (1, 11.36, 0.46)]
    text = REPORT.read_text()
    assert "| 9, 8, 14 | 0, 9, 1 |" in text and "−20.3, −16.4, −18.5 nats | 11.35, 11.35, 11.36" in text
