"""Proximal Policy Optimization (PPO) with the clipped objective, paper section 3.4, eq. (7)
(Schulman, Wolski, Dhariwal, Radford and Klimov 2017, the paper's [19]).

On-policy: collect a rollout of `rollout_steps` env steps with the current Gaussian
policy, estimate advantages with GAE(λ), improve the policy for `epochs` passes of
minibatches on the clipped objective, fit V(s) to the returns, then throw the rollout
away. Sample efficiency is the price: every transition is used for one update only.

Pseudocode (sections as in ddpg.py and sac.py):
    repeat:
        collect T = rollout_steps transitions with a ~ N(μ(s), σ²)  # 5. act, 6. train
        Â_t = GAE(λ) from δ_t = r_t + γ (1 − d_t) V(s_{t+1}) − V(s_t)  # 3. gae
        for epochs: for minibatches of the rollout:
            π: maximise eq. (7), L^CLIP                             # 3. loss_pi
            V: minimise (V(s_t) − (Â_t + V_old(s_t)))²                # 3. loss_v
        discard the rollout                                         # 4. update
    every eval_every steps: validate with a = μ(s), log, checkpoint

The PPO the authors ran is "based on" Lapan's book code (Deep RL Hands-On, 2nd ed., repo
PacktPublishing/Deep-Reinforcement-Learning-Hands-On-Second-Edition, Chapter19/
04_train_ppo.py at commit c167e03, lib/__init__.py at e16148b, lib/model.py at 5e2ef1a).
It differs in six fields here, all set by AUTHORS (train.py --preset authors): log σ starts
at 0 (`log_std_init`); μ ends in a tanh (`tanh_mu`); the log-probability is the book's
helper, with its variance/std quirk, and the ratio and clip are taken per action
dimension (`log_prob`); the rollout stores the clipped action (`store_clipped`);
advantages are normalised over the whole rollout (`normalize_over`); minibatches are taken
in order (`shuffle`). The learning rates, epochs and rollout stay the paper's.
"""
import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn

from algos.config import NON_NEGATIVE, POSITIVE, RATE, UNIT_INTERVAL, check_config, param
from algos.core import (OPTIMIZERS, Rollout, finite, grad_norm, make_optimizer, mlp, pack,
                        seed_everything, to_env_action, unpack)
from algos.training_run import TrainingRun

ALGO = "ppo"


# --- 1. Config -------------------------------------------------------------------------------
@dataclass
class PPOConfig:
    # The paper's section 4.2 and 4.3.
    total_steps: int = param(25_000, "env steps of training (paper 4.3: PPO needed 25K)",
                             POSITIVE)
    hidden: tuple = param((64, 64), "hidden units of actor and critic (paper 4.2)")
    lr_pi: float = param(1e-3, "actor learning rate (paper 4.2)", RATE)
    lr_v: float = param(1e-3, "critic learning rate (paper 4.2)", RATE)
    rollout_steps: int = param(256, "env steps T per rollout, the 'trajectory size' (paper 4.2)",
                               POSITIVE)
    minibatch_size: int = param(64, "minibatch size (paper 4.2)", POSITIVE)
    epochs: int = param(30, "passes over each rollout (paper 4.2)", POSITIVE)
    eval_every: int = param(500, "env steps between validations (paper 4.3)", POSITIVE)
    optimizer: str = param("adam", "adam, sgd or adabound", OPTIMIZERS)
    # --- Beyond the paper: standard values, and options -----------------------------------
    seed: int = param(0, "seed of Python, numpy, torch and the env")
    gamma: float = param(0.99, "discount γ (standard value; the paper is silent)", UNIT_INTERVAL)
    lam: float = param(0.95, "GAE λ (standard value, Schulman et al. 2016; paper silent)",
                       UNIT_INTERVAL)
    clip_eps: float = param(0.2, "clip range ε of eq. (7) (standard value of [19]; paper silent)",
                            POSITIVE)
    log_std_init: float = param(-0.5, "initial log σ of the Gaussian policy (standard value)")
    normalize_adv: bool = param(True, "normalise advantages (standard practice; where: "
                                      "normalize_over)")
    eval_episodes: int = param(10, "deterministic episodes per validation (the authors ran 2 "
                                   "from one fixed start; docs/errata.md)", POSITIVE)
    device: str = param("cpu", "torch device for the networks: cpu or cuda")
    normalize_over: str = param("minibatch", "normalise advantages per minibatch (SB3) or "
                                             "over the rollout (Spinning Up; the authors' code)",
                                ("minibatch", "rollout"), option=True)
    shuffle: bool = param(True, "minibatches drawn in a random order each epoch (false: in "
                                "order, the authors' code)", option=True)
    tanh_mu: bool = param(False, "a tanh on μ(s) (the authors' code)", option=True)
    log_prob: str = param("gaussian", "gaussian (log N(a; μ, σ), summed) or lapan (the book's "
                                      "helper, exp(log σ) taken as the variance, ratio and clip "
                                      "per dimension: the authors' code)",
                          ("gaussian", "lapan"), option=True)
    store_clipped: bool = param(False, "the rollout stores the action clipped to [−1, 1] (the "
                                       "authors' code) instead of the Gaussian sample",
                                option=True)
    target_kl: float = param(0.0, "stop a rollout's epochs once the KL from π_old passes 1.5 "
                                  "target_kl (0: off, all epochs; Spinning Up: 0.01)",
                             NON_NEGATIVE, option=True)
    max_grad_norm: float = param(0.0, "clip each gradient step's norm to this (0: off; "
                                      "CleanRL: 0.5)", NON_NEGATIVE, option=True)
    final_lr: float = param(0.1, "AdaBound's final learning rate, where its bounds close in",
                            POSITIVE, option=True)

    def __post_init__(self):
        check_config(self)
        if self.minibatch_size > self.rollout_steps:
            raise ValueError(f"PPOConfig.minibatch_size ({self.minibatch_size}) must not exceed "
                             f"rollout_steps ({self.rollout_steps})")


