"""Soft Actor-Critic (SAC), the 2018 version the paper cites ([18]: Haarnoja, Zhou, Abbeel
and Levine, ICML 2018), paper section 3.3, eq. (6).

Which SAC this is. The first SAC learns three function approximators: a stochastic actor
π(a|s) (a tanh-squashed Gaussian), a soft Q-function Q(s, a), and a state-value function
V(s) with a slowly moving target copy V'. The entropy weight α is a fixed
hyperparameter (here 1/α = 150, paper 4.2): there is no automatic tuning of α. The later
SAC (Haarnoja et al., "Soft Actor-Critic Algorithms and Applications", 2018) dropped V:
since V(s) = E_a~π[Q(s, a) − α log π(a|s)], a Q target network gives the same backup with
one network fewer, and it added the automatic tuning of α. [18] also offers two Q
networks with the minimum taken against overestimation; here that is an option
(`two_q`), off by default, because the paper speaks of one "soft Q-function network".

Which SAC the authors ran. The paper's code is "based on the baseline implementation of"
Lapan's book (Deep RL Hands-On, 2nd ed., repo PacktPublishing/Deep-Reinforcement-Learning-
Hands-On-Second-Edition, Chapter19/06_train_sac.py at commit c45a0c3, lib/common.py at
6b5a5ec, lib/model.py at 5e2ef1a). That "SAC" is DDPG with a soft V target: it explores
with OU noise on the tanh mean, trains its actor on −Q1(s, μ(s)), keeps log σ at 0 without
ever training it, and uses α only in V's target, built from twin Q networks on an
unsquashed Gaussian sample. Four fields give each of those changes alone (`explore`,
`actor_loss`, `fixed_std`, `v_target`); AUTHORS sets them all, with `two_q` and the book's
learning rates (train.py --preset authors). docs/algorithms/sac.md compares the two.

Eq. (6), the maximum-entropy objective, J(π) = Σ_t E_(s_t, a_t)~ρ_π [r(s_t, a_t) + α H(π(·|s_t))],
is what the three losses below implement together ([18], eqs. 5, 7, 10 there):
    V regresses to the soft value of the current policy:   E_a~π[Q(s, a) − α log π(a|s)]
    Q regresses to the soft Bellman backup:                r + γ (1 − d) V'(s')
    π minimises E_s[α log π(ã|s) − Q(s, ã)], ã = tanh(μ + σ ξ) (reparameterised),
        which is eq. (6)'s objective, one state at a time: reward through Q, entropy as −log π.

Pseudocode (sections as in ddpg.py and ppo.py):
    for every env step:
        a ~ π(·|s)                                                  # 5. act
        store (s, a, r, s', terminated)                             # 6. train
        if the buffer holds update_after transitions:
            sample a batch B; ã ~ π(·|s), one reparameterised sample
            V: minimise ½ (V(s) − [Q(s, ã) − α log π(ã|s)])²          # 3. loss_v
            Q: minimise ½ (Q(s, a) − [r + γ (1 − d) V'(s')])²          # 3. loss_q
            π: minimise α log π(ã|s) − Q(s, ã)                        # 3. loss_pi
            V' ← (1 − τ) V' + τ V                                     # 4. update
        every eval_every steps: validate with a = tanh(μ(s)), log, checkpoint

The authors' code (AUTHORS) changes it in four places, one field each, written beside the
paper's line in train(), SquashedGaussianPolicy and update():
        a = clip(tanh(μ(s)) + ε, −1, 1), ε from the OU process       # explore="ou"
        V: the target min(Q1, Q2)(s, ã) − α log N(ã; tanh μ(s), 1),
           ã ~ N(tanh μ(s), 1), unsquashed                          # v_target="gaussian"
        π: minimise −Q1(s, tanh μ(s)), with σ = 1 fixed               # actor_loss, fixed_std
"""
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn

from algos.config import NON_NEGATIVE, POSITIVE, RATE, UNIT_INTERVAL, check_config, param
from algos.core import (OPTIMIZERS, OUNoise, ReplayBuffer, finite, grad_norm, make_optimizer, mlp,
                        pack, seed_everything, soft_update, to_env_action, unpack)
from algos.training_run import TrainingRun

ALGO = "sac"
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0     # keeps σ in a sane range (standard in SAC codes)
# The book's SAC explores with its DDPG agent's OU noise (Chapter19/lib/model.py, AgentDDPG).
OU_THETA, OU_SIGMA = 0.15, 0.2


