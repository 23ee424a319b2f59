"""docs/results.md, the study's verdicts, agrees with the kept runs of its rerun.

Every run of the rerun (docs/results/plan.md) is kept under docs/results/rerun/ as
config.json and progress.csv, a Fig. 5a run with its final policy and that policy's rollouts
on the three ramps. These tests check that every kept run is portable and complete, that
each policy plays its kept first episode again, and recompute from those files every
comparison, per-seed file and table the page quotes, so a number on the page cannot drift
from the data anyone can redraw the figures from.
"""
import functools
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from scipy import stats as scipy_stats

from services.summary import compare, compare_goals, comparison, group_by_algo, group_by_setting
from services.policies import GOAL_EPISODES, load_policy, rollout, rollout_env
from services import claims, folder_contract, stats

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
REPORT = RESULTS.parent / "results.md"


# --- The rerun of the study (docs/results/plan.md), as its runs land ------------------------------
RERUN = RESULTS / "rerun"
RERUN_RUNS = sorted(p.parent for p in RERUN.glob("fig*/*/config.json"))


@pytest.mark.parametrize("run", RERUN_RUNS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_finished_rerun_run_is_portable_complete_and_fig5as_have_their_policy(run):
    settings = json.loads((run / "config.json").read_text())
    assert settings["numerics"]["mode"] == "portable"
    assert sorted(p.name for p in run.iterdir()) == ["config.json", "progress.csv"]
    config = settings["config"]
    steps = [int(row["step"]) for row in folder_contract.read_progress(run)]
    assert steps == list(range(config["eval_every"], config["total_steps"] + 1,
                               config["eval_every"]))
    assert config["eval_episodes"] == 10
    if not run.parent.name.startswith("fig5a"):
        return                       # Fig. 4's short runs: judged on their curves alone
    name = run.name.replace("-Laelaps-Ramp10-v0", "")
    assert (RERUN / "policies" / f"{name}.pt").exists()
    assert (RERUN / "rollouts" / f"{name}.txt").read_text().count("mean return") == 3


# The plan's addendum (b): Stable-Baselines3 on the same task, from a frozen checkout of
# c24c893, the first commit whose benchmarks/peer_sb3.py runs all four of its groups.
PEER_RUNS = sorted(p.parent for p in RERUN.glob("peer-sb3/*/config.json"))
PEER_ALGOS = {"sac": 20_000, "ddpg": 20_000, "ppo": 25_000, "sac-default": 20_000}


@pytest.mark.parametrize("run", PEER_RUNS, ids=lambda p: p.name)
def test_every_kept_peer_run_is_portable_complete_and_says_what_ran(run):
    settings = json.loads((run / "config.json").read_text())
    assert sorted(p.name for p in run.iterdir()) == ["config.json", "progress.csv"]
    assert run.name == f"sb3-{settings['algo']}-s{settings['seed']}" and settings["seed"] in range(5)
    assert (settings["peer"], settings["versions"]["stable-baselines3"]) == ("stable-baselines3", "2.9.2")
    assert settings["numerics"]["mode"] == "portable" and settings["git_commit"].startswith("c24c893")
    assert settings["total_steps"] == PEER_ALGOS[settings["algo"]]
    assert (settings["env"], settings["eval_every"], settings["eval_episodes"]) == \
        ("Laelaps-Ramp10-v0", 500, 10)
    steps = [int(row["step"]) for row in folder_contract.read_progress(run)]
    assert steps == list(range(500, settings["total_steps"] + 1, 500))


def test_check_kept_runs_leaves_peer_runs_alone_and_refuses_a_non_run_in_one_line(
        tmp_path, monkeypatch, capsys):
    from benchmarks import check_kept_runs
    assert not any(check_kept_runs.is_peer_run(run) for run in check_kept_runs.default_sample())
    for run in PEER_RUNS:
        assert check_kept_runs.check(run, 1000) == (
            "a peer's run (benchmarks/peer_sb3.py), not train.py's: not retrained", 0.0)
    monkeypatch.setattr("sys.argv", ["check_kept_runs", str(tmp_path)])
    assert check_kept_runs.main() == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"error: cannot read {tmp_path}/config.json: [Errno 2] No such file or directory: "
        f"'{tmp_path}/config.json'"]


