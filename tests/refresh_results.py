"""Rewrite what docs/results.md and docs/results/rerun/ derive from the kept runs, after a
run has landed (docs/results/rerun/README.md): every EXPERIMENT.txt and .csv that
`figures.py --compare` and `--goals --csv` give, and every table of the two pages, each by
the function of tests/test_results.py that checks it. The prose stays as written; read
it again against the new tables.

    python -m tests.refresh_results
"""
import contextlib
import io
import re
import sys

from services.policies import GOAL_EPISODES
from services.summary import compare, compare_goals, group_by_algo, write_per_seed
from services import claims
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


def main():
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
    main()