# --- 1. Config -------------------------------------------------------------------------------
@dataclass
class SACConfig:
    # The paper's section 4.2 and 4.3.
    total_steps: int = param(20_000, "env steps of training (paper 4.3: 20K)", POSITIVE)
    hidden: tuple = param((500, 400), "hidden units of policy, Q and V (paper 4.2)")
    lr_pi: float = param(1e-4, "policy learning rate (paper 4.2: as DDPG's actor)", RATE)
    lr_q: float = param(1e-3, "soft Q learning rate (paper 4.2)", RATE)
    lr_v: float = param(1e-3, "state-value V learning rate (paper 4.2: as DDPG's critic)", RATE)
    inv_alpha: float = param(150.0, "1/α, the inverse entropy weight (paper 4.2: 150)", POSITIVE)
    batch_size: int = param(128, "minibatch size (paper 4.2)", POSITIVE)
    buffer_size: int = param(10_000, "replay buffer size (paper 4.2: 10K)", POSITIVE)
    eval_every: int = param(500, "env steps between validations (paper 4.3)", POSITIVE)
    optimizer: str = param("adam", "adam, sgd or adabound", OPTIMIZERS)
    # --- Beyond the paper: the authors' earlier code, standard values, and options -------
    seed: int = param(0, "seed of Python, numpy, torch and the env")
    gamma: float = param(0.99, "discount γ (authors' earlier code)", UNIT_INTERVAL)
    tau: float = param(1e-3, "soft update of the V target, τ (as DDPG, authors' earlier code)",
                       RATE)
    update_after: int = param(300, "env steps before the first update (as DDPG)")
    two_q: bool = param(False, "two soft Q networks, minimum in the V and π losses ([18])")
    eval_episodes: int = param(10, "deterministic episodes per validation (the authors ran 2 "
                                   "from one fixed start; docs/errata.md)", POSITIVE)
    device: str = param("cpu", "torch device for the networks: cpu or cuda")
    explore: str = param("sample", "acting in training: sample (a ~ π(·|s)) or ou (tanh μ(s) "
                                   "plus OU noise, clipped: the authors' code)",
                         ("sample", "ou"), option=True)
    actor_loss: str = param("soft", "soft (α log π(ã|s) − Q(s, ã), [18] eq. 10) or "
                                    "deterministic (−Q1(s, tanh μ(s)): the authors' code)",
                            ("soft", "deterministic"), option=True)
    fixed_std: bool = param(False, "log σ a state-independent parameter fixed at 0, never "
                                   "trained (σ = 1: the authors' code)", option=True)
    v_target: str = param("squashed", "V's target: squashed (Q(s, ã) − α log π(ã|s), [18] "
                                      "eq. 5) or gaussian (min Q(s, ã) − α log N(ã; tanh μ, σ), "
                                      "ã unsquashed: the authors' code)",
                          ("squashed", "gaussian"), option=True)
    policy_reg: float = param(0.0, "penalty on the pre-tanh μ and log σ (0: off; Haarnoja's v1 "
                                   "code: 1e-3)", NON_NEGATIVE, option=True)
    final_lr: float = param(0.1, "AdaBound's final learning rate, where its bounds close in",
                            POSITIVE, option=True)

    def __post_init__(self):
        check_config(self)
        if self.batch_size > self.buffer_size:
            raise ValueError(f"SACConfig.batch_size ({self.batch_size}) must not exceed "
                             f"buffer_size ({self.buffer_size})")

    @property
    def alpha(self):
        return 1.0 / self.inv_alpha


# What the authors' code sets differently (train.py --preset authors), each field alone
# settable with --set. The book's learning rates: LR_ACTS = LR_VALS = 1e-4 (06_train_sac.py).
AUTHORS = {"explore": "ou", "actor_loss": "deterministic", "fixed_std": True,
           "v_target": "gaussian", "two_q": True, "lr_pi": 1e-4, "lr_q": 1e-4, "lr_v": 1e-4}


