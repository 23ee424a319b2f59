"""Cost of env.step (1 s of simulated trotting) and env.reset, on one core.

Targets: step at most 40 ms, reset at most 50 ms of wall time. Steps are taken on the
training ramp with random actions (episodes reset when they end, resets not counted in
the step time).

With --processes N it then runs N copies at once and prints how much more the machine
steps in all than one copy alone: what several training runs side by side can gain.

Usage, from the repository root: python -m benchmarks.bench_env [--steps N] [--processes N]
"""
import argparse
import multiprocessing
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the env ids)


def step_time(env_id, steps):
    """Mean wall time of env.step over `steps` random actions, and of env.reset."""
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    total, reset_times, n_steps = 0.0, [], 0
    start = time.perf_counter()
    env.reset(seed=0)
    reset_times.append(time.perf_counter() - start)
    while n_steps < steps:
        action = rng.uniform(-1, 1, 8).astype(np.float32)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        total += time.perf_counter() - start
        n_steps += 1
        if terminated or truncated:
            start = time.perf_counter()
            env.reset(seed=n_steps)
            reset_times.append(time.perf_counter() - start)
    env.close()
    return total / n_steps, float(np.mean(reset_times)), len(reset_times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--env", default="Laelaps-Ramp10-v0")
    parser.add_argument("--processes", type=int, default=1,
                        help="then run this many copies at once (default 1: only the single run)")
    args = parser.parse_args()

    start = time.perf_counter()
    gym.make(args.env).close()
    print(f"env {args.env}: gym.make {(time.perf_counter() - start) * 1e3:.0f} ms (once)")
    step, reset, n_resets = step_time(args.env, args.steps)
    print(f"step  (1 s simulated): {step * 1e3:6.1f} ms  over {args.steps} steps"
          f"  = {1 / step:5.1f}x real time")
    print(f"reset:                 {reset * 1e3:6.1f} ms  over {n_resets} resets")
    if args.processes > 1:
        with multiprocessing.get_context("spawn").Pool(args.processes) as pool:
            steps = [s for s, _, _ in pool.starmap(step_time, [(args.env, args.steps)]
                                                   * args.processes)]
        print(f"{args.processes} copies at once: step {np.mean(steps) * 1e3:6.1f} ms each; "
              f"{sum(1 / s for s in steps) * step:.2f}x the steps per second of one copy alone")


if __name__ == "__main__":
    main()
