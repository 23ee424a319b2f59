"""The paper's figures, drawn from run folders and rollouts (used by train.py and evaluate.py).

Every function takes plain data (rows of progress.csv, arrays from a rollout) and writes
one PNG, so a figure can be redrawn without retraining.
"""
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")               # headless: files only, no window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from robot.params import MAX_TORQUE  # noqa: E402   (the limit drawn on Fig. 6b)

# Student's t quantile t_{0.975, n-1} for a 95 % confidence band over n seeds.
T_975 = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}


def read_progress(run_dir):
    """Rows of run_dir/progress.csv as dicts of floats."""
    with open(Path(run_dir) / "progress.csv", newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def mean_and_band(curves):
    """Mean and 95 % confidence half-width (Student's t) over seeds, at shared steps."""
    n = min(len(c) for c in curves)
    values = np.array([c[:n] for c in curves])
    mean = values.mean(axis=0)
    if len(curves) < 2:
        return mean, np.zeros_like(mean)
    t = T_975.get(len(curves), 1.96)
    return mean, t * values.std(axis=0, ddof=1) / np.sqrt(len(curves))


def _finish(fig, ax, xlabel, ylabel, title, path):
    """Labels, grid and legend, then write the PNG and free the figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def learning_curves(groups, path, title="Validation return"):
    """Fig. 5a: for each group (label -> list of run folders), mean and 95 % band vs steps."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, run_dirs in groups.items():
        runs = [read_progress(d) for d in run_dirs]
        n = min(len(r) for r in runs)
        steps = np.array([row["step"] for row in runs[0][:n]])
        mean, band = mean_and_band([[row["eval_return"] for row in r] for r in runs])
        line, = ax.plot(steps, mean, label=f"{label} ({len(runs)} run{'s' * (len(runs) > 1)})")
        ax.fill_between(steps, mean - band, mean + band, color=line.get_color(), alpha=0.2)
    _finish(fig, ax, "env steps", "validation return", title, path)


def com_paths(paths, path, terrain=None, title="CoM path"):
    """Fig. 5b: CoM height against forward distance, one line per policy; terrain (x, z)."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if terrain is not None:
        ax.fill_between(terrain[0], terrain[1], terrain[1].min() - 0.05, color="0.8", label="ground")
    for label, com in paths.items():
        ax.plot(com[:, 0], com[:, 2], label=label)
    _finish(fig, ax, "x [m]", "CoM height z [m]", title, path)


def roll_and_yaw(t, rpy, path, title="Roll and yaw"):
    """Fig. 6a: roll and yaw of the trunk over time."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, rpy[:, 0], label="roll")
    ax.plot(t, rpy[:, 2], label="yaw")
    _finish(fig, ax, "time [s]", "angle [rad]", title, path)


def leg_torques(t, hip, knee, path, title="Right hind leg torques"):
    """Fig. 6b: hip and knee motor torques of one leg, with the ±50 Nm saturation drawn."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, hip, label="hip", lw=0.8)
    ax.plot(t, knee, label="knee", lw=0.8)
    for sign in (1, -1):
        ax.axhline(sign * MAX_TORQUE, color="k", ls="--", lw=0.8)
    _finish(fig, ax, "time [s]", "motor torque [Nm]", title, path)
