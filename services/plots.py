"""The paper's figures, drawn from run folders and rollouts (used by figures.py, and by the
services/launch.py for each run's learning_curve.png).

Every function takes plain data (rows of progress.csv, arrays from a rollout) and writes
one PNG, so a figure can be redrawn without retraining.
"""
import io

import matplotlib

matplotlib.use("Agg")               # headless: files only, no window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from services import folder_contract  # noqa: E402
from services.stats import t_quantile  # noqa: E402
from robot.params import MAX_TORQUE  # noqa: E402   (the limit drawn on Fig. 6b)

def aligned(curves):
    """(steps all runs share, values: one row per run at those steps).

    curves: one (steps, values) pair per run. Runs are aligned on their steps, never on
    their row numbers: runs validated at other steps, or with a row missing, are compared
    only where each has a value.
    """
    shared = sorted(set.intersection(*(set(steps) for steps, _ in curves)))
    if not shared:
        raise ValueError("the runs share no validation step")
    by_step = [dict(zip(steps, vals)) for steps, vals in curves]
    return np.array(shared), np.array([[run[s] for s in shared] for run in by_step])


def mean_and_band(curves):
    """(steps, mean, 95 % confidence half-width) over runs, at the steps all runs share
    (see aligned). The band is Student's t over the n runs: the paper's "95 % confidence
    band". Trap: from 3 seeds it is wide (t = 4.30) and runs past any return the task can
    give; learning_curves draws the seeds' range by default."""
    shared, values = aligned(curves)
    mean = values.mean(axis=0)
    if len(curves) < 2:
        return np.array(shared), mean, np.zeros_like(mean)
    t = t_quantile(0.975, len(curves) - 1)
    return shared, mean, t * values.std(axis=0, ddof=1) / np.sqrt(len(curves))


# What each band of learning_curves is, as its title says it.
BANDS = {"range": "lowest to highest run", "t": "95 % t interval of the mean"}


def _finish(fig, ax, xlabel, ylabel, title, path):
    """Labels, grid and legend, then write the PNG and free the figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    _write(fig, path)


def _write(fig, path):
    fig.tight_layout()
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=100)
    plt.close(fig)
    folder_contract.write_atomically(path, png.getvalue())   # never half a file, even at Ctrl-C


def validation_curves(run_dirs, budget=None):
    """One (steps, validation returns) pair per run folder, up to step budget if given."""
    rows = [[r for r in folder_contract.read_progress(d) if budget is None or r["step"] <= budget]
            for d in run_dirs]
    return [([r["step"] for r in run], [r["eval_return"] for r in run]) for run in rows]


def learning_curves(groups, path, title="Validation return", references=None, marks=None,
                    levels=None, band="range", budget=None):
    """Fig. 5a: for each group (label -> list of run folders), the mean over runs vs steps,
    with a band: "range", from the lowest to the highest run (inside what the runs
    reached), or "t", the 95 % t interval of the mean (mean_and_band).

    references: label -> (steps, returns), curves from elsewhere drawn as dotted points;
    marks: label -> step, a vertical line each (a claim's "after N steps");
    levels: label -> return, a horizontal line each (a baseline on the same episodes);
    budget: draw the validations up to this step (default: every one).
    """
    fig, ax = plt.subplots(figsize=(7, 4.5))
    _groups_on(ax, groups, band, budget)
    for label, (steps, returns) in (references or {}).items():
        ax.plot(steps, returns, "k:o", markersize=3, label=label)
    for label, step in (marks or {}).items():
        ax.axvline(step, color="0.4", linestyle="--", linewidth=1, label=label)
    _levels_on(ax, levels)
    if all(len(run_dirs) == 1 for run_dirs in groups.values()):     # no mean, no band
        # One seed's curve, one validation above a line: chance can do that. The title says so.
        title += (" (one run: learning shows over most validations, across seeds)"
                  if len(groups) == 1 else " (one run each)")
    else:
        title += f" (mean; band: {BANDS[band]})"
    _finish(fig, ax, "env steps", "validation return", title, path)


def _groups_on(ax, groups, band, budget):
    """Each group's mean curve and its band on ax (see learning_curves)."""
    for label, run_dirs in groups.items():
        curves = validation_curves(run_dirs, budget)
        if band == "t":
            steps, mean, half = mean_and_band(curves)
            low, high = mean - half, mean + half
        else:
            steps, values = aligned(curves)
            mean, low, high = values.mean(axis=0), values.min(axis=0), values.max(axis=0)
        line, = ax.plot(steps, mean, label=f"{label} ({len(curves)} run{'s' * (len(curves) > 1)})")
        ax.fill_between(steps, low, high, color=line.get_color(), alpha=0.2)


def _levels_on(ax, levels):
    for (label, value), style in zip((levels or {}).items(), ("-.", (0, (1, 3)), "--")):
        ax.axhline(value, color="0.3", linestyle=style, linewidth=1, label=label)


def learning_curve_panels(panels, path, title, levels=None, band="range", budget=None):
    """learning_curves side by side, one panel per title -> groups, on one return axis;
    levels drawn in every panel."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.5), sharey=True,
                             squeeze=False)
    for ax, (name, groups) in zip(axes[0], panels.items()):
        _groups_on(ax, groups, band, budget)
        _levels_on(ax, levels)
        ax.set_title(name)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    axes[0, 0].set_ylabel("validation return")
    fig.suptitle(f"{title} (mean; band: {BANDS[band]})")
    _write(fig, path)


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
