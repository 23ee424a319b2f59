"""Diagnostic columns of runs' progress.csv side by side, one line per validation step.

    python -m labs.columns RUN_DIR ... --columns COLUMN ...

For lab 6's task 3 (`kl` and `clip_frac` of two clip ranges), or any column an
algorithm's page lists (docs/algorithms/). Each value is headed by its run folder's name
and its column's.
"""
import sys
from pathlib import Path

from services import folder_contract
from services.cli import UsageError

USAGE = __doc__.strip().splitlines()[2].strip()


def table(run_dirs, columns):
    """The lines printed: a header, then the step and every run's columns at each step
    all the runs share. UsageError naming a column a run does not have."""
    runs = {str(run_dir): {row["step"]: row for row in folder_contract.read_progress(run_dir)}
            for run_dir in run_dirs}
    for run_dir, rows in runs.items():
        missing = [c for c in columns if c not in next(iter(rows.values()))]
        if missing:
            raise UsageError(f"{run_dir} has no column {', '.join(missing)} (its progress.csv "
                             f"has {', '.join(next(iter(rows.values())))})")
    steps = sorted(set.intersection(*(set(rows) for rows in runs.values())))
    heads = [f"{Path(run_dir).name}: {c}" for run_dir in runs for c in columns]
    lines = ["  step  " + "  ".join(heads)]
    for step in steps:
        values = [runs[run_dir][step][c] for run_dir in runs for c in columns]
        cells = (f"{value:{len(head)}.4g}" for value, head in zip(values, heads))
        lines.append(f"{int(step):6d}  " + "  ".join(cells))
    return lines


def main(argv):
    if "--columns" not in argv:
        print(f"usage: {USAGE}", file=sys.stderr)
        return 2
    at = argv.index("--columns")
    run_dirs, columns = argv[:at], argv[at + 1:]
    if not run_dirs or not columns:
        print(f"usage: {USAGE}", file=sys.stderr)
        return 2
    try:
        print("\n".join(table(run_dirs, columns)))
    except UsageError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
