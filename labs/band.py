"""Lab 7: the numbers behind a Fig. 5a band, one line per validation step.

    python -m labs.band RUN_DIR ...

For the runs given (seeds of one algorithm): their mean validation return, the 95 %
half-width of plots.mean_and_band (Student's t over the runs, the band of
`figures.py --fig5a --band t`), and the lowest and highest run (the default band).
"""
import sys

from services import plots, folder_contract
from services.cli import UsageError


def band_rows(run_dirs):
    """(step, mean, half-width, lowest, highest) at each step all the runs share."""
    curves = [([r["step"] for r in rows], [r["eval_return"] for r in rows])
              for rows in map(folder_contract.read_progress, run_dirs)]
    steps, mean, half = plots.mean_and_band(curves)
    _, values = plots.aligned(curves)
    return list(zip(steps, mean, half, values.min(axis=0), values.max(axis=0)))


def main(run_dirs):
    if not run_dirs:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    try:
        rows = band_rows(run_dirs)
    except (UsageError, ValueError) as err:      # ValueError: no step in common
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{len(run_dirs)} runs   step   mean ± 95 % half-width   lowest  highest")
    for step, mean, half, low, high in rows:
        print(f"{int(step):13d}   {mean:5.2f} ± {half:4.2f}            {low:6.2f}  {high:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
