"""Lab 4, Build it: draw any diagnostic column of progress.csv, one line per run.

Write plot_column. folder_contract.read_progress(run_dir) gives the rows of a run's
progress.csv, as dicts of floats; the columns of each algorithm are listed in docs/algorithms/.

Check: python -m labs.check 4 --build
"""
from pathlib import Path  # noqa: F401  (for your code)

import matplotlib

matplotlib.use("Agg")               # files only, no window
import matplotlib.pyplot as plt  # noqa: E402,F401  (for your code)

from services import folder_contract  # noqa: E402,F401  (for your code)


def plot_column(run_dirs, column, path):
    """Draw `column` of each run's progress.csv against its `step`, one line per run,
    labelled with the run folder's name; write the figure to the PNG `path` and return
    the matplotlib Figure (the `fig` of plt.subplots()), whose lines a caller can read.
    A run without that column: ValueError naming the column and the run."""
    raise NotImplementedError("Lab 4, Build it: write plot_column in labs/diagnostic.py")
