"""Cost of the planner (eqs. 1-3) plus leg IK for four legs, per physics tick.

Two ways to call them:
  per tick:  one call per physics tick with four-leg arrays;
  per step:  one call per RL step for all its ticks at once (the action, and so the
             ellipse centres, is constant during a step), cost divided by the ticks.

Usage, from the repository root: python -m benchmarks.bench_planner [--repeats N]
"""
import argparse
import timeit

import numpy as np

from planner import GaitParams, leg_time, toe_position, trot_phase_shifts
from robot.kinematics import leg_ik

GAIT = GaitParams(T_stance=0.2, T_swing=0.1, a=0.03, b=0.06)
TICKS_PER_STEP = 1000      # one RL step = 1 s at 1 kHz


def one_tick(t_sim, dt, x_c, y_c):
    # dt (the phase shifts) was checked once by leg_time, outside the tick loop.
    return leg_ik(*toe_position(t_sim + dt, x_c, y_c, GAIT))


def one_step(t_grid, dt, x_c, y_c):
    return leg_ik(*toe_position(t_grid[:, None] + dt, x_c, y_c, GAIT))


def best_of(fn, number, repeats):
    return min(timeit.repeat(fn, number=number, repeat=repeats)) / number


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    dt = leg_time(0.0, trot_phase_shifts(GAIT), GAIT)   # validated phase shifts
    x_c = np.array([0.0, 0.01, -0.02, 0.05])
    y_c = np.array([-0.52, -0.53, -0.54, -0.55])
    t_grid = np.arange(TICKS_PER_STEP) * 1e-3

    planner_only = best_of(lambda: toe_position(0.123 + dt, x_c, y_c, GAIT), 5000, args.repeats)
    per_tick = best_of(lambda: one_tick(0.123, dt, x_c, y_c), 5000, args.repeats)
    per_step = best_of(lambda: one_step(t_grid, dt, x_c, y_c), 50, args.repeats)

    print(f"planner only, per tick, 4 legs:        {planner_only * 1e6:7.2f} us")
    print(f"planner + IK, per tick, 4 legs:        {per_tick * 1e6:7.2f} us")
    print(f"planner + IK, per step of {TICKS_PER_STEP} ticks:  {per_step * 1e3:7.3f} ms "
          f"= {per_step / TICKS_PER_STEP * 1e6:5.2f} us per tick")
    print(f"batching ratio (per tick / per step):  {per_tick / (per_step / TICKS_PER_STEP):7.1f}x")


if __name__ == "__main__":
    main()
