"""A peer on the same task: Stable-Baselines3's SAC, DDPG (OU noise) and PPO on the training ramp.

What a user would pick instead of algos/. Each run uses the paper's sizes and budgets
where SB3 can express them, read from this repository's configs (algos/*.py), and is
validated exactly as ours are: every eval_every env steps, eval_episodes deterministic
episodes on the episode seeds VALIDATION_SEED + k (algos/core.validate). Each run
writes RUN/config.json (what ran, the packages' versions, SB3's among them, the numerics,
the commit and the command) and RUN/progress.csv (step, eval_return, eval_length, time),
which services/plots.py and the summary below read as they read ours.

Where SB3 differs from the paper, SB3's own way is kept, because that is what its user gets:
  - SAC: no state-value network (the 2018 soft Q and V of the paper), one learning rate
    for actor and critic (SB3's default 3e-4; the paper has 1e-4 and 1e-3), n_critics=1
    as the paper's one soft Q, α fixed at 1/inv_alpha;
  - DDPG: one learning rate (SB3's default 1e-3, the paper's critic rate; its actor has
    1e-4);
  - PPO: SB3 clips each gradient step's norm at 0.5 (ours: off).
Beside them, --algo sac-default is SB3's own SAC with only the paper's network sizes and
budget: two critics, ent_coef="auto" (α tuned to a target entropy), SB3's learning rate,
buffer and batch, what a user who picks SB3 gets.

Optional dependency: pip install stable-baselines3 (2.9.2 was used; docs/results/earlier.md).

Usage, from the repository root:
    python -m benchmarks.peer_sb3 [--algo sac ddpg ppo sac-default] [--seeds 0] [--workers 2]
                                  [--out runs/peer-sb3] [--ours runs/fig5a] [--png peer.png]
    python -m benchmarks.peer_sb3 --redraw --out docs/results/runs/peer-sb3 \
                                  --ours docs/results/runs/fig5a --png peer-sb3.png
With --redraw nothing is trained: the summary and the figure come from the runs in --out.
With --ours it also prints each group's mean return and the comparisons of the plan's
secondary family (docs/results/plan.md, addendum (b); services/peer.py).
"""
import argparse
import csv
import json
import os
import time
from multiprocessing import get_context
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the env ids)
from services import summary as summaries
from services import plots, folder_contract, peer
from envs.baselines import validation_levels
from algos.core import validate
from algos.training_run import VALIDATION_SEED
from algos.ddpg import DDPGConfig
from algos.ppo import PPOConfig
from algos.sac import SACConfig

ENV_ID = "Laelaps-Ramp10-v0"
CONFIGS = {"sac": SACConfig(), "ddpg": DDPGConfig(), "ppo": PPOConfig(),
           "sac-default": SACConfig()}      # SB3's own SAC: only sizes and budget are ours