# --- 2. Networks -----------------------------------------------------------------------------
class SquashedGaussianPolicy(nn.Module):
    """π(a|s): a = tanh(u), u ~ N(μ(s), σ(s)²). Returns a ∈ (−1, 1)^act_dim and log π(a|s).

    fixed_std: log σ is a vector of zeros that no loss trains (σ = 1 in every state), as in
    the authors' code, whose actor has a `logstd` parameter that nothing differentiates.
    """

    def __init__(self, obs_dim, act_dim, hidden, fixed_std=False):
        super().__init__()
        self.body = mlp([obs_dim, *hidden], nn.ReLU, nn.ReLU)
        self.mu = nn.Linear(hidden[-1], act_dim)
        self.fixed_std = fixed_std
        if fixed_std:           # the authors' code: a parameter that no loss trains, σ = 1
            self.log_std = nn.Parameter(torch.zeros(act_dim), requires_grad=False)
        else:                   # [18]: log σ(s), a head beside μ(s)
            self.log_std = nn.Linear(hidden[-1], act_dim)

    def forward(self, o, deterministic=False):
        a, logp, _, _ = self.sample(o, deterministic)
        return a, logp

    def sample(self, o, deterministic=False):
        """(a, log π(a|s), μ(s), log σ(s)): forward() with the Gaussian's parameters."""
        h = self.body(o)
        mu = finite(self.mu(h), "the policy's μ(s)")
        if self.fixed_std:
            log_std = self.log_std.expand_as(mu)
        else:
            log_std = self.log_std(h).clamp(LOG_STD_MIN, LOG_STD_MAX)
        std = log_std.exp()
        u = mu if deterministic else mu + std * torch.randn_like(mu)   # reparameterised
        return torch.tanh(u), squashed_log_prob(u, mu, std), mu, log_std


# Change of variables for a = tanh(u):  log π(a|s) = log N(u; μ, σ) − Σ_i log(1 − tanh²(u_i))
# Trap: without the correction, log π is that of u, not of the action actually taken.
# log(1 − tanh²(u)) = 2 (log 2 − u − softplus(−2u)), a form that does not overflow.
def squashed_log_prob(u, mu, std):
    log_normal = torch.distributions.Normal(mu, std).log_prob(u).sum(-1)
    log_det = (2 * (np.log(2) - u - nn.functional.softplus(-2 * u))).sum(-1)
    return log_normal - log_det


class QFunction(nn.Module):
    """Soft Q(s, a)."""

    def __init__(self, obs_dim, act_dim, hidden):
        super().__init__()
        self.q = mlp([obs_dim + act_dim, *hidden, 1])

    def forward(self, o, a):
        return self.q(torch.cat([o, a], dim=-1)).squeeze(-1)


class VFunction(nn.Module):
    """State value V(s)."""

    def __init__(self, obs_dim, hidden):
        super().__init__()
        self.v = mlp([obs_dim, *hidden, 1])

    def forward(self, o):
        return self.v(o).squeeze(-1)


# --- 3. Losses ---------------------------------------------------------------------------------
def min_q(qs, o, a):
    """Q(s, a), or the minimum over the Q networks when there are two."""
    values = [q(o, a) for q in qs]
    return values[0] if len(values) == 1 else torch.min(values[0], values[1])


# [18] eq. 5: J_V = E_s[½ (V(s) − E_a~π[Q(s, a) − α log π(a|s)])²]
# a_new, logp_new: a sample and its log-density, from π (squashed) or gaussian_sample.
def loss_v(v, qs, batch, a_new, logp_new, alpha):
    with torch.no_grad():                      # the target is data for V
        target = min_q(qs, batch["o"], a_new) - alpha * logp_new
    values = v(batch["o"])
    return 0.5 * ((values - target) ** 2).mean(), values


# The authors' code (v_target="gaussian"; lib/common.py, unpack_batch_sac): V's target
# takes ã ~ N(tanh μ(s), σ²) and its log-density log N(ã; tanh μ(s), σ), no squashing and
# no tanh correction; ã may leave [−1, 1], where Q was never trained. With σ fixed at 1,
# −α log N(ã) averages α · Σ_i ½ log(2πe) = α · 1.419 per dimension: a nearly constant
# bonus on every V target, not a control of exploration.
@torch.no_grad()
def gaussian_sample(mu, log_std):
    mean, std = torch.tanh(mu), log_std.exp()
    a = mean + std * torch.randn_like(mean)
    return a, torch.distributions.Normal(mean, std).log_prob(a).sum(-1)


# [18] eq. 7-8: J_Q = E[½ (Q(s, a) − Q̂)²],  Q̂ = r + γ (1 − d) V'(s')
def loss_q(qs, v_targ, batch, gamma):
    with torch.no_grad():                      # trap: detach the target
        backup = batch["r"] + gamma * (1 - batch["d"]) * v_targ(batch["o2"])
    values = [q(batch["o"], batch["a"]) for q in qs]
    return sum(0.5 * ((q - backup) ** 2).mean() for q in values), values[0]


# [18] eq. 10 with eq. 11's reparameterisation:  J_π = E_s,ξ[α log π(ã|s) − Q(s, ã)]
def loss_pi(qs, batch, a_new, logp_new, alpha):
    return (alpha * logp_new - min_q(qs, batch["o"], a_new)).mean()