# What the authors' code sets differently (train.py --preset authors): lib/model.py's
# ModelActor (tanh on μ, logstd = zeros), AgentA2C (clips the action it returns, which the
# experience source stores), 04_train_ppo.py (advantages normalised over the trajectory,
# minibatches by offset), lib/__init__.py's calc_logprob.
AUTHORS = {"log_std_init": 0.0, "tanh_mu": True, "log_prob": "lapan", "store_clipped": True,
           "normalize_over": "rollout", "shuffle": False}


# --- 2. Networks -----------------------------------------------------------------------------
class GaussianPolicy(nn.Module):
    """π(a|s) = N(μ(s), σ²), with log σ a learned vector that does not depend on the state.

    log_prob="lapan": log-probabilities by lapan_log_prob, one per action dimension.
    """

    def __init__(self, obs_dim, act_dim, hidden, log_std_init, tanh_mu=False, log_prob="gaussian"):
        super().__init__()
        self.mu = mlp([obs_dim, *hidden, act_dim], nn.Tanh, nn.Tanh if tanh_mu else nn.Identity)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))
        self.lapan = log_prob == "lapan"

    def distribution(self, o):
        return torch.distributions.Normal(finite(self.mu(o), "the policy's μ(s)"),
                                          finite(self.log_std.exp(), "the policy's σ"))

    def log_prob(self, o, a):
        return self.log_prob_of(self.distribution(o), a)

    def log_prob_of(self, dist, a):
        """log π(a|s) from the policy's distribution at s: summed, or per dimension (lapan)."""
        if self.lapan:
            return lapan_log_prob(dist.loc, self.log_std, a)
        return dist.log_prob(a).sum(-1)


# The book's calc_logprob (lib/__init__.py), as it ran, per action dimension i:
#   log p_i = −(μ_i − a_i)² / (2 max(e^{log σ_i}, 10⁻³)) − log √(2π e^{log σ_i})
# Quirk: that is the log-density of N(μ, v) with the *variance* v = e^{log σ} = σ, while the
# agent samples with σ = e^{log σ} as the *standard deviation*. The two agree at σ = 1
# only, which is where log σ starts (0); as σ shrinks, the ratio of eq. (7) is taken under
# a wider density than the one that drew the actions. Trap if copied: the clamp is on the
# variance, so log σ can still fall below log 10⁻³ in the second term.
def lapan_log_prob(mu, log_std, a):
    variance = log_std.exp()
    return (-((mu - a) ** 2) / (2 * variance.clamp(min=1e-3))
            - torch.log(torch.sqrt(2 * math.pi * variance)))


