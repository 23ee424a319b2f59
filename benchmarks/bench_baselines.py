"""Baselines on every scenario: how often each reaches the goal, and why it stops.

First the search for the best constant action on the training ramp, four ways, every
candidate scored by its goals (then its mean return) on the same `--search-seeds` search
seeds (from 30,000 on):
  - random:  the neutral action and `--constants` actions drawn uniformly from the 8-D box;
  - shared:  every leg at the same centre, a 9 x 9 grid over (x_c, y_c);
  - pairs:   the front legs at one centre and the hind legs at another, a 5^4 grid,
             screened on the first 5 search seeds, its 25 best scored on all of them;
  - cem:     a cross-entropy search in the 8-D box (6 generations of 24, the 6 best set
             the next generation's mean and spread).
Then the table, on `--seeds` other episode seeds (from 50,000 on; training uses neither
set), each goal count with Wilson's 95 % interval: on the training ramp the neutral action,
each search's winner and the hand-made yaw feedback (envs/baselines.py); on the other
scenarios the neutral action, the best of the four winners and the feedback. The winners
are measured again on seeds they were not chosen on, because the best of hundreds of
scores on the same episodes is the luckiest of them, not the best constant.

With --start-yaw the start heading is set instead of drawn (reset's `start_yaw` option)
and only the neutral action and the feedback run, on the training ramp or the --env
given: how their goal counts fall with the heading error the start hands them
(docs/env.md).

With --reference-physics every episode runs at the authors' 1 ms physics step with
PyBullet's default 50 solver iterations instead of the default 2.5 ms and 20: the check
that the faster step leaves the task's outcomes as they are (docs/performance.md).

Usage, from the repository root:
    python -m benchmarks.bench_baselines [--seeds 100] [--search-seeds 20] [--constants 100]
                                         [--search random shared pairs cem] [--workers 2]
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
from services.stats import wilson_interval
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


def score(pool, candidates, seeds, physics):
    """(goals, mean return) of each constant action on the training ramp's `seeds`."""
    results = run_all(pool, [("Laelaps-Ramp10-v0", tuple(map(float, a)), s, physics, None)
                             for a in candidates for s in seeds])
    goals = np.array([r[2] == "goal" for r in results]).reshape(len(candidates), len(seeds))
    returns = np.array([r[0] for r in results]).reshape(len(candidates), len(seeds))
    return goals.sum(1), returns.mean(1)


def ranked(candidates, goals, returns):
    """Best first: most goals, then the higher mean return; ties keep the candidates' order."""
    order = np.lexsort((np.arange(len(goals)), -returns, -goals))
    return np.asarray(candidates)[order], goals[order], returns[order]


def search_random(pool, seeds, physics, n_constants):
    """The neutral action and n_constants actions drawn uniformly from the 8-D box."""
    candidates = np.vstack([np.zeros((1, 8), np.float32), random_constants(n_constants, SEARCH_SEED)])
    return ranked(candidates, *score(pool, candidates, seeds, physics))


def search_shared(pool, seeds, physics, n_constants):
    """Every leg at one centre: a grid over (x_c, y_c) in action units."""
    levels = np.linspace(-1.0, 1.0, 9)
    candidates = np.array([[x, y] * 4 for x in levels for y in levels], np.float32)
    return ranked(candidates, *score(pool, candidates, seeds, physics))


def search_pairs(pool, seeds, physics, n_constants, screen_seeds=5, kept=25):
    """Front legs at one centre, hind legs at another: a grid over (x_f, y_f, x_h, y_h),
    screened on the first seeds, the best scored on all of them."""
    levels = np.linspace(-1.0, 1.0, 5)
    grid = np.array(np.meshgrid(levels, levels, levels, levels, indexing="ij")).reshape(4, -1).T
    candidates = np.array([[xf, yf, xf, yf, xh, yh, xh, yh] for xf, yf, xh, yh in grid], np.float32)
    screened, _, _ = ranked(candidates, *score(pool, candidates, seeds[:screen_seeds], physics))
    return ranked(screened[:kept], *score(pool, screened[:kept], seeds, physics))


def search_cem(pool, seeds, physics, n_constants, generations=6, population=24, n_elite=6,
               min_spread=0.2):
    """Cross-entropy search: draw a generation from N(mean, spread²) clipped to the box, move
    mean and spread to those of its best; the best candidate ever scored wins. The floor on
    the spread keeps it searching: 6 elites' spread shrinks faster than their mean moves."""
    rng = np.random.default_rng(SEARCH_SEED)
    mean, spread = np.zeros(8), np.full(8, 0.5)
    tried, goals, returns = [], [], []
    for _ in range(generations):
        generation = np.clip(rng.normal(mean, spread, (population, 8)), -1.0, 1.0)
        g, r = score(pool, generation, seeds, physics)
        elite, _, _ = ranked(generation, g, r)
        mean, spread = elite[:n_elite].mean(0), np.maximum(elite[:n_elite].std(0), min_spread)
        tried.append(generation), goals.append(g), returns.append(r)
    return ranked(np.vstack(tried).astype(np.float32), np.concatenate(goals), np.concatenate(returns))


