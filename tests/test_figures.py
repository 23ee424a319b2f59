"""figures.py: the summary and the paper's figures, from real run folders; its bad input."""
from pathlib import Path

import pytest

import figures
from services.cli import UsageError
from services.summary import group_by_setting
from tests.test_evaluate import broken_copy, fake_run, folders, policies, refused, run, runs  # noqa: F401


def test_fig5a_baseline_lines_are_what_the_baselines_score_on_the_validation_episodes():
    # The two horizontal lines of Fig. 5a: every run validates on these 10 episodes, so a
    # curve under the neutral line has not learnt to use what it observes.
    import gymnasium as gym
    from algos.core import validate
    from algos.training_run import VALIDATION_SEED
    from algos.sac import SACConfig
    from envs import baselines
    from envs.baselines import neutral, yaw_feedback
    env = gym.make("Laelaps-Ramp10-v0")
    levels = baselines.VALIDATION_LEVELS
    for policy, label in ((neutral, "neutral action"), (yaw_feedback, "hand-made feedback")):
        ret, _ = validate(env, policy, SACConfig().eval_episodes, VALIDATION_SEED)
        assert levels[f"{label}, same 10 episodes"] == pytest.approx(ret, abs=5e-4), label
    env.close()


def test_summary_reports_each_run_and_each_algorithm(runs):
    result = run("figures.py", runs / "sac", runs / "ppo", "--summary")
    assert result.returncode == 0, result.stderr
    assert "first >= 3.0" in result.stdout
    assert "sac: reached 3.0 in" in result.stdout and "ppo: reached 3.0 in" in result.stdout


def test_compare_prints_statistics_over_seeds_and_p_per_pair_without_a_verdict(runs, tmp_path):
    csv = tmp_path / "per-seed.csv"
    result = run("figures.py", runs / "sac", runs / "ppo", "--compare", "--budget", 20,
                 "--csv", csv)
    assert result.returncode == 0, result.stderr
    assert "2 group(s): ppo n = 1, sac n = 1; every run judged on its first 20 steps" \
        in result.stdout
    assert "mean validation return, steps 5-20" in result.stdout
    # One seed against one: both splits are as extreme as the observed, p = 1; these are
    # secondary comparisons, so no line says "holds" or "ahead".
    assert "P(ppo > sac) = " in result.stdout and ", p = 1\n" in result.stdout
    assert "ahead" not in result.stdout and "holds" not in result.stdout
    # The per-seed values behind it, one row per group and seed, as printed; no distance
    # from a median curve of one run.
    header, *rows = csv.read_text().splitlines()
    assert header == "group,seed,mean_return,share_at_top,first_at_top"
    assert [row.split(",")[:2] for row in rows] == [["ppo", "0"], ["sac", "0"]]
    mean_ppo = float(rows[0].split(",")[2])
    assert f"ppo  {mean_ppo:6.3f} " in result.stdout


def test_verdicts_print_the_familys_table_and_need_a_study_folder(runs):
    rerun = Path(figures.__file__).parent / "docs" / "results" / "rerun"
    result = run("figures.py", rerun, "--verdicts")
    assert result.returncode == 0, result.stderr
    glance, table = result.stdout.split("\n\n")
    assert glance.startswith("| paper's claim | paper's equations | authors' code |")
    assert len(glance.splitlines()) == 2 + 7 and len(table.splitlines()) == 2 + 14
    assert "| Holm p | BH p | verdict |" in table.splitlines()[0]
    wrong = run("figures.py", runs / "sac", "--verdicts")
    assert wrong.returncode == 2 and "is no study folder: it has no fig5a/" in wrong.stderr
    both = run("figures.py", rerun, "--verdicts", "--compare")
    assert both.returncode == 2 and "not --compare" in both.stderr