class VFunction(nn.Module):
    """V(s)."""

    def __init__(self, obs_dim, hidden):
        super().__init__()
        self.v = mlp([obs_dim, *hidden, 1], nn.Tanh)

    def forward(self, o):
        return self.v(o).squeeze(-1)


# --- 3. Losses ---------------------------------------------------------------------------------
# GAE(λ) (Schulman et al. 2016):
#   δ_t = r_t + γ V(s_{t+1}) (1 − terminated_t) − V(s_t)
#   Â_t = δ_t + γ λ (1 − ended_t) Â_{t+1},   ended = terminated or truncated
# Trap: bootstrap at a truncation (the time limit cut the episode: V(s_{t+1}) of the real
# last observation counts) but not at a termination; and never let Â run across the end of
# an episode into the next one.
def gae(r, v, v_next, terminated, ended, gamma, lam):
    """Advantages Â_t of a rollout (numpy arrays of length T); v_next = V(s_{t+1})."""
    delta = r + gamma * v_next * (1.0 - terminated) - v
    adv = np.zeros_like(r)
    running = 0.0
    for t in reversed(range(len(r))):
        running = delta[t] + gamma * lam * (1.0 - ended[t]) * running
        adv[t] = running
    return adv


# Eq. (7): L^CLIP(θ) = Ê_t[min(r_t(θ) Â_t, clip(r_t(θ), 1 − ε, 1 + ε) Â_t)],
#          r_t(θ) = π_θ(a_t|s_t) / π_θold(a_t|s_t).   Gradient descent on −L^CLIP.
# logp of shape (B, act_dim) (log_prob="lapan"): a ratio and a clip per dimension, adv
# broadcast over them, the mean over both, as the authors' code.
def loss_pi(logp, logp_old, adv, clip_eps):
    if logp.dim() > adv.dim():
        adv = adv.unsqueeze(-1)
    ratio = torch.exp(logp - logp_old)
    clipped = torch.clamp(ratio, 1 - clip_eps, 1 + clip_eps)
    return -torch.min(ratio * adv, clipped * adv).mean()


# Value loss: L_V = Ê_t[(V(s_t) − R̂_t)²],  R̂_t = Â_t + V_old(s_t)
def loss_v(v, ret):
    return ((v - ret) ** 2).mean()


@torch.no_grad()
def approx_kl(logp, logp_old):
    """KL(π_old ‖ π) estimated from samples of π_old: E[r − 1 − log r], r = π/π_old
    (never negative, unlike E[−log r]); per-dimension log-probabilities are summed first."""
    log_ratio = logp - logp_old
    if log_ratio.dim() > 1:
        log_ratio = log_ratio.sum(-1)
    return (log_ratio.exp() - 1 - log_ratio).mean().item()


def explained_variance(values, returns):
    """1 − Var(returns − V) / Var(returns)."""
    var = np.var(returns)
    return float("nan") if var == 0 else float(1 - np.var(returns - values) / var)


# --- 4. Update -----------------------------------------------------------------------------------
def normalized(adv):
    """Advantages scaled to mean 0 and standard deviation 1 (one advantage: left as it is)."""
    return (adv - adv.mean()) / (adv.std() + 1e-8) if len(adv) > 1 else adv


def gradient_step(optimizer, loss, module, max_norm):
    """One gradient step on `loss`; returns the gradient's norm, measured before the norm is
    clipped to max_norm (option max_grad_norm; 0, the paper's: not clipped)."""
    optimizer.zero_grad()
    loss.backward()
    norm = grad_norm(module)
    if max_norm > 0:
        nn.utils.clip_grad_norm_(module.parameters(), max_norm)
    optimizer.step()
    return norm


