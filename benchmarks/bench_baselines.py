"""Baselines on every scenario: how far each gets, and why it stops.

The neutral action (every centre mid-range), a few hand-picked constant actions, and one
hand-made feedback policy that steers against the yaw; five seeds each. A learned policy
has to beat the constant actions to show that learning helps; the feedback policy shows
that steering with the observation can.

Usage, from the repository root: python -m benchmarks.bench_baselines [--seeds N] [--env ID ...]
"""
import argparse
from collections import Counter

import gymnasium as gym
import numpy as np

import envs


def legs(x_front, y_front, x_hind, y_hind):
    """An action with the same centre on both front legs and on both hind legs."""
    return np.array([x_front, y_front] * 2 + [x_hind, y_hind] * 2, dtype=np.float32)


def yaw_feedback(obs, gain=3.0, rate_gain=0.3):
    """Toes back, plus left toes forward and right toes back in proportion to the yaw."""
    action = legs(-0.5, 0, -0.5, 0)
    u = gain * (obs[2] + rate_gain * obs[5])
    action[[0, 4]] -= u                    # LF, LH x_c
    action[[2, 6]] += u                    # RF, RH x_c
    return np.clip(action, -1.0, 1.0)


POLICIES = {
    "neutral": legs(0, 0, 0, 0),
    "toes back": legs(-0.5, 0, -0.5, 0),
    "hind toes back": legs(0, 0, -0.5, 0),
    "front short, hind long": legs(0, 1, 0, -1),
    "toes forward": legs(0.5, 0, 0.5, 0),
    "yaw feedback": yaw_feedback,
}


def rollout(env_id, policy, seed):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    ret, steps = 0.0, 0
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs) if callable(policy) else policy)
        ret, steps = ret + r, steps + 1
        if terminated or truncated:
            env.close()
            return ret, info["distance"], info["termination_reason"] or "time limit", steps


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--env", nargs="+", default=list(envs.ENV_IDS), help="env ids (default: all)")
    args = parser.parse_args()
    print("env id                   policy                   return (mean, min-max)  "
          "distance [m]  goal  why it ended")
    for env_id in args.env:
        for name, policy in POLICIES.items():
            runs = [rollout(env_id, policy, seed) for seed in range(args.seeds)]
            ret = np.array([r[0] for r in runs])
            dist = np.array([r[1] for r in runs])
            reasons = Counter(r[2] for r in runs)
            print(f"{env_id:24s} {name:24s} {ret.mean():5.2f} ({ret.min():5.2f} - {ret.max():5.2f})"
                  f"    {dist.mean():9.2f}  {reasons['goal']}/{args.seeds}  "
                  + ", ".join(f"{k} {v}" for k, v in reasons.most_common()))


if __name__ == "__main__":
    main()