@pytest.mark.recorded_bits
def test_goals_counts_each_policys_goals_as_its_kept_rollouts_say(monkeypatch, capsys):
    # Three episodes of the training ramp per policy (seeds 100-102), where --goals plays
    # the plan's 20 + 10 + 10; the kept rollouts of the rerun say which ended at the goal.
    rerun = Path(figures.__file__).parent / "docs" / "results" / "rerun"
    names = ("sac-s0", "sac-s1")
    kept = []
    for name in names:
        lines = (rerun / "rollouts" / f"{name}.txt").read_text().splitlines()
        rows = [line.split() for line in lines if line.split()[1:2] in (["100"], ["101"], ["102"])]
        kept.append(sum(row[4] == "yes" for row in rows[:3]))
    monkeypatch.setattr(figures, "GOAL_EPISODES", {"Laelaps-Ramp10-v0": 3})
    counted = figures.goals_of_groups([rerun / "policies" / f"{name}.pt" for name in names])
    assert [v["goals_Laelaps-Ramp10-v0"] for v in counted.values()] == kept
    assert [(v["group"], v["seed"]) for v in counted.values()] == [("sac", 0), ("sac", 1)]
    out = capsys.readouterr().out
    assert "1 group(s): sac n = 2; intervals: 95 % over seeds (policies)" in out
    assert "goal rate on Laelaps-Ramp10-v0, 3 episodes per policy" in out
    assert f"seeds: {kept[0] / 3:.3f} {kept[1] / 3:.3f}" in out


