"""Toe trajectories of the paper's section 2.3, eqs. (1)-(3).

Every leg's toe follows a closed path in its hip frame O_H (x forward, y up, both
parallel to the body):

        y
        ^          swing, eqs. (2)-(3): half an ellipse, height b
        |        .-'''''-.
        |      /           \\
        |     |      c      |      c = (x_c, y_c): the centre the policy chooses
        |     *<------------*      stance, eq. (1): a straight line at y = y_c,
        |  x_c - a        x_c + a  travelled backwards at v = 2a / T_stance
        +---------------------------------> x (forward)

One period lasts T_traj = T_stance + T_swing. Within a period, with
tau = mod(t_leg, T_traj):

  - swing  for tau in [0, T_swing):       the toe is lifted from the back end
                                         (x_c - a) to the front end (x_c + a);
  - stance for tau in [T_swing, T_traj):  the toe is pushed back from the front
                                         end to the back end, on the ground.

Trap: the paper's text gives the opposite order (stance first). Its equations
only fit this order: eq. (1) is written for t_leg from T_swing on, and eq. (3)
moves theta from pi (back end) to 0 (front end) during the first T_swing. See
docs/errata.md.

Everything here is a pure function of numbers: floats or numpy arrays (four legs
in one call), no simulator.
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GaitParams:
    """Timing and shape of one leg's toe trajectory (paper section 2.3).

    T_stance: duration of the stance phase, s.
    T_swing:  duration of the swing phase, s.
    a:        horizontal semi-axis of the ellipse (half the step length), m.
    b:        vertical semi-axis of the ellipse (the ground clearance), m.
    """

    T_stance: float
    T_swing: float
    a: float
    b: float

    def __post_init__(self):
        for name in ("T_stance", "T_swing"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive duration in seconds, got {value!r}")
        for name in ("a", "b"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative semi-axis in metres, got {value!r}")

    @property
    def T_traj(self) -> float:
        """T_traj = T_stance + T_swing, the period of the toe trajectory (section 2.3)."""
        return self.T_stance + self.T_swing

    @property
    def v(self) -> float:
        """v = 2a / T_stance, the toe's backward speed in stance, eq. (1)."""
        return 2.0 * self.a / self.T_stance


def leg_time(t_sim, dt_leg, gait: GaitParams):
    """t_leg = t_sim + Δt_leg, the planner's time for one leg (section 2.3).

    Δt_leg in [0, T_traj) is the leg's phase shift; a value outside raises.
    """
    dt_leg = np.asarray(dt_leg, dtype=float)
    bad = ~((dt_leg >= 0) & (dt_leg < gait.T_traj))
    if np.any(bad):
        raise ValueError(
            f"dt_leg must lie in [0, T_traj) = [0, {gait.T_traj}), got {dt_leg[bad].tolist()}"
        )
    return t_sim + dt_leg


def trot_phase_shifts(gait: GaitParams, first_pair=(0, 3), n_legs: int = 4) -> np.ndarray:
    """Δt_leg of a diagonal trot: the legs of `first_pair` get 0, the others T_traj / 2.

    With the robot's leg order (LF, RF, LH, RH, see robot.params.LEG_NAMES) the default
    pair is the diagonal LF + RH; RF + LH move half a period later.
    """
    shifts = np.full(n_legs, gait.T_traj / 2.0)
    shifts[list(first_pair)] = 0.0
    return shifts


# Eq. (3): θ_traj = π/2 · (cos(π · t_leg / T_swing) + 1)
def swing_angle(tau, gait: GaitParams):
    """θ_traj of eq. (3), for tau = mod(t_leg, T_traj) in [0, T_swing).

    θ falls from π to 0 along a cosine, so dθ/dt is zero at both ends of the swing:
    the toe lifts off and touches down with zero vertical velocity.
    """
    return 0.5 * np.pi * (np.cos(np.pi * tau / gait.T_swing) + 1.0)


# Eq. (2): x_toe = x_c + a · cos θ_traj,  y_toe = y_c + b · sin θ_traj
def swing_position(tau, x_c, y_c, gait: GaitParams):
    """Toe position during the swing phase: the upper half of the ellipse."""
    theta = swing_angle(tau, gait)
    return x_c + gait.a * np.cos(theta), y_c + gait.b * np.sin(theta)


# Eq. (1): x_toe = x_c + a − (t_leg − T_swing) · v,  y_toe = y_c,  v = 2a / T_stance
def stance_position(tau, x_c, y_c, gait: GaitParams):
    """Toe position during the stance phase: a straight line, backwards at speed v."""
    x = x_c + gait.a - (tau - gait.T_swing) * gait.v
    return x, y_c


def toe_position(t_leg, x_c, y_c, gait: GaitParams):
    """Toe position (x, y) in the hip frame O_H at planner time t_leg (eqs. 1-3).

    t_leg, x_c and y_c may be floats or numpy arrays of one shape (one entry per leg).
    Swing for mod(t_leg, T_traj) < T_swing, stance after it (see the module docstring).
    """
    tau = np.mod(t_leg, gait.T_traj)
    in_swing = tau < gait.T_swing
    x_sw, y_sw = swing_position(tau, x_c, y_c, gait)
    x_st, y_st = stance_position(tau, x_c, y_c, gait)
    return np.where(in_swing, x_sw, x_st), np.where(in_swing, y_sw, y_st)


def in_stance(t_leg, gait: GaitParams):
    """True where the leg is in its stance phase at planner time t_leg."""
    return np.mod(t_leg, gait.T_traj) >= gait.T_swing