@pytest.mark.recorded_bits
@pytest.mark.parametrize("policy", sorted((RERUN / "policies").glob("*.pt")), ids=lambda p: p.stem)
def test_every_rerun_policy_loads_and_gives_its_kept_first_episode(policy):
    # The first line of its kept rollouts (episode 0, seed 100, the training ramp), again.
    act, settings = load_policy(policy)
    env = rollout_env(settings["env"])
    summary, _ = rollout(env, act, seed=100)
    env.close()
    kept = (RERUN / "rollouts" / f"{policy.stem}.txt").read_text().splitlines()
    first = next(line for line in kept if line.split()[:2] == ["0", "100"])
    assert float(first.split()[2]) == pytest.approx(summary["return"], abs=5e-4)


def test_lab_7s_comparison_is_the_first_3000_steps_of_the_reruns_sac_seeds(capsys):
    # docs/labs/07-reproducibility.md quotes `figures.py runs/lab7/* --compare` of three
    # 3000-step runs, which train exactly as the first 3000 steps of these.
    lab = (REPORT.parent / "labs" / "07-reproducibility.md").read_text()
    quoted = re.search(r"judges every run on its first 3000 steps:\n\n```text\n(.*?)```", lab, re.S)
    compare(sorted((RERUN / "fig5a").glob("sac-*-s[012]")), budget=3000)
    assert capsys.readouterr().out == quoted.group(1)


# --- The rerun's numbers (docs/results.md): each from the kept runs and rollouts ---------------
FORMS = {"paper's equations": "", "authors' code": "-authors"}
# What each experiment's runs are judged on (docs/results/plan.md): Fig. 5a on its first 20K
# steps from 5000 on; Fig. 4 on 4000 from 1000 on, its default setting (1/α = 150, Adam)
# being the first 4000 steps of the same form's Fig. 5a runs of the seeds the others have.
BUDGETS = {"fig5a": (20_000, 5000), "fig4a": (4000, 1000), "fig4b": (4000, 1000)}
SWEPT = {"fig4a": "sac", "fig4b": "ddpg"}


def sources(experiment, form):
    """The run folders of one experiment in one form, as `figures.py RUNS --compare` gets them."""
    fig5a = sorted((RERUN / f"fig5a{form}").iterdir())
    if experiment == "fig5a":
        return fig5a
    swept = sorted((RERUN / f"{experiment}{form}").iterdir())
    # The setting Fig. 5a shares (1/α = 150, Adam): its runs of the seeds the others have.
    seeds = {folder_contract.read_settings(run)["config"].seed for run in swept}
    return swept + [run for run in fig5a if run.name.startswith(f"{SWEPT[experiment]}-")
                    and folder_contract.read_settings(run)["config"].seed in seeds]


def groups_of(experiment, form):
    """{short name: run folders}: Fig. 5a by algorithm ("sac"), Fig. 4 by setting ("15", "adam")."""
    if experiment == "fig5a":
        return {label.split()[0]: runs
                for label, runs in group_by_algo(sources(experiment, form)).items()}
    return {label.split("=")[1].removesuffix(".0"): runs
            for label, runs in group_by_setting(sources(experiment, form)).items()}


def kept_goals(runs):
    """{group: {env id: [goals of each run's final policy]}}, from its kept rollouts."""
    counts = {}
    for label, members in group_by_algo(runs).items():
        counts[label] = {env_id: [] for env_id in GOAL_EPISODES}
        for run in members:
            text = (RERUN / "rollouts" / f"{claims.policy_name(run)}.txt").read_text()
            for env_id, (n, k) in claims.rollout_goals(text).items():
                assert n == GOAL_EPISODES[env_id], run.name
                counts[label][env_id].append(k)
    return counts


def kept_csv(path):
    header, *rows = path.read_text().splitlines()
    return [dict(zip(header.split(","), row.split(","))) for row in rows]


OUTPUTS = [(experiment, form) for experiment in BUDGETS for form in FORMS.values()
           if (RERUN / f"{experiment}{form}").exists()]


