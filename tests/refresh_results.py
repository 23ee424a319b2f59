"""Land finished runs in the rerun and rewrite what docs/results.md and docs/results/rerun/
derive from the kept runs (docs/results/rerun/README.md): every EXPERIMENT.txt and .csv that
`figures.py --compare` and `--goals --csv` give, and every table of the two pages, each by
the function of tests/test_results.py that checks it. The prose stays as written; read
it again against the new tables.

    python -m tests.refresh_results                    # the tables and files alone
    python -m tests.refresh_results RUN_DIR ...        # land finished Fig. 5a runs first

Landing a run: its config.json and progress.csv go to its experiment's folder, from
unfinished/ out; its final policy to policies/NAME.pt (evaluate.py --export-policy) and
that policy's rollouts on the three ramps to rollouts/NAME.txt (evaluate.py: 20 episodes
of the training ramp, 10 of the varying and of the long ramp, from seed 100).
"""
import contextlib
import io
import re
import shutil
import subprocess
import sys
from pathlib import Path

from services import claims, folder_contract
from services.policies import GOAL_EPISODES
from services.summary import compare, compare_goals, group_by_algo, write_per_seed
from tests import test_results as kept


def printed(function, *args, **kwargs):
    """What function prints, and what it returns."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        value = function(*args, **kwargs)
    return out.getvalue(), value


def comparison_files():
    for experiment, form in kept.OUTPUTS:
        name, runs = experiment + form, kept.sources(experiment, form)
        text, values = printed(compare, runs, budget=kept.BUDGETS[experiment][0])
        (kept.RERUN / f"{name}.txt").write_text(text)
        write_per_seed(kept.RERUN / f"{name}.csv", {(v["group"], v["seed"]): v for v in values.values()})
        if experiment == "fig5a":
            goals = kept.kept_goals(runs)
            (kept.RERUN / f"{name}-goals.txt").write_text(printed(compare_goals, goals, GOAL_EPISODES)[0])
            rows = {}
            for label, members in group_by_algo(runs).items():
                for k, run in enumerate(members):
                    rows[(label, values[run]["seed"])] = {
                        "group": label, "seed": values[run]["seed"],
                        **{f"goals_{env_id}": goals[label][env_id][k] for env_id in GOAL_EPISODES}}
            write_per_seed(kept.RERUN / f"{name}-goals.csv", rows)


def replace_table(path, name, table):
    text = path.read_text()
    pattern = re.compile(rf"(<!-- table: {name} -->\n)(.*?\n)\n", re.S)
    if table is None:
        text = pattern.sub("", text)
    elif pattern.search(text):
        text = pattern.sub(lambda m: m.group(1) + table + "\n", text)
    else:
        sys.exit(f"{path} has no table {name}: add the line <!-- table: {name} --> where it goes")
    path.write_text(text)


def land(run):
    """Keep one finished Fig. 5a run, its policy and its rollouts; refuses an unfinished run."""
    run = Path(run)
    settings = folder_contract.read_settings(run)
    rows = folder_contract.read_progress(run)
    if not rows or rows[-1]["step"] != settings["config"].total_steps:
        sys.exit(f"{run} has not finished: its last row is at step {rows[-1]['step'] if rows else 0}")
    experiment = run.parent.name
    kept_run = kept.RERUN / experiment / run.name
    if not experiment.startswith("fig5a") or kept_run.exists():
        sys.exit(f"{run}: not a Fig. 5a run, or {kept_run} is kept already")
    name, root = claims.policy_name(run), kept.REPORT.parents[1]
    policy = (kept.RERUN / "policies" / f"{name}.pt").relative_to(root)
    evaluate = [sys.executable, "evaluate.py"]
    subprocess.run([*evaluate, str(run), "--export-policy", str(policy)], cwd=root, check=True)
    text = "".join(subprocess.run([*evaluate, str(policy), *extra], cwd=root, check=True,
                                  capture_output=True, text=True).stdout
                   for extra in (["--episodes", "20"],
                                 ["--env", "Laelaps-VaryingRamp-v0", "--episodes", "10"],
                                 ["--env", "Laelaps-LongRamp-v0", "--episodes", "10"]))
    (kept.RERUN / "rollouts" / f"{name}.txt").write_text(text)
    kept_run.mkdir()
    for file in ("config.json", "progress.csv"):
        shutil.copy(run / file, kept_run / file)
    waiting = kept.RERUN / "unfinished" / experiment / run.name
    if waiting.exists():
        shutil.rmtree(waiting)
    for folder in (waiting.parent, waiting.parent.parent):
        if folder.exists() and not any(folder.iterdir()):
            folder.rmdir()
    print(f"landed {kept_run.relative_to(root)}, {policy}")


def main(runs):
    if runs:
        for run in runs:
            land(run)
        # Afresh: tests/test_results.py lists the kept runs as it is imported.
        subprocess.run([sys.executable, "-m", "tests.refresh_results"], check=True)
        return
    comparison_files()
    rows = claims.verdicts(kept.RERUN)
    for name, table in (("at-a-glance", claims.glance_table(rows)),
                        ("verdicts", claims.verdict_table(rows)),
                        ("secondary", kept.secondary_table()),
                        *((e, kept.group_table(e)) for e in kept.BUDGETS),
                        ("wall-times", kept.wall_time_table())):
        replace_table(kept.REPORT, name, table)
    unfinished = (kept.RERUN / "unfinished").exists()
    replace_table(kept.RERUN / "README.md", "unfinished", kept.unfinished_table() if unfinished else None)


if __name__ == "__main__":
    main(sys.argv[1:])
