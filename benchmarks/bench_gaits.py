"""Candidate trots on flat ground: how the choice of T_stance, T_swing, a, b was made.

Each candidate trots 10 s at three fixed heights (y_c = -0.52, -0.535, -0.55, x_c = 0),
at the default physics step. Printed: the planner's toe speed v = 2a / T_stance, the
measured forward speed and its ratio to v, the largest |roll|, |pitch| and |yaw|, the
lateral drift, and the largest motor torque (all means over the three heights, except the
maxima, which are the largest over them).

Usage, from the repository root: python -m benchmarks.bench_gaits
"""
import numpy as np

from envs.gait import TROT, trot
from planner import GaitParams
from robot.sim import Laelaps, add_flat_ground

CANDIDATES = [
    TROT,
    GaitParams(T_stance=0.15, T_swing=0.15, a=0.04, b=0.04),
    GaitParams(T_stance=0.20, T_swing=0.20, a=0.05, b=0.05),
    GaitParams(T_stance=0.12, T_swing=0.12, a=0.03, b=0.04),
    GaitParams(T_stance=0.20, T_swing=0.15, a=0.05, b=0.05),
    GaitParams(T_stance=0.105, T_swing=0.105, a=0.03, b=0.06),   # the authors' earlier timing
]
HEIGHTS = (-0.52, -0.535, -0.55)


def evaluate(gait, seconds=10.0):
    rows = []
    for y_c in HEIGHTS:
        robot = Laelaps()
        add_flat_ground(robot.client)
        robot.reset(0.0, y_c)
        trace = trot(robot, seconds, 0.0, y_c, gait=gait)
        robot.close()
        xyz, rpy = trace["xyz"], trace["rpy"]
        rows.append([(xyz[-1, 0] - xyz[0, 0]) / seconds, *np.abs(rpy).max(axis=0),
                     abs(xyz[-1, 1] - xyz[0, 1]), np.abs(trace["tau"]).max()])
    rows = np.array(rows)
    return rows[:, 0].mean(), rows[:, 1:4].max(axis=0), rows[:, 4].mean(), rows[:, 5].max()


def main():
    print("T_st  T_sw     a     b   v [m/s]  speed [m/s]  speed/v  max|roll| max|pitch| max|yaw|"
          "  drift [m]  max|tau| [Nm]")
    for gait in CANDIDATES:
        speed, (roll, pitch, yaw), drift, tau = evaluate(gait)
        print(f"{gait.T_stance:5.3f} {gait.T_swing:5.3f} {gait.a:5.2f} {gait.b:5.2f}  {gait.v:7.3f}"
              f"  {speed:11.3f}  {speed / gait.v:7.2f}  {roll:9.3f} {pitch:10.3f} {yaw:8.3f}"
              f"  {drift:9.3f}  {tau:13.1f}" + ("   <- chosen (envs/gait.py: TROT)" if gait == TROT else ""))


if __name__ == "__main__":
    main()