@pytest.mark.parametrize("experiment, form", OUTPUTS, ids=[e + f for e, f in OUTPUTS])
def test_the_reruns_comparisons_and_per_seed_files_are_what_figures_gives(experiment, form, capsys):
    # RERUN/NAME.txt: `figures.py RUNS --compare --budget B --csv NAME.csv`, its output and
    # per-seed file; of Fig. 5a also NAME-goals.txt and NAME-goals.csv: `figures.py POLICIES
    # --goals --csv`, here counted from the kept rollouts of the same policies.
    name, runs = experiment + form, sources(experiment, form)
    values = compare(runs, budget=BUDGETS[experiment][0])
    assert capsys.readouterr().out == (RERUN / f"{name}.txt").read_text()
    assert kept_csv(RERUN / f"{name}.csv") == [
        {"group": v["group"], "seed": str(v["seed"]), "mean_return": str(v["mean_return"]),
         "share_at_top": str(v["share_at_top"]),
         "first_at_top": "never" if v["first_at_top"] == math.inf else str(v["first_at_top"]),
         **({"distance_from_median": str(v["distance_from_median"])}
            if "distance_from_median" in v else {})}
        for v in values.values()]
    if experiment != "fig5a":
        return
    goals = kept_goals(runs)
    compare_goals(goals, GOAL_EPISODES)
    assert capsys.readouterr().out == (RERUN / f"{name}-goals.txt").read_text()
    seeds = {label: [values[run]["seed"] for run in members]
             for label, members in group_by_algo(runs).items()}
    assert kept_csv(RERUN / f"{name}-goals.csv") == [
        {"group": label, "seed": str(seed),
         **{f"goals_{env_id}": str(goals[label][env_id][k]) for env_id in GOAL_EPISODES}}
        for label in goals for k, seed in enumerate(seeds[label])]


# --- The verdicts: the plan's primary family (services/claims.py) --------------------------------
STATISTICS = {"first": "first step at 3.0", "share": "share of validations at 3.0",
              "mean": "mean validation return", "distance": "distance from the median curve",
              **{f"goals {env_id}": f"goal rate, {ramp} ramp" for env_id, ramp in
                 zip(GOAL_EPISODES, ("training", "varying", "long"))}}


def per_seed(statistic, runs, budget, start):
    """A group's values of a statistic, one per seed (the distance: from its own median)."""
    if statistic.startswith("goals "):
        env_id = statistic.split()[1]
        (counts,) = kept_goals(runs).values()
        return [k / GOAL_EPISODES[env_id] for k in counts[env_id]]
    if statistic == "distance":
        return list(stats.median_distances(claims.curves(runs, budget))) if len(runs) > 1 else []
    return [stats.run_statistics(folder_contract.read_progress(run), budget, start)[statistic]
            for run in runs]


def hashable(x):
    return tuple(map(hashable, x)) if isinstance(x, (list, tuple)) else x


@functools.cache                         # the figures' tables share their columns
def estimate(statistic, x):
    if statistic == "first":
        reached = sum(map(math.isfinite, x))
        return (f"median {np.median(x):.0f}, " if reached * 2 > len(x) else "") + \
            f"{reached}/{len(x)} get there"
    if not x:
        return "none at n = 1"
    if len(x) < 2:
        return f"{x[0]:.3f}"             # no interval at n = 1
    return "{:.3f} [{:.3f}, {:.3f}]".format(np.mean(x), *stats.t_interval(x))


def test_the_verdict_tables_are_the_plans_family_applied_to_the_kept_runs():
    rows = claims.verdicts(RERUN)
    assert quoted_table("at-a-glance") == claims.glance_table(rows)
    assert quoted_table("verdicts") == claims.verdict_table(rows)


def test_the_familys_share_tests_are_scipys_and_its_adjustment_is_holms():
    # One claim recomputed apart from services/stats.py: "SAC is the most stable", each
    # form's two exact tests by scipy, joined by the intersection-union rule by hand.
    tests = claims.family(RERUN)
    for form, suffix in FORMS.items():
        share = {name: per_seed("share", runs, 20_000, 0)
                 for name, runs in groups_of("fig5a", suffix).items()}
        ps, ways = [], []
        for other in ("ddpg", "ppo"):
            x, y = share["sac"], share[other]
            ps.append(scipy_stats.permutation_test(
                (x, y), lambda a, b, axis: np.abs(a.mean(axis=axis) - b.mean(axis=axis)),
                permutation_type="independent", n_resamples=np.inf, alternative="greater",
                vectorized=True).pvalue)
            ways.append(np.mean(x) > np.mean(y))
        expected = max(ps) if all(ways) else min(1.0, 2 * min(p for p, w in zip(ps, ways) if not w))
        (stable,) = [t for t in tests if t.claim == "SAC is the most stable" and t.form == form]
        assert stable.p == pytest.approx(expected, abs=1e-12)
    # Holm by its definition: the k-th smallest of m times (m - k + 1), running maximum.
    raw = sorted(t.p for t in tests)
    adjusted = [min(1.0, max((len(raw) - j) * raw[j] for j in range(k + 1))) for k in range(len(raw))]
    assert sorted(stats.holm([t.p for t in tests])) == pytest.approx(adjusted)