SEARCHES = {"random": search_random, "shared": search_shared, "pairs": search_pairs,
            "cem": search_cem}


def print_row(env_id, label, runs, n_seeds):
    ret = np.array([r[0] for r in runs])
    dist = np.array([r[1] for r in runs])
    reasons = Counter(r[2] for r in runs)
    yaw = [[r[3] for r in runs if (r[2] == "goal") == reached] for reached in (True, False)]
    print(f"| {env_id.removeprefix('Laelaps-').removesuffix('-v0')} | {label} | {ret.mean():.2f} "
          f"({ret.min():.2f} - {ret.max():.2f}) | {dist.mean():.2f} | {reasons['goal']}/{n_seeds} "
          "({:.2f}-{:.2f}) | ".format(*wilson_interval(reasons["goal"], n_seeds))
          + ", ".join(f"{k} {v}" for k, v in reasons.most_common())
          + " | " + " / ".join(f"{np.mean(y):.3f}" if y else "-" for y in yaw) + " |", flush=True)


HEADER = ("| env | policy | return: mean (min - max) | distance [m] | goal (95 % interval) "
          "| why it ended "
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


def fmt(action):
    return "[" + " ".join(f"{a:+.2f}" for a in np.asarray(action)) + "]"


def search_all(pool, names, seeds, physics, n_constants):
    """Each search's winner, with what it scored on the search seeds."""
    winners = {}
    for name in names:
        candidates, goals, returns = SEARCHES[name](pool, seeds, physics, n_constants)
        neutral_rank = [i for i, a in enumerate(candidates) if not np.any(a)]
        print(f"{name}: {len(candidates)} candidates scored on all {len(seeds)} search seeds; "
              f"the best {goals[0]}/{len(seeds)} (mean return {returns[0]:.2f}): {fmt(candidates[0])}"
              + (f"; the neutral action ranks {neutral_rank[0] + 1}" if neutral_rank else ""))
        print("  goals reached: number of candidates " + ", ".join(
            f"{k}: {c}" for k, c in enumerate(np.bincount(goals, minlength=len(seeds) + 1)) if c),
              flush=True)
        winners[name] = (candidates[0], goals[0], returns[0])
    return winners


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100, help="episode seeds of each table row")
    parser.add_argument("--search-seeds", type=int, default=20,
                        help="episode seeds each candidate of the search is scored on")
    parser.add_argument("--constants", type=int, default=100,
                        help="actions drawn by the random search")
    parser.add_argument("--search", nargs="+", choices=SEARCHES, default=list(SEARCHES),
                        help="the searches for the best constant (default: all four)")
    parser.add_argument("--workers", type=int, default=2, help="episodes run in parallel")
    parser.add_argument("--env", nargs="+",
                        help="env ids (default: all; with --start-yaw, the training ramp)")
    parser.add_argument("--start-yaw", nargs="+", type=float, metavar="RAD",
                        help="set the start heading to each of these instead of drawing it")
    parser.add_argument("--reference-physics", action="store_true",
                        help="the authors' 1 ms step with 50 solver iterations")
    args = parser.parse_args()
    args.env = args.env or (["Laelaps-Ramp10-v0"] if args.start_yaw else list(envs.ENV_IDS))
    for name in ("seeds", "search_seeds", "constants", "workers"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1")
    unknown = [env_id for env_id in args.env if env_id not in envs.ENV_IDS]
    if unknown:
        parser.error(f"unknown env id {unknown[0]!r}; Laelaps ids: {', '.join(envs.ENV_IDS)}")
    bad_yaw = [yaw for yaw in args.start_yaw or () if not abs(yaw) < MAX_YAW]
    if bad_yaw:
        parser.error(f"--start-yaw {bad_yaw[0]} is not below the yaw limit {MAX_YAW} rad")
    seeds = range(FIRST_SEED, FIRST_SEED + args.seeds)
    search_seeds = range(FIRST_SEARCH_SEED, FIRST_SEARCH_SEED + args.search_seeds)
    physics = REFERENCE_PHYSICS if args.reference_physics else {}

    with Pool(args.workers) as pool:
        if args.start_yaw:
            sweep_start_yaw(pool, args.env, args.start_yaw, seeds, physics)
            return
        print(f"the search on Laelaps-Ramp10-v0, search seeds {search_seeds.start}-"
              f"{search_seeds.stop - 1}")
        winners = search_all(pool, args.search, search_seeds, physics, args.constants)
        best = max(winners, key=lambda name: winners[name][1:])    # goals, then mean return
        print(f"\nthe table: seeds {seeds.start}-{seeds.stop - 1}; the best constant is the "
              f"{best} search's\n{HEADER}")
        for env_id in args.env:
            policies = {"neutral": "neutral"}
            for name, (action, _, _) in winners.items():
                if env_id == "Laelaps-Ramp10-v0" or name == best:
                    policies[f"best constant ({name}): {fmt(action)}"] = tuple(map(float, action))
            policies["hand-made feedback"] = "feedback"
            for label, policy in policies.items():
                runs = run_all(pool, [(env_id, policy, s, physics, None) for s in seeds])
                print_row(env_id, label, runs, args.seeds)


if __name__ == "__main__":
    main()
