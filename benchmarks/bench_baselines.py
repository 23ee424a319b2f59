"""Baselines on every scenario: how often each reaches the goal, and why it stops.

First a random search for the best constant action on the training ramp: the neutral
action and `--constants` actions drawn uniformly from the 8-D box, each on the same
`--seeds` search seeds (from 30,000 on). Then the table, on `--seeds` other episode seeds
(from 50,000 on; training uses neither set): the neutral action, the constant that won
the search and the hand-made yaw feedback (envs/baselines.py) on every scenario. The
winner is measured again on seeds it was not chosen on, because the best of 101 scores
on the same 20 episodes is the luckiest of them, not the best constant.

With --start-yaw the start heading is set instead of drawn (reset's `start_yaw` option)
and only the neutral action and the feedback run, on the training ramp or the --env
given: how their goal counts fall with the heading error the start hands them
(docs/env.md).

With --reference-physics every episode runs at the authors' 1 ms physics step with
PyBullet's default 50 solver iterations instead of the default 2.5 ms and 20: the check
that the faster step leaves the task's outcomes as they are (docs/performance.md).

Usage, from the repository root:
    python -m benchmarks.bench_baselines [--seeds 20] [--constants 100] [--workers 2]
                                         [--env ID ...] [--reference-physics]
    python -m benchmarks.bench_baselines --start-yaw 0 0.04 0.08 0.12 [--seeds 20] [--env ID ...]
"""
import argparse
from collections import Counter
from multiprocessing import Pool

import gymnasium as gym
import numpy as np

import envs
from envs.baselines import POLICIES, constant, random_constants
from envs.laelaps_env import MAX_YAW
from robot.params import PHYSICS_DT

FIRST_SEED = 50_000          # the table's episodes
FIRST_SEARCH_SEED = 30_000   # the random search's episodes
SEARCH_SEED = 0              # the draw of the random constants
REFERENCE_PHYSICS = {"physics_dt": PHYSICS_DT, "solver_iterations": 50}   # the authors' step


def episode(task):
    """(env id, policy name or a constant action, seed, env kwargs, reset options) ->
    (return, distance, reason, |yaw| after the first step)."""
    env_id, policy, seed, physics, options = task
    act = POLICIES[policy] if isinstance(policy, str) else constant(policy)
    env = gym.make(env_id, **physics)
    obs, _ = env.reset(seed=seed, options=options)
    ret, first_yaw = 0.0, None
    while True:
        obs, r, terminated, truncated, info = env.step(act(obs))
        ret += r
        first_yaw = abs(float(obs[2])) if first_yaw is None else first_yaw
        if terminated or truncated:
            env.close()
            return ret, info["distance"], info["termination_reason"] or "time limit", first_yaw


def run_all(pool, tasks):
    return pool.map(episode, tasks, chunksize=4)


def search_constants(pool, n_constants, seeds, physics):
    """Goals reached by the neutral action and each random constant on the training ramp."""
    candidates = np.vstack([np.zeros((1, 8), np.float32), random_constants(n_constants, SEARCH_SEED)])
    results = run_all(pool, [("Laelaps-Ramp10-v0", tuple(a), s, physics, None)
                             for a in candidates for s in seeds])
    goals = np.array([r[2] == "goal" for r in results]).reshape(len(candidates), len(seeds)).sum(1)
    return candidates, goals


def print_row(env_id, label, runs, n_seeds):
    ret = np.array([r[0] for r in runs])
    dist = np.array([r[1] for r in runs])
    reasons = Counter(r[2] for r in runs)
    yaw = [[r[3] for r in runs if (r[2] == "goal") == reached] for reached in (True, False)]
    print(f"| {env_id.removeprefix('Laelaps-').removesuffix('-v0')} | {label} | {ret.mean():.2f} "
          f"({ret.min():.2f} - {ret.max():.2f}) | {dist.mean():.2f} | {reasons['goal']}/{n_seeds} | "
          + ", ".join(f"{k} {v}" for k, v in reasons.most_common())
          + " | " + " / ".join(f"{np.mean(y):.3f}" if y else "-" for y in yaw) + " |", flush=True)