PAIRS = [("ddpg", "ppo"), ("ddpg", "sac"), ("ppo", "sac")]
SECONDARY = ["mean", "share", "first", "distance"] + [f"goals {env_id}" for env_id in GOAL_EPISODES]


def secondary_table():
    """The page's secondary comparisons of Fig. 5a: per form and pair, on every statistic,
    P(X > Y) [Newcombe's 95 % interval] and the exact test's unadjusted p; no verdict."""
    lines = ["| form | X, Y | " + " | ".join(STATISTICS[c] for c in SECONDARY) + " |",
             "|---" * (len(SECONDARY) + 2) + "|"]
    budget, start = BUDGETS["fig5a"]
    for form, suffix in FORMS.items():
        groups = groups_of("fig5a", suffix)
        for a, b in PAIRS:
            cells = []
            for statistic in SECONDARY:
                x, y = (per_seed(statistic, groups[name], budget, start) for name in (a, b))
                if statistic == "first":          # earlier is better, never last
                    cells.append(comparison([-v for v in x], [-v for v in y], stats.rank_test))
                elif statistic == "distance":     # the medians recomputed in every split
                    cells.append(comparison(x, y, stats.distance_test,
                                            tuple(claims.curves(groups[name], budget) for name in (a, b))))
                else:
                    cells.append(comparison(x, y))
            lines.append(f"| {form} | {a}, {b} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def test_the_secondary_table_is_what_the_kept_runs_give():
    assert quoted_table("secondary") == secondary_table()


def group_table(experiment):
    """The page's table of one figure: each group of both forms, each statistic over the
    seeds (mean and 95 % t interval); of Fig. 5a also the final policies' goal rates."""
    columns = ["mean", "share", "first", "distance"] + (
        [f"goals {env_id}" for env_id in GOAL_EPISODES] if experiment == "fig5a" else [])
    lines = ["| form | group | n | " + " | ".join(STATISTICS[c] for c in columns) + " |",
             "|---" * (len(columns) + 3) + "|"]
    budget, start = BUDGETS[experiment]
    for form, suffix in FORMS.items():
        if not (RERUN / f"{experiment}{suffix}").exists():
            lines.append(f"| {form} | not trained yet |" + " |" * (len(columns) + 1))
            continue
        for name, runs in groups_of(experiment, suffix).items():
            lines.append(f"| {form} | {name} | {len(runs)} | " + " | ".join(
                estimate(c, hashable(per_seed(c, runs, budget, start))) for c in columns) + " |")
    return "\n".join(lines) + "\n"


def quoted_table(name):
    match = re.search(rf"<!-- table: {name} -->\n(.*?\n)\n", REPORT.read_text(), re.S)
    assert match, f"no table {name} in {REPORT}"
    return match.group(1)


@pytest.mark.parametrize("experiment", BUDGETS)
def test_each_figures_table_is_what_its_kept_runs_give(experiment):
    assert quoted_table(experiment) == group_table(experiment)


def run_groups(runs):
    """{(experiment, group as the tables name it): [(seed, run folder, its config)]}, in the
    tables' order: "sac (authors' code), inv_alpha = 15" before "..., inv_alpha = 50"."""
    groups = {}
    for run in runs:
        settings = json.loads((run / "config.json").read_text())
        swept = re.search(r"-s\d+-([a-z_]+)-(.+)$", run.name)
        label = settings["algo"] + (" (authors' code)" if "-authors-" in run.name else "") \
            + (f", {swept.group(1)} = {swept.group(2)}" if swept else "")
        groups.setdefault((run.parent.name, label), []).append(
            (settings["config"]["seed"], run, settings["config"]))
    def natural(key):                    # 50 before 150, fig4a before fig5a
        return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", " ".join(key))]
    return {key: sorted(groups[key], key=lambda m: m[0]) for key in sorted(groups, key=natural)}


def wall_time_table():
    """The page's table of wall times: per experiment and group, the seeds kept and the
    range of their runs' wall times (the last row's `time` of each progress.csv)."""
    lines = ["| experiment | group | seeds | wall time per run |", "|---|---|---|---|"]
    for (experiment, label), members in run_groups(RERUN_RUNS).items():
        times = [folder_contract.read_progress(run)[-1]["time"] for _, run, _ in members]
        low, high = round(min(times)), round(max(times))
        lines.append(f"| {experiment} | {label} | {', '.join(str(m[0]) for m in members)} | "
                     + (f"{low}-{high} s" if low != high else f"{low} s") + " |")
    return "\n".join(lines) + "\n"


def test_the_wall_time_table_is_what_the_kept_runs_record():
    assert quoted_table("wall-times") == wall_time_table()


def unfinished_table():
    """The rerun page's table of the runs still to train: the folders under unfinished/."""
    lines = ["| experiment | group | seeds | steps |", "|---|---|---|---|"]
    runs = sorted(p.parent for p in (RERUN / "unfinished").glob("*/*/config.json"))
    for (experiment, label), members in run_groups(runs).items():
        lines.append(f"| {experiment} | {label} | {', '.join(str(m[0]) for m in members)} | "
                     f"{members[0][2]['total_steps']:,} |")
    return "\n".join(lines) + "\n"


def test_the_rerun_page_lists_every_run_still_to_train():
    """The table lists the folders under unfinished/; once none is left, the page has none."""
    match = re.search(r"<!-- table: unfinished -->\n(.*?\n)\n", (RERUN / "README.md").read_text(), re.S)
    if not (RERUN / "unfinished").exists():
        assert match is None, "unfinished/ is gone: the rerun page still lists runs to train"
    else:
        assert match and match.group(1) == unfinished_table()


ALGORITHM_PAGES = sorted((RESULTS.parent / "algorithms").glob("*.md"))


@pytest.mark.parametrize("page", ALGORITHM_PAGES, ids=lambda p: p.stem)
def test_each_algorithm_pages_diagnostics_are_its_kept_runs_first_rows(page):
    # docs/algorithms/ALGO.md, "Diagnostics from a real run": every cell is the rerun's
    # seed-0 run's row at that step, to the decimals printed.
    section = page.read_text().split("## Diagnostics from a real run", 1)[1].split("\n## ", 1)[0]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    run = RERUN / "fig5a" / f"{page.stem}-Laelaps-Ramp10-v0-s0"
    assert f"docs/results/rerun/fig5a/{run.name}/progress.csv" in section
    kept = {int(row["step"]): row for row in folder_contract.read_progress(run)}
    assert header[0] == "step" and len(lines) > 4
    for line in lines[2:]:
        cells = [c.strip().replace("−", "-") for c in line.strip("|").split("|")]
        row = kept[int(cells[0])]
        for column, cell in zip(header[1:], cells[1:]):
            decimals = len(cell.split(".")[1]) if "." in cell else 0
            assert f"{row[column]:.{decimals}f}" == cell, (page.name, cells[0], column)


LAB8 = RESULTS.parent / "labs" / "08-generalization.md"
LAB8_POLICIES = {"PPO, paper's equations, seed 2": "ppo-s2",
                 "DDPG, authors' code, seed 0": "ddpg-authors-s0"}


def rollout_summaries(text):
    """{env id: "k of n, mean return"} of a rollouts file, as lab 8's table prints them."""
    return {env_id: f"{k} of {n}, {mean}" for env_id, n, mean, k in re.findall(
        r"^(Laelaps-\S+): (\d+) episode\(s\)\n.*?^mean return (\S+); reached the goal (\d+)/",
        text, re.S | re.M)}


def test_lab_8s_rows_of_the_studys_policies_are_their_kept_rollouts():
    rows = {cells[0]: cells[1:] for line in LAB8.read_text().splitlines()
            if line.startswith("| ") and (cells := [c.strip() for c in line.strip("|").split("|")])}
    for label, name in LAB8_POLICIES.items():
        kept = rollout_summaries((RERUN / "rollouts" / f"{name}.txt").read_text())
        assert rows[label] == [kept["Laelaps-Ramp10-v0"], kept["Laelaps-VaryingRamp-v0"],
                               kept["Laelaps-LongRamp-v0"]], label
        assert f"docs/results/rerun/policies/{name}.pt" in LAB8.read_text()