def test_draws_the_papers_figures_from_runs(runs, tmp_path):
    result = run("figures.py", runs / "sac", runs / "ppo", "--fig5a", tmp_path / "fig5a.png",
                 "--fig5b", tmp_path / "fig5b.png")
    assert result.returncode == 0, result.stderr
    result = run("figures.py", runs / "sac", "--fig6", tmp_path / "fig6")
    assert result.returncode == 0, result.stderr
    assert "max |RH torque|" in result.stdout
    for name in ("fig5a.png", "fig5b.png", "fig6a.png", "fig6b.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def test_a_budget_cuts_the_drawn_curves_to_their_first_steps(runs):
    # --fig4 and --fig5a with --budget draw what --compare judges: the steps up to it.
    from services.plots import validation_curves
    assert [steps for steps, _ in validation_curves([runs / "sac", runs / "ppo"])] == [[10, 20]] * 2
    (steps, returns), = validation_curves([runs / "sac"], budget=15)
    assert steps == [10] and len(returns) == 1


def test_fig4_draws_the_baselines_lines_as_fig5a_does():
    # Lab 5's and lab 6's curves are read against the neutral action, so --fig4 draws it
    # (and the hand-made feedback) where the runs validate on their episodes.
    from envs import baselines
    runs = sorted((Path(__file__).resolve().parents[1] / "docs" / "results" / "rerun"
                   / "fig4a").glob("*-s0-*"))
    assert len(runs) == 4
    assert figures.fig4_references(runs)["levels"] == baselines.VALIDATION_LEVELS


def test_fig4_groups_a_sweep_by_the_field_its_runs_differ_in(tmp_path):
    a500 = fake_run(tmp_path / "a", inv_alpha=500.0)
    a15 = fake_run(tmp_path / "b", inv_alpha=15.0)
    a15_s1 = fake_run(tmp_path / "c", inv_alpha=15.0, seed=1)
    groups = group_by_setting([a500, a15, a15_s1])
    assert groups == {"inv_alpha=15.0": [a15, a15_s1], "inv_alpha=500.0": [a500]}   # numeric order


def test_fig4_names_the_authors_form_in_two_words_not_by_every_field_it_sets(tmp_path):
    # Lab 5's task 5: the paper's equations, one field of the authors' code, and the whole
    # preset. A legend of the eight fields the preset sets would cover the curves.
    from algos import ALGOS
    paper = fake_run(tmp_path / "paper")
    fixed = fake_run(tmp_path / "fixed", fixed_std=True)
    authors = fake_run(tmp_path / "authors", **ALGOS["sac"].authors)
    assert sorted(group_by_setting([paper, fixed, authors])) == \
        ["authors' code", "fixed_std=True", "paper's equations"]
    # A sweep within the authors' form names what it sweeps, as any sweep does.
    swept = fake_run(tmp_path / "a15", **ALGOS["sac"].authors, inv_alpha=15.0)
    assert sorted(group_by_setting([authors, swept])) == ["inv_alpha=15.0", "inv_alpha=150.0"]


def test_fig4_takes_a_longer_run_of_the_same_setting_into_its_group(tmp_path):
    # The plan's Fig. 4b: Adam's runs are the first 4000 steps of the 20K-step Fig. 5a runs.
    sgd = fake_run(tmp_path / "sgd", algo="ddpg", optimizer="sgd", total_steps=4000)
    adam = fake_run(tmp_path / "adam", algo="ddpg", total_steps=20_000)
    assert group_by_setting([sgd, adam]) == {"optimizer=adam": [adam], "optimizer=sgd": [sgd]}


def test_fig4_refuses_runs_that_differ_only_in_seed_or_algorithm(tmp_path):
    s0, s1 = fake_run(tmp_path / "s0"), fake_run(tmp_path / "s1", seed=1)
    with pytest.raises(UsageError, match="nothing but the seed"):
        group_by_setting([s0, s1])
    with pytest.raises(UsageError, match="one algorithm, not ddpg, sac"):
        group_by_setting([s0, fake_run(tmp_path / "d", algo="ddpg")])


# Bad input: one line on stderr, exit status 2, before any rollout or figure.
BAD_INPUT = [
    (["{sac}"], "give a figure: --summary, --compare, --goals, --fig4, --fig5a, --fig5b, --fig6"),
    (["{sac}", "--summary", "--budget", "10"], "--budget is an option of --compare, --fig4"),
    (["{sac}", "--fig5a", "{tmp}/f.png", "--from", "10"], "--from is an option of --compare"),
    (["{sac}", "--summary", "--csv", "s.csv"], "--csv writes the values of --compare or --goals"),
    (["{sac}", "--compare", "--budget", "0"], "--budget must be positive"),
    (["{sac}", "--compare", "--budget", "10", "--from", "20"], "--from 20 lies past --budget 10"),
    (["nowhere", "--summary"], "is not a run folder"),
    (["{sac}", "{ppo}", "--fig6", "{tmp}/f"], "--fig6 takes one run folder"),
    (["{sac}", "--fig5b", "{tmp}/f.png", "--env", "Pendulum-v1"], "not a Laelaps env"),
    (["{sac}", "--fig5b", "{tmp}/f.png", "--env", "Laelaps-Flat-v0", "--scenario", "long"], "not both"),
    (["{sac}", "--summary", "--band", "t"], "--band is the band of --fig5a or --fig4"),
    (["{sac}", "--fig5a", "/nowhere/f.png"], "--fig5a /nowhere/f.png: the folder /nowhere"),
    (["{sac}", "--fig6", "/nowhere/f"], "--fig6 /nowhere/fa.png: the folder /nowhere"),
    (["{sac}", "--fig5b", "{tmp}/" + "x" * 300 + ".png"], "longer than 255 bytes"),
    (["{sac}", "--fig5a", "{tmp}/f.png", "--fig5b", "{tmp}/f.png"], "name the same file"),
    (["{planned}", "--summary"], "has no validation yet (no progress.csv)"),
    (["{sac_policy}", "--fig5a", "{tmp}/f.png"], "holds a policy, not a run's validations"),
]


@pytest.mark.parametrize("args, message", BAD_INPUT, ids=[" ".join(a)[:60] for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_before_any_figure(folders, capsys, args, message):
    code, err = refused([a.format(**folders) for a in args], capsys, figures.main)
    assert code == 2 and message in err, err
    assert len([line for line in err.splitlines() if "error" in line]) == 1     # one line


BROKEN_PROGRESS = [
    (lambda run: (run / "progress.csv").write_text(""), "has no validation yet"),
    (lambda run: (run / "progress.csv").write_text("step,eval_return\n10,1.0\n10,2.0\n"),
     "line 3 is broken (step 10 does not follow step 10)"),
    (lambda run: (run / "progress.csv").write_text("step,eval_return\n10,1.0,7\n"),
     "line 2 is broken (3 fields, the header has 2)"),
    (lambda run: (run / "progress.csv").write_text("step,eval_return\n10,1.0\ninf,2.0\n"),
     "line 3 is broken (step inf is not a whole number of env steps)"),
    (lambda run: (run / "progress.csv").write_text("step,eval_length\n10,1.0\n"),
     "line 1 is not a progress.csv header (step first, eval_return"),
]


@pytest.mark.parametrize("change, message", BROKEN_PROGRESS)
def test_a_broken_progress_csv_is_one_line(runs, tmp_path, capsys, change, message):
    run = broken_copy(runs / "sac", tmp_path, "run", change)
    code, err = refused([run, "--summary"], capsys, figures.main)
    assert code == 2 and message in err, err