HEADER = ("| env | policy | return: mean (min - max) | distance [m] | goal | why it ended "
          "| abs yaw after 1 s [rad]: goal / not |\n|---|---|---|---|---|---|---|")


def sweep_start_yaw(pool, env_ids, headings, seeds, physics):
    """The neutral action and the feedback with the start heading set, not drawn."""
    for env_id in env_ids:
        print(f"{env_id}\n" + HEADER.replace("| env |", "| start yaw [rad] |", 1))
        for yaw in headings:
            for label, policy in (("neutral", "neutral"), ("hand-made feedback", "feedback")):
                runs = run_all(pool, [(env_id, policy, s, physics, {"start_yaw": yaw})
                                      for s in seeds])
                print_row(f"{yaw:+.2f}", label, runs, len(seeds))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="episode seeds per policy")
    parser.add_argument("--constants", type=int, default=100, help="random constant actions")
    parser.add_argument("--workers", type=int, default=2, help="episodes run in parallel")
    parser.add_argument("--env", nargs="+",
                        help="env ids (default: all; with --start-yaw, the training ramp)")
    parser.add_argument("--start-yaw", nargs="+", type=float, metavar="RAD",
                        help="set the start heading to each of these instead of drawing it")
    parser.add_argument("--reference-physics", action="store_true",
                        help="the authors' 1 ms step with 50 solver iterations")
    args = parser.parse_args()
    args.env = args.env or (["Laelaps-Ramp10-v0"] if args.start_yaw else list(envs.ENV_IDS))
    for name in ("seeds", "constants", "workers"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1")
    unknown = [env_id for env_id in args.env if env_id not in envs.ENV_IDS]
    if unknown:
        parser.error(f"unknown env id {unknown[0]!r}; Laelaps ids: {', '.join(envs.ENV_IDS)}")
    bad_yaw = [yaw for yaw in args.start_yaw or () if not abs(yaw) < MAX_YAW]
    if bad_yaw:
        parser.error(f"--start-yaw {bad_yaw[0]} is not below the yaw limit {MAX_YAW} rad")
    seeds = range(FIRST_SEED, FIRST_SEED + args.seeds)
    search_seeds = range(FIRST_SEARCH_SEED, FIRST_SEARCH_SEED + args.seeds)
    physics = REFERENCE_PHYSICS if args.reference_physics else {}

    with Pool(args.workers) as pool:
        if args.start_yaw:
            sweep_start_yaw(pool, args.env, args.start_yaw, seeds, physics)
            return
        candidates, goals = search_constants(pool, args.constants, search_seeds, physics)
        best = candidates[int(np.argmax(goals))]
        print(f"random search on Laelaps-Ramp10-v0, search seeds {search_seeds.start}-"
              f"{search_seeds.stop - 1}: neutral {goals[0]}/{args.seeds}; best of the neutral and "
              f"{args.constants} random constants {goals.max()}/{args.seeds}: "
              f"{np.array2string(best, precision=2, separator=', ')}")
        print("goals reached: number of constants " + ", ".join(
            f"{k}: {c}" for k, c in enumerate(np.bincount(goals[1:], minlength=args.seeds + 1)) if c))
        print(f"\nthe table: seeds {seeds.start}-{seeds.stop - 1}\n{HEADER}")
        policies = {"neutral": "neutral", "best constant": tuple(best),
                    "hand-made feedback": "feedback"}
        for env_id in args.env:
            for label, policy in policies.items():
                runs = run_all(pool, [(env_id, policy, s, physics, None) for s in seeds])
                print_row(env_id, label, runs, args.seeds)


if __name__ == "__main__":
    main()