class PPO:
    """Actor, critic and their optimizers; one update on a full rollout."""

    def __init__(self, obs_dim, act_dim, cfg: PPOConfig):
        self.cfg = cfg
        self.pi = GaussianPolicy(obs_dim, act_dim, cfg.hidden, cfg.log_std_init, cfg.tanh_mu,
                                cfg.log_prob).to(cfg.device)
        self.v = VFunction(obs_dim, cfg.hidden).to(cfg.device)
        self.pi_opt = make_optimizer(cfg.optimizer, self.pi.parameters(), cfg.lr_pi,
                                     final_lr=cfg.final_lr)
        self.v_opt = make_optimizer(cfg.optimizer, self.v.parameters(), cfg.lr_v,
                                    final_lr=cfg.final_lr)

    PARTS = ("pi", "v", "pi_opt", "v_opt")  # in a checkpoint
    POLICY_PARTS = ("pi",)                 # all that policy() needs (evaluate --export-policy)

    def update(self, rollout: Rollout, rng: np.random.Generator):
        cfg, dev = self.cfg, self.cfg.device
        tensor = lambda x: torch.as_tensor(x, dtype=torch.float32, device=dev)
        o, a, logp_old = tensor(rollout.o), tensor(rollout.a), tensor(rollout.logp)
        with torch.no_grad():
            v_old, v_next = self.v(o).cpu().numpy(), self.v(tensor(rollout.o2)).cpu().numpy()
        adv = gae(rollout.r, v_old, v_next, rollout.terminated, rollout.ended, cfg.gamma, cfg.lam)
        adv, ret = tensor(adv), tensor(adv + v_old)
        over = cfg.normalize_over if cfg.normalize_adv else None
        if over == "rollout":              # Spinning Up's, and the authors' code
            adv = normalized(adv)

        steps = []              # per minibatch: epoch, losses, gradient norms, log ratio
        for epoch in range(cfg.epochs):
            # Spinning Up's early stop (option target_kl; 0, the paper's: every epoch runs):
            # once π is this far from π_old, more epochs would only push it out of the clip.
            if (epoch > 0 and cfg.target_kl > 0
                    and approx_kl(self.pi.log_prob(o, a), logp_old) > 1.5 * cfg.target_kl):
                break
            if cfg.shuffle:                    # minibatches in a new random order each epoch
                order = rng.permutation(rollout.n)
            else:                              # in order: the authors' code
                order = np.arange(rollout.n)
            for start in range(0, rollout.n, cfg.minibatch_size):
                idx = torch.as_tensor(order[start:start + cfg.minibatch_size])
                adv_b = adv[idx]
                if over == "minibatch":        # SB3's
                    adv_b = normalized(adv_b)
                logp = self.pi.log_prob(o[idx], a[idx])
                l_pi = loss_pi(logp, logp_old[idx], adv_b, cfg.clip_eps)
                grad_pi = gradient_step(self.pi_opt, l_pi, self.pi, cfg.max_grad_norm)
                l_v = loss_v(self.v(o[idx]), ret[idx])
                grad_v = gradient_step(self.v_opt, l_v, self.v, cfg.max_grad_norm)
                steps.append((epoch, l_pi.detach(), l_v.detach(), grad_pi, grad_v,
                              logp.detach() - logp_old[idx]))
        rollout.n = 0                           # on-policy: the rollout is used once
        return self.diagnostics(steps, o, a, logp_old, v_old, ret)

    def diagnostics(self, steps, o, a, logp_old, v_old, ret):
        """What update() logs. kl, clip_frac: of the last epoch's minibatches, how far the
        policy had moved from π_old (KL estimate E[r − 1 − log r]) and the share of samples
        outside the clip range. approx_kl: the same KL after the whole update, on the whole
        rollout. explained_variance: how much of the returns' variance V(s) (before the
        update) explains; 1 is perfect, 0 no better than a constant. (With per-dimension
        log-probabilities, clip_frac counts dimensions, as the clip does.)"""
        epochs_run = steps[-1][0] + 1
        log_ratio = torch.cat([step[5] for step in steps if step[0] == epochs_run - 1])
        l_pi_mean, l_v_mean = torch.stack([torch.stack([step[1], step[2]])
                                           for step in steps]).mean(0).tolist()
        kl_after = approx_kl(self.pi.log_prob(o, a), logp_old)
        return {"loss_pi": l_pi_mean, "loss_v": l_v_mean,
                "kl": approx_kl(log_ratio, torch.zeros_like(log_ratio)),
                "clip_frac": ((log_ratio.exp() - 1).abs() > self.cfg.clip_eps).float().mean().item(),
                "std": self.pi.log_std.exp().mean().item(), "approx_kl": kl_after,
                "explained_variance": explained_variance(v_old, ret.cpu().numpy()),
                "epochs": epochs_run, "grad_pi": float(np.mean([step[3] for step in steps])),
                "grad_v": float(np.mean([step[4] for step in steps]))}

    # --- 5. Act ----------------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, o, deterministic=False):
        """(a, log π(a|s)) with a ~ N(μ(s), σ²), or (μ(s), None) when deterministic."""
        o = torch.as_tensor(o, dtype=torch.float32, device=self.cfg.device)
        if deterministic:
            return finite(self.pi.mu(o), "the policy's μ(s)").cpu().numpy(), None
        dist = self.pi.distribution(o)
        a = dist.sample()
        if self.cfg.store_clipped:             # the authors' code
            a = a.clamp(-1.0, 1.0)
        return a.cpu().numpy(), self.pi.log_prob_of(dist, a).cpu().numpy()

    def policy(self, o):
        """The deterministic policy, for validation and evaluation: μ(s), clipped to [−1, 1]."""
        return np.clip(self.act(o, deterministic=True)[0], -1.0, 1.0)

    def state_dict(self):
        return pack(self, self.PARTS)

    def load_state_dict(self, state):
        unpack(self, self.PARTS, state)


