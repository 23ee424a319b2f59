"""The per-tick control loop against PyBullet's floor, in one process.

The floor is the time spent inside pybullet.stepSimulation: nothing the controller does
can go below it. Printed for Laelaps.run (the fast loop the env uses) and for its
readable twin (one tick() per row, the numpy control()), interleaved in rounds so that
the machine's noise hits both alike:
  - the wall time of one env.step (1 s simulated, 400 ticks) and the part of it spent
    inside stepSimulation, and their ratio (the target: at most 1.35);
  - the wall time of env.reset.
The timer around stepSimulation adds two perf_counter calls a tick; they count on the
controller's side of the ratio.

Usage, from the repository root: python -m benchmarks.bench_floor [--rounds 5] [--steps 20]
"""
import argparse
import time

import numpy as np
import pybullet

from envs.laelaps_env import LaelapsEnv

INSIDE = [0.0]
_step_simulation = pybullet.stepSimulation


def timed_step_simulation(*args, **kwargs):
    start = time.perf_counter()
    _step_simulation(*args, **kwargs)
    INSIDE[0] += time.perf_counter() - start


def readable_env():
    env = LaelapsEnv("ramp10")
    env.robot.run = env.robot.run_by_ticks
    return env


def measure(env, steps, seed):
    """Mean wall time of env.step and the part inside stepSimulation, and of env.reset."""
    rng = np.random.default_rng(seed)
    wall = inside = resets = 0.0
    n_resets, start = 1, time.perf_counter()
    env.reset(seed=seed)
    resets += time.perf_counter() - start
    for k in range(steps):
        action = rng.uniform(-1, 1, 8).astype(np.float32)
        INSIDE[0], start = 0.0, time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        wall += time.perf_counter() - start
        inside += INSIDE[0]
        if terminated or truncated:
            start = time.perf_counter()
            env.reset(seed=seed + k + 1)
            resets += time.perf_counter() - start
            n_resets += 1
    return wall / steps, inside / steps, resets / n_resets


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20, help="env steps per round and loop")
    args = parser.parse_args()
    if args.rounds < 1 or args.steps < 1:
        parser.error("--rounds and --steps must be at least 1")
    pybullet.stepSimulation = timed_step_simulation
    envs = {"fast (Laelaps.run)": LaelapsEnv("ramp10"), "readable (tick + control)": readable_env()}
    results = {name: [] for name in envs}
    for r in range(args.rounds):
        for name, env in envs.items():
            results[name].append(measure(env, args.steps, seed=1000 * r))
    print(f"training ramp, random actions, {args.rounds} rounds x {args.steps} steps each; medians")
    print("loop                        step [ms]  inside stepSimulation [ms]  step / inside"
          "  reset [ms]")
    for name, rows in results.items():
        wall, inside, reset = np.median(np.array(rows), axis=0)
        print(f"{name:26s}  {wall * 1e3:9.2f}  {inside * 1e3:26.2f}  {wall / inside:13.2f}"
              f"  {reset * 1e3:10.2f}")
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