# The authors' code (actor_loss="deterministic"; 06_train_sac.py, "Actor"): DDPG's eq. (5),
#   J_π = −E_s[Q1(s, tanh μ(s))],
# the first Q network only, no entropy term: σ gets no gradient, whatever fixed_std says.
def loss_pi_deterministic(q1, batch, mu):
    return -q1(batch["o"], torch.tanh(mu)).mean()


# Haarnoja's SAC v1 code, not in [18]'s text: a small penalty on the policy's pre-tanh
# Gaussian, L_reg = reg · ½ (mean (log σ)² + mean μ²), which keeps μ out of the tanh's flat
# ends (option policy_reg; the paper's setting is 0).
def policy_regularization(mu, log_std, reg):
    return reg * 0.5 * ((log_std ** 2).mean() + (mu ** 2).mean())


# --- 4. Update -----------------------------------------------------------------------------------
class SAC:
    """Networks and optimizers of SAC with a V network, and one training step on a batch."""

    def __init__(self, obs_dim, act_dim, cfg: SACConfig):
        self.cfg = cfg
        d = cfg.device
        self.pi = SquashedGaussianPolicy(obs_dim, act_dim, cfg.hidden, cfg.fixed_std).to(d)
        self.qs = nn.ModuleList([QFunction(obs_dim, act_dim, cfg.hidden).to(d)
                                 for _ in range(2 if cfg.two_q else 1)])
        self.v = VFunction(obs_dim, cfg.hidden).to(d)
        self.v_targ = VFunction(obs_dim, cfg.hidden).to(d)
        self.v_targ.load_state_dict(self.v.state_dict())
        for p in self.v_targ.parameters():
            p.requires_grad_(False)            # V' moves only by soft_update
        self.pi_opt = make_optimizer(cfg.optimizer, self.pi.parameters(), cfg.lr_pi,
                                     final_lr=cfg.final_lr)
        self.q_opt = make_optimizer(cfg.optimizer, self.qs.parameters(), cfg.lr_q,
                                    final_lr=cfg.final_lr)
        self.v_opt = make_optimizer(cfg.optimizer, self.v.parameters(), cfg.lr_v,
                                    final_lr=cfg.final_lr)

    PARTS = ("pi", "qs", "v", "v_targ", "pi_opt", "q_opt", "v_opt")  # in a checkpoint
    POLICY_PARTS = ("pi",)                 # all that policy() needs (evaluate --export-policy)

    def update(self, batch):
        cfg = self.cfg
        # One reparameterised sample ã ~ π(·|s) serves all three losses: detached for the
        # V target, with its graph for the policy loss.
        a_new, logp_new, mu, log_std = self.pi.sample(batch["o"])
        if cfg.v_target == "squashed":         # [18] eq. 5: the policy's own sample, as data
            a_v, logp_v = a_new.detach(), logp_new.detach()
        else:                                  # the authors' code: unsquashed, gaussian_sample
            a_v, logp_v = gaussian_sample(mu.detach(), log_std.detach())

        # Critics first. Trap on torch 2.x: building the policy loss through Q, then
        # stepping Q's optimizer, then calling backward on the policy loss fails ("modified
        # by an inplace operation"). So V and Q are stepped first, and the policy loss is
        # built afterwards, through the updated Q, whose parameters are frozen for it.
        self.v_opt.zero_grad()
        l_v, v = loss_v(self.v, self.qs, batch, a_v, logp_v, cfg.alpha)
        l_v.backward()
        grad_v = grad_norm(self.v)
        self.v_opt.step()
        self.q_opt.zero_grad()
        l_q, q = loss_q(self.qs, self.v_targ, batch, cfg.gamma)
        l_q.backward()
        grad_q = grad_norm(self.qs)
        self.q_opt.step()

        for p in self.qs.parameters():
            p.requires_grad_(False)
        self.pi_opt.zero_grad()
        if cfg.actor_loss == "soft":           # [18] eq. 10
            l_pi = loss_pi(self.qs, batch, a_new, logp_new, cfg.alpha)
        else:                                  # the authors' code: DDPG's eq. (5), on Q1
            l_pi = loss_pi_deterministic(self.qs[0], batch, mu)
        if cfg.policy_reg > 0:                 # Haarnoja's v1 code; the paper's is 0
            l_pi = l_pi + policy_regularization(mu, log_std, cfg.policy_reg)
        l_pi.backward()
        grad_pi = grad_norm(self.pi)
        self.pi_opt.step()
        for p in self.qs.parameters():
            p.requires_grad_(True)

        soft_update(self.v_targ, self.v, cfg.tau)
        # Diagnostics. entropy (−log π) falling far below zero: a narrow σ, or a mean μ
        # pushed deep into the tanh's flat ends (mu_abs large); log_std tells which. It is
        # the entropy that V's target weighs with α (for v_target="gaussian", that of the
        # unsquashed Gaussian: 11.35 nats at σ = 1 in 8 dimensions).
        return {"loss_q": l_q.item(), "loss_v": l_v.item(), "loss_pi": l_pi.item(),
                "entropy": -logp_v.mean().item(), "mu_abs": mu.abs().mean().item(),
                "log_std": log_std.mean().item(), "q_mean": q.mean().item(),
                "q_max": q.max().item(), "v_mean": v.mean().item(), "grad_q": grad_q,
                "grad_v": grad_v, "grad_pi": grad_pi}

    # --- 5. Act ----------------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, o, deterministic=False):
        """a ~ π(·|s), or tanh(μ(s)) when deterministic (validation)."""
        a, _ = self.pi(torch.as_tensor(o, dtype=torch.float32, device=self.cfg.device),
                       deterministic)
        return a.cpu().numpy()

    def policy(self, o):
        """The deterministic policy, for validation and evaluation: tanh(μ(s))."""
        return self.act(o, deterministic=True)

    def state_dict(self):
        return pack(self, self.PARTS)

    def load_state_dict(self, state):
        unpack(self, self.PARTS, state)