def model(algo, env, seed):
    """The SB3 model of `algo` with the paper's sizes (see the module docstring)."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

    cfg = CONFIGS[algo]
    if algo == "ppo":
        return sb3.PPO("MlpPolicy", env, learning_rate=cfg.lr_pi, n_steps=cfg.rollout_steps,
                       batch_size=cfg.minibatch_size, n_epochs=cfg.epochs, gamma=cfg.gamma,
                       gae_lambda=cfg.lam, clip_range=cfg.clip_eps, seed=seed,
                       policy_kwargs={"net_arch": {"pi": list(cfg.hidden), "vf": list(cfg.hidden)},
                                      "log_std_init": cfg.log_std_init})
    off_policy = dict(buffer_size=cfg.buffer_size, learning_starts=cfg.update_after,
                      batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma, train_freq=1,
                      gradient_steps=1, seed=seed)
    if algo == "sac":
        return sb3.SAC("MlpPolicy", env, ent_coef=1.0 / cfg.inv_alpha,
                       policy_kwargs={"net_arch": list(cfg.hidden), "n_critics": 1}, **off_policy)
    if algo == "sac-default":        # two critics, ent_coef="auto", SB3's learning rate
        return sb3.SAC("MlpPolicy", env, policy_kwargs={"net_arch": list(cfg.hidden)}, seed=seed)
    n = env.action_space.shape[0]
    noise = OrnsteinUhlenbeckActionNoise(np.full(n, cfg.ou_mu), np.full(n, cfg.ou_sigma),
                                         theta=cfg.ou_theta, dt=cfg.ou_dt)
    return sb3.DDPG("MlpPolicy", env, action_noise=noise,
                    policy_kwargs={"net_arch": list(cfg.hidden)}, **off_policy)


def settings(algo, seed, steps):
    """A peer run's config.json: what ran (SB3's version among the packages), and where."""
    return {"peer": "stable-baselines3", "algo": algo, "env": ENV_ID, "seed": seed,
            "total_steps": steps, "eval_every": CONFIGS[algo].eval_every,
            "eval_episodes": CONFIGS[algo].eval_episodes,
            **folder_contract.provenance((*folder_contract.PACKAGES, "stable-baselines3"))}


def train_one(task):
    """Train one SB3 run, validating as ours do; returns its folder."""
    algo, seed, run_dir, steps = task
    os.environ["OMP_NUM_THREADS"] = "1"
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    cfg = CONFIGS[algo]
    validation_env = gym.make(ENV_ID)
    agent = model(algo, gym.make(ENV_ID), seed)
    start = time.perf_counter()

    class Validation(BaseCallback):
        def _on_step(self):
            step = self.num_timesteps
            if step % cfg.eval_every == 0 or step == steps:
                act = lambda obs: agent.predict(obs, deterministic=True)[0]   # noqa: E731
                ret, length = validate(validation_env, act, cfg.eval_episodes, VALIDATION_SEED)
                writer.writerow([step, ret, length, round(time.perf_counter() - start, 1)])
                log.flush()
            return True

    folder_contract.write_atomically(run_dir / folder_contract.CONFIG,
                                     json.dumps(settings(algo, seed, steps), indent=2) + "\n")
    with open(run_dir / "progress.csv", "w", newline="") as log:
        writer = csv.writer(log)
        writer.writerow(["step", "eval_return", "eval_length", "time"])
        agent.learn(total_timesteps=steps, callback=Validation())
    validation_env.close()
    return run_dir


def summary(run_dirs):
    """The columns of figures.py's --summary, for runs that have only a progress.csv."""
    print(summaries.stats_header(24))
    for run_dir in run_dirs:
        stats = summaries.run_stats(folder_contract.read_progress(run_dir))
        print(summaries.stats_row(Path(run_dir).name, stats, 24))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", nargs="+", choices=sorted(CONFIGS),
                        default=["sac", "ddpg", "ppo"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--workers", type=int, default=2, help="runs trained at once")
    parser.add_argument("--steps", type=int, help="env steps of every run (default: the paper's)")
    parser.add_argument("--out", type=Path, default=Path("runs/peer-sb3"))
    parser.add_argument("--ours", type=Path, help="a folder of our runs to draw beside the peer's")
    parser.add_argument("--png", type=Path, default=Path("peer-sb3.png"), help="with --ours")
    parser.add_argument("--redraw", action="store_true",
                        help="train nothing: summarise and draw the runs already in --out")
    args = parser.parse_args()
    if args.workers < 1 or (args.steps is not None and args.steps < 1):
        parser.error("--workers and --steps must be at least 1")
    if args.ours is not None and not args.ours.is_dir():
        parser.error(f"--ours {args.ours}: no such folder")
    tasks = [(algo, seed, args.out / f"sb3-{algo}-s{seed}",
              args.steps or CONFIGS[algo].total_steps) for algo in args.algo for seed in args.seeds]
    if args.redraw:
        missing = [str(run_dir) for _, _, run_dir, _ in tasks if not run_dir.is_dir()]
        if missing:
            parser.error(f"--redraw: no run {missing[0]}")
        run_dirs = [run_dir for _, _, run_dir, _ in tasks]
    else:
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            parser.error("needs Stable-Baselines3: pip install stable-baselines3")
        taken = [str(run_dir) for _, _, run_dir, _ in tasks if run_dir.exists()]
        if taken:
            parser.error(f"{taken[0]} exists; runs are never overwritten: choose another --out")
        for _, _, run_dir, _ in tasks:
            run_dir.mkdir(parents=True)
        with get_context("spawn").Pool(args.workers) as pool:
            run_dirs = pool.map(train_one, tasks, chunksize=1)

    summary(run_dirs)
    if args.ours is not None:
        ours = summaries.group_by_algo(sorted(args.ours.iterdir()))
        groups = {f"ours: {algo}": dirs for algo, dirs in ours.items() if algo in args.algo}
        for algo in args.algo:
            groups[f"SB3: {algo}"] = [d for a, _, d, _ in tasks if a == algo]
        values = peer.mean_returns(groups)
        print("\n" + peer.groups_table(values) + "\n" + peer.comparison_table(peer.family(values)), end="")
        # One panel per algorithm: ours, SB3's of the paper's settings, SB3's default SAC.
        panels = {name.upper(): {label: runs for label, runs in groups.items()
                                 if label.split(": ")[1] in (name, f"{name}-default")}
                  for name in ("sac", "ddpg", "ppo") if any(a.startswith(name) for a in args.algo)}
        plots.learning_curve_panels(panels, args.png, "Validation return: ours and SB3",
                                    levels=validation_levels(ENV_ID, CONFIGS["sac"].eval_episodes))
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
