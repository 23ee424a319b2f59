"""Laelaps II simulation: speed of the control loop, and trotting at other physics steps.

1. Speed at each physics step: ticks per second of the bare stepSimulation calls (timed
   alone inside a trot, so the contacts are those of trotting) and of the full control
   loop (PID + parallelogram + spring + step, with the planner + IK targets computed once
   for the whole run), their ratio, and the wall time of one simulated second of trotting.
2. Fidelity: a 10 s trot at several fixed ellipse centres, at each physics step and
   solver setting; speed, mean body height, roll and pitch spread (standard deviation)
   relative to the authors' 1 ms step with PyBullet's default 50 solver iterations.
   A larger step counts only where all four stay within 5 %.

Usage, from the repository root: python -m benchmarks.bench_robot [--quick]
"""
import argparse
import time

import numpy as np
import pybullet as p

from envs.gait import trot, trot_targets
from robot import params as P
from robot.sim import DEFAULT_PHYSICS_DT, SOLVER_ITERATIONS, Laelaps, add_flat_ground

CENTRES = [(0.0, -0.52), (0.0, -0.535), (0.0, -0.55), (0.05, -0.535), (-0.05, -0.535)]
STEPS = [P.PHYSICS_DT, 0.002, 0.0025, 0.004]
# (physics step, solver iterations); the first is the reference: the authors' 1 ms step
# with PyBullet's default 50 iterations.
SETTINGS = [(P.PHYSICS_DT, 50), (0.001, 20), (0.002, 20), (0.0025, 20), (0.004, 20), (0.0025, 10)]


def new_robot(physics_dt, solver_iterations=SOLVER_ITERATIONS):
    robot = Laelaps(physics_dt=physics_dt, solver_iterations=solver_iterations)
    add_flat_ground(robot.client)
    robot.reset(0.0, -0.535)
    return robot


def speed(physics_dt, seconds=3.0):
    """Seconds per tick of the full loop, and of its stepSimulation calls alone."""
    robot = new_robot(physics_dt)
    n = int(round(seconds / physics_dt))
    targets = trot_targets(0.0, n, physics_dt, np.zeros(4), np.full(4, -0.535))
    robot.run(targets[: n // 10])                                   # into the gait
    start = time.perf_counter()
    robot.run(targets)
    loop = (time.perf_counter() - start) / n
    bare = 0.0
    for row in targets:                                             # the same, step timed alone
        robot.motor_targets = row
        robot.control()
        start = time.perf_counter()
        p.stepSimulation(physicsClientId=robot.client)
        bare += time.perf_counter() - start
    robot.close()
    return bare / n, loop


def trot_metrics(physics_dt, solver_iterations, x_c, y_c, seconds=10.0):
    robot = new_robot(physics_dt, solver_iterations)
    robot.reset(x_c, y_c)
    trace = trot(robot, seconds, x_c, y_c)
    robot.close()
    half = len(trace["t"]) // 10                                     # skip the first second
    xyz, rpy = trace["xyz"][half:], trace["rpy"][half:]
    return np.array([(xyz[-1, 0] - xyz[0, 0]) / (trace["t"][-1] - trace["t"][half]),
                     xyz[:, 2].mean(), rpy[:, 0].std(), rpy[:, 1].std()])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two centres, 5 s trots")
    args = parser.parse_args()

    print(f"1. speed (one core, {SOLVER_ITERATIONS} solver iterations, default step "
          f"{DEFAULT_PHYSICS_DT * 1e3} ms)")
    print("   dt [ms]  bare step [ticks/s]  full loop [ticks/s]  loop/bare  wall per sim-second [ms]")
    for dt in STEPS:
        bare, loop = speed(dt)
        print(f"   {dt * 1e3:6.1f}  {1 / bare:19.0f}  {1 / loop:19.0f}  {loop / bare:9.2f}"
              f"  {loop / dt * 1e3:12.1f}")

    centres = CENTRES[:2] if args.quick else CENTRES
    seconds = 5.0 if args.quick else 10.0
    print(f"\n2. trotting {seconds:.0f} s at {len(centres)} fixed centres; mean over them")
    print("   dt [ms] iters  speed [m/s]  height [m]  std roll  std pitch   (relative to the first row)")
    reference = None
    for dt, iterations in SETTINGS:
        metrics = np.mean([trot_metrics(dt, iterations, x, y, seconds) for x, y in centres], axis=0)
        reference = metrics if reference is None else reference
        rel = metrics / reference - 1
        print(f"   {dt * 1e3:6.1f} {iterations:5d}  {metrics[0]:11.3f}  {metrics[1]:10.4f}  {metrics[2]:8.4f}"
              f"  {metrics[3]:9.4f}   ({rel[0]:+.1%} {rel[1]:+.1%} {rel[2]:+.1%} {rel[3]:+.1%})")


if __name__ == "__main__":
    main()
