"""From ellipse centres to motor targets: the planner (eqs. 1-3) and the leg IK, chained.

Within one RL step the action, and so every ellipse centre, is constant. The motor
targets of all its physics ticks are therefore computed in one vectorised call, tens of
times cheaper per tick than one call per tick (56-98x measured, docs/performance.md).
"""
import functools

import numpy as np

from planner import GaitParams, leg_time, toe_position, trot_phase_shifts
from robot.kinematics import leg_ik

# The trot used everywhere (docs/env.md: how it was chosen). The paper does not give
# T_stance, T_swing, a or b. Stance longer than swing (duty factor 0.6) keeps both
# diagonals on the ground around each touch-down; the planner's toe speed is
# v = 2a / T_stance = 0.53 m/s.
TROT = GaitParams(T_stance=0.15, T_swing=0.10, a=0.04, b=0.05)


def trot_targets(t_start, n_ticks, tick_dt, x_c, y_c, gait=TROT):
    """Motor angle targets, shape (n_ticks, 8), for ticks t_start + k tick_dt, k < n_ticks.

    x_c, y_c: the four ellipse centres in the hip frames (legs LF, RF, LH, RH), m.
    """
    t_sim = t_start + tick_dt * np.arange(n_ticks)
    x, y = toe_position(t_sim[:, None] + phase_shifts(gait), np.asarray(x_c, float),
                        np.asarray(y_c, float), gait)
    targets = np.empty((n_ticks, 8))
    targets[:, 0::2], targets[:, 1::2] = leg_ik(x, y)          # leg by leg: hip, knee
    return targets


@functools.lru_cache(maxsize=8)
def phase_shifts(gait):
    """The trot's Δt_leg (4, read-only), checked by leg_time once per gait, not every step."""
    shifts = leg_time(0.0, trot_phase_shifts(gait), gait)
    shifts.setflags(write=False)
    return shifts


def trot(robot, duration, x_c=0.0, y_c=-0.53, gait=TROT, sample_every=0.01):
    """Trot a reset robot with fixed ellipse centres for `duration` seconds.

    Returns samples taken every `sample_every` s: time t, trunk position xyz, roll/pitch/yaw
    rpy, spring compressions s, motor torques tau (arrays with one row per sample).
    """
    n_chunk = max(1, int(round(sample_every / robot.physics_dt)))
    n_samples = int(round(duration / (n_chunk * robot.physics_dt)))
    x_c = np.broadcast_to(np.asarray(x_c, float), (4,))
    y_c = np.broadcast_to(np.asarray(y_c, float), (4,))
    targets = trot_targets(robot.t, n_chunk * n_samples, robot.physics_dt, x_c, y_c, gait)
    trace = {key: [] for key in ("t", "xyz", "rpy", "s", "tau")}
    for k in range(n_samples):
        robot.run(targets[k * n_chunk:(k + 1) * n_chunk])
        trace["t"].append(robot.t)
        trace["xyz"].append(robot.base_pose()[0])
        trace["rpy"].append(robot.rpy())
        trace["s"].append(robot.spring_compression())
        trace["tau"].append(robot.motor_torques)
    return {key: np.array(value) for key, value in trace.items()}