# --- 6. Train --------------------------------------------------------------------------------------
# Per validation row, over the updates since the last: each statistic's mean, and its
# min or max where the mean hides the story.
LOGGED = {"loss_q": "mean", "loss_v": "mean", "loss_pi": "mean", "entropy": "mean",
          "entropy_min": ("entropy", "min"), "mu_abs": "mean", "log_std": "mean",
          "q_mean": "mean", "q_max": "max", "v_mean": "mean", "grad_q": "mean", "grad_v": "mean",
          "grad_pi": "mean"}


def train(env_fn, cfg: SACConfig, run_dir=None, resume=False, progress=None):
    """Train SAC on env_fn() for cfg.total_steps env steps; returns the log rows.

    run_dir, resume, progress: as training_run.TrainingRun, which does the plumbing (the log,
    checkpoints, Ctrl-C) and runs the validations. Ctrl-C saves a checkpoint, then raises KeyboardInterrupt.
    """
    seed_everything(cfg.seed)             # Python's, numpy's and torch's generators, first
    run = TrainingRun(ALGO, env_fn, cfg, run_dir, resume, progress)      # plumbing
    env, rng = run.env, run.rng           # plumbing: the training env, the algorithm's generator
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = SAC(obs_dim, act_dim, cfg)
    buf = ReplayBuffer(obs_dim, act_dim, cfg.buffer_size, cfg.device)
    # explore="ou": as DDPG, the OU state starts afresh at every episode.
    noise = OUNoise(act_dim, 0.0, OU_THETA, OU_SIGMA, 1.0, rng) if cfg.explore == "ou" else None
    # The first reset, env.reset(seed=cfg.seed); or, on a resume, every part loaded back
    # from the checkpoint and the episode under way replayed (training_run.py).
    start, o, ep_ret = run.reset_or_resume(agent=agent, buffer=buf, noise=noise)   # plumbing
    with run:                                      # plumbing: a Ctrl-C waits for end_step
        for t in range(start, cfg.total_steps):
            if cfg.explore == "sample":            # [18]: a ~ π(·|s)
                a = agent.act(o)
            else:                                  # the authors' code: OU noise on tanh μ(s)
                a = np.clip(agent.policy(o) + noise(), -1.0, 1.0)
            o2, r, terminated, truncated, _ = env.step(to_env_action(a, env.action_space))
            # Trap: store `terminated`, not `terminated or truncated`. At a time limit the
            # episode was cut short, not ended: V'(s') still counts in the backup.
            buf.store(o, a, r, o2, terminated)
            o, ep_ret = o2, ep_ret + r
            if terminated or truncated:
                run.episode_done(ep_ret)                            # plumbing: for the log
                o, ep_ret = env.reset()[0], 0.0
                if cfg.explore == "ou":
                    noise.reset()
            if buf.n >= cfg.update_after:
                stats = agent.update(buf.sample(cfg.batch_size, rng))
                run.record(stats)                                  # plumbing: for the log
            if run.validation_due(t + 1):              # every eval_every steps, and the last
                run.validate(t + 1, agent.policy, LOGGED)  # a point of Fig. 5a; a checkpoint
            run.end_step(t + 1)                        # plumbing: progress line, Ctrl-C
    return run.finish()                                                    # plumbing