# --- 6. Train --------------------------------------------------------------------------------------
# Per validation row: each statistic's mean over the rollout updates since the last, or
# its max where the mean hides the story.
LOGGED = {"loss_pi": "mean", "loss_v": "mean", "kl": "mean", "clip_frac": "mean", "std": "mean",
          "approx_kl": "mean", "approx_kl_max": ("approx_kl", "max"),
          "explained_variance": "mean", "epochs": "mean", "grad_pi": "mean", "grad_v": "mean"}


def train(env_fn, cfg: PPOConfig, run_dir=None, resume=False, progress=None):
    """Train PPO on env_fn() for cfg.total_steps env steps; returns the log rows.

    run_dir, resume, progress: as training_run.TrainingRun, which does the plumbing (the log,
    checkpoints, Ctrl-C) and runs the validations. A checkpoint also holds the rollout collected so far, so a
    resumed run goes on with it.
    """
    seed_everything(cfg.seed)             # Python's, numpy's and torch's generators, first
    run = TrainingRun(ALGO, env_fn, cfg, run_dir, resume, progress)      # plumbing
    env, rng = run.env, run.rng           # plumbing: the training env, the algorithm's generator
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = PPO(obs_dim, act_dim, cfg)
    rollout = Rollout(obs_dim, act_dim, cfg.rollout_steps,
                      act_dim if cfg.log_prob == "lapan" else None)
    # The first reset, env.reset(seed=cfg.seed); or, on a resume, every part loaded back
    # from the checkpoint and the episode under way replayed (training_run.py).
    start, o, ep_ret = run.reset_or_resume(agent=agent, rollout=rollout)   # plumbing
    with run:                                      # plumbing: a Ctrl-C waits for end_step
        for t in range(start, cfg.total_steps):
            a, logp = agent.act(o)
            # The Gaussian sample is unbounded: the env gets it clipped to [−1, 1]
            # (to_env_action), the rollout the sample itself, whose log-probability the
            # ratio of eq. (7) needs.
            o2, r, terminated, truncated, _ = env.step(to_env_action(a, env.action_space))
            # o2 is the real last observation even when the episode ended: GAE bootstraps
            # from it at a truncation (see gae).
            rollout.store(o, a, r, o2, terminated, terminated or truncated, logp)
            o, ep_ret = o2, ep_ret + r
            if terminated or truncated:
                run.episode_done(ep_ret)                            # plumbing: for the log
                o, ep_ret = env.reset()[0], 0.0
            if rollout.full():
                stats = agent.update(rollout, rng)
                run.record(stats)                                  # plumbing: for the log
            if run.validation_due(t + 1):              # every eval_every steps, and the last
                run.validate(t + 1, agent.policy, LOGGED)  # a point of Fig. 5a; a checkpoint
            run.end_step(t + 1)                        # plumbing: progress line, Ctrl-C
    return run.finish()                                                    # plumbing
