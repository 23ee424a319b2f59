"""Cost of env.step (1 s of simulated trotting) and env.reset, on one core.

Targets: step at most 40 ms, reset at most 50 ms of wall time. Steps are taken on the
training ramp with random actions (episodes reset when they end, resets not counted in
the step time).

Usage, from the repository root: python -m benchmarks.bench_env [--steps N]
"""
import argparse
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the env ids)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--env", default="Laelaps-Ramp10-v0")
    args = parser.parse_args()

    start = time.perf_counter()
    env = gym.make(args.env)
    made = time.perf_counter() - start
    rng = np.random.default_rng(0)
    step_time, reset_times, n_steps = 0.0, [], 0
    start = time.perf_counter()
    env.reset(seed=0)
    reset_times.append(time.perf_counter() - start)
    while n_steps < args.steps:
        action = rng.uniform(-1, 1, 8).astype(np.float32)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        step_time += time.perf_counter() - start
        n_steps += 1
        if terminated or truncated:
            start = time.perf_counter()
            env.reset(seed=n_steps)
            reset_times.append(time.perf_counter() - start)
    env.close()
    print(f"env {args.env}: gym.make {made * 1e3:.0f} ms (once)")
    print(f"step  (1 s simulated): {step_time / n_steps * 1e3:6.1f} ms  over {n_steps} steps"
          f"  = {1 / (step_time / n_steps):5.1f}x real time")
    print(f"reset:                 {np.mean(reset_times) * 1e3:6.1f} ms  over {len(reset_times)} resets")


if __name__ == "__main__":
    main()
