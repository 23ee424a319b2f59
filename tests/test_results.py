"""docs/results.md agrees with the run files it reports, and those files are complete.

The report quotes `python evaluate.py RUNS --summary` for each experiment; these tests
recompute every quoted summary from docs/results/runs/, so a number in the report cannot
drift away from the data that anyone can redraw the figures from.
"""
import json
import re
from pathlib import Path

import pytest

import evaluate
import plots

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
REPORT = RESULTS.parent / "results.md"
EXPERIMENTS = {"fig5a": 9, "fig4a": 5, "fig4b": 3, "diag": 4}   # experiment -> its runs


def runs_of(experiment):
    return sorted((RESULTS / "runs" / experiment).iterdir())


@pytest.mark.parametrize("experiment, n_runs", EXPERIMENTS.items())
def test_every_reported_run_is_kept_complete_and_small(experiment, n_runs):
    runs = runs_of(experiment)
    assert len(runs) == n_runs
    for run in runs:
        assert sorted(p.name for p in run.iterdir()) == ["config.json", "progress.csv"]
        config = json.loads((run / "config.json").read_text())["config"]
        steps = [int(row["step"]) for row in plots.read_progress(run)]
        assert steps == list(range(config["eval_every"], config["total_steps"] + 1,
                                   config["eval_every"])), run.name
        assert sum(p.stat().st_size for p in run.iterdir()) < 20_000


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_the_reports_summary_is_what_evaluate_prints_from_those_runs(experiment, capsys):
    # In results.md each summary is a fenced block right after "<!-- summary: NAME -->".
    match = re.search(rf"<!-- summary: {experiment} -->\n```text\n(.*?)```", REPORT.read_text(),
                      re.S)
    assert match, f"no summary block for {experiment} in {REPORT.name}"
    evaluate.summary(runs_of(experiment))
    assert capsys.readouterr().out == match.group(1)
