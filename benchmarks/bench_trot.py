"""The chosen trot on flat ground: speed against the planner's, duty factor, contact pattern.

Trots the robot with fixed, neutral ellipse centres for 10 s on flat ground (the first
second is skipped) and prints, from the simulation itself:
  - the forward speed and its ratio to the planner's no-slip speed v = 2a / T_stance;
  - each foot's duty factor (share of ticks in contact with the ground) against the
    planner's T_stance / T_traj;
  - the share of ticks spent in each contact pattern: one diagonal (LF+RH or RF+LH) alone,
    all four feet, three feet, any other;
  - the share of motor-ticks at the 50 Nm torque limit, and the largest |roll|, |pitch|, |yaw|.

Usage, from the repository root: python -m benchmarks.bench_trot [--seconds 10]
"""
import argparse
from collections import Counter

import numpy as np

from envs.gait import TROT, trot_targets
from robot import params as P
from robot.sim import Laelaps, add_flat_ground

NEUTRAL = (0.0, -0.535)
PATTERNS = {(1, 0, 0, 1): "diagonal LF+RH", (0, 1, 1, 0): "diagonal RF+LH", (1, 1, 1, 1): "all four"}


def pattern(contact):
    """The name of a contact pattern (1 = foot on the ground, legs LF, RF, LH, RH)."""
    if contact in PATTERNS:
        return PATTERNS[contact]
    return "three feet" if sum(contact) == 3 else "other"


def measure(seconds):
    robot = Laelaps()
    ground = add_flat_ground(robot.client)
    robot.reset(*NEUTRAL)
    n = int(round(seconds / robot.physics_dt))
    skip = int(round(1.0 / robot.physics_dt))
    targets = trot_targets(0.0, n, robot.physics_dt, np.full(4, NEUTRAL[0]), np.full(4, NEUTRAL[1]))
    contacts, saturated, rpy = [], 0, []
    for k, row in enumerate(targets):
        robot.tick(row)
        if k == skip:
            start = robot.base_pose()[0]
        if k >= skip:
            contacts.append(tuple(robot.foot_contacts(ground).astype(int)))
            saturated += int(np.sum(np.abs(robot.motor_torques) >= P.MAX_TORQUE - 1e-9))
            rpy.append(robot.rpy())
    end = robot.base_pose()[0]
    robot.close()
    ticks = n - skip
    return {"speed": (end[0] - start[0]) / (ticks * robot.physics_dt),
            "duty": np.mean(contacts, axis=0),
            "patterns": Counter(pattern(c) for c in contacts),
            "saturated": saturated / (8 * ticks),
            "max_rpy": np.abs(rpy).max(axis=0), "ticks": ticks}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    if not args.seconds > 2.0:
        parser.error("--seconds must be more than 2 (the first second is skipped)")
    m = measure(args.seconds)
    print(f"trot T_stance {TROT.T_stance} s, T_swing {TROT.T_swing} s, a {TROT.a} m, b {TROT.b} m; "
          f"centres (x_c, y_c) = {NEUTRAL} m; flat ground, {args.seconds:.0f} s")
    print(f"speed {m['speed']:.3f} m/s; planner v = 2a/T_stance = {TROT.v:.3f} m/s; "
          f"ratio {m['speed'] / TROT.v:.2f}")
    print("duty factor (LF RF LH RH): " + " ".join(f"{d:.2f}" for d in m["duty"])
          + f"; planned T_stance/T_traj = {TROT.T_stance / TROT.T_traj:.2f}")
    print("contact pattern: " + ", ".join(f"{name} {count / m['ticks']:.0%}"
                                          for name, count in m["patterns"].most_common()))
    print(f"motor-ticks at the 50 Nm limit: {m['saturated']:.1%}; max |roll|, |pitch|, |yaw|: "
          + ", ".join(f"{a:.3f}" for a in m["max_rpy"]) + " rad")


if __name__ == "__main__":
    main()
