"""Deep Deterministic Policy Gradient (DDPG), paper section 3.2, eq. (5).

Off-policy, deterministic actor μ(s), critic Q(s, a), a target copy of each, and
Ornstein-Uhlenbeck noise on the actor's output for exploration (Lillicrap et al. 2015;
the paper's [12], [14], [19]).

Pseudocode (each line is a section of this file):
    for every env step:
        a = clip(μ(s) + ε, −1, 1), ε from the OU process           # 5. act
        store (s, a, r, s', terminated)                            # 6. train
        if the buffer holds update_after transitions:
            sample a batch B
            critic: minimise (Q(s, a) − y)², y = r + γ (1 − d) Q'(s', μ'(s'))   # 3. loss_q
            actor: ascend eq. (5), i.e. minimise −Q(s, μ(s))       # 3. loss_pi
            targets: θ' ← (1 − τ) θ' + τ θ                          # 4. update
        every eval_every steps: validate, log, checkpoint          # 6. train

The authors' own DDPG (repo mastns/Laelaps2_DDPG, training_system/scripts/ddpg_model.py at
commit 20d13bc, ddpg_laelaps_RL_ellipse_gaits.py at 0637926, config/ddpg_ellipse.yaml at
faf76f7) differs in three places, each a field here, all set by AUTHORS (train.py --preset
authors): the critic's learning rate is the actor's, 1e-4 (`lr_q`); the critic joins the
action after its first layer (`action_layer`); the buffer stores μ(s) + ε unclipped, and
the env clamps what it is sent (`store_unclipped`).

Sections, the same in ddpg.py, sac.py and ppo.py:
    1. config  2. networks  3. losses  4. update  5. act  6. train
"""
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn

from algos.config import NON_NEGATIVE, POSITIVE, RATE, UNIT_INTERVAL, check_config, param
from algos.core import (OPTIMIZERS, OUNoise, ReplayBuffer, finite, grad_norm, make_optimizer, mlp,
                        pack, seed_everything, soft_update, to_env_action, unpack)
from algos.training_run import TrainingRun

ALGO = "ddpg"


# --- 1. Config -------------------------------------------------------------------------------
@dataclass
class DDPGConfig:
    # The paper's section 4.2 and 4.3.
    total_steps: int = param(20_000, "env steps of training (paper 4.3: 20K)", POSITIVE)
    hidden: tuple = param((500, 400), "hidden units of actor and critic (paper 4.2)")
    lr_pi: float = param(1e-4, "actor learning rate (paper 4.2)", RATE)
    lr_q: float = param(1e-3, "critic learning rate (paper 4.2)", RATE)
    batch_size: int = param(128, "minibatch size N of eq. (5) (paper 4.2)", POSITIVE)
    buffer_size: int = param(10_000, "replay buffer size (paper 4.2: 10K)", POSITIVE)
    eval_every: int = param(500, "env steps between validations (paper 4.3)", POSITIVE)
    optimizer: str = param("adam", "adam, sgd or adabound (paper Fig. 4b)", OPTIMIZERS)
    # --- Beyond the paper: the authors' earlier code, standard values, and options -------
    seed: int = param(0, "seed of Python, numpy, torch and the env")
    gamma: float = param(0.99, "discount γ (authors' earlier code)", UNIT_INTERVAL)
    tau: float = param(1e-3, "soft target update τ (authors' earlier code)", RATE)
    update_after: int = param(300, "env steps before the first update (authors' earlier code)")
    ou_mu: float = param(0.0, "OU noise mean μ (authors' earlier code)")
    ou_theta: float = param(0.15, "OU noise mean reversion θ (authors' earlier code)", POSITIVE)
    ou_sigma: float = param(0.2, "OU noise scale σ (authors' earlier code)", NON_NEGATIVE)
    ou_dt: float = param(1.0, "OU time step dt, in env steps (standard: 1)", POSITIVE)
    eval_episodes: int = param(10, "deterministic episodes per validation (the authors ran 2 "
                                   "from one fixed start; docs/errata.md)", POSITIVE)
    device: str = param("cpu", "torch device for the networks: cpu or cuda")
    weight_decay: float = param(0.0, "L2 weight decay of the critic (0: off; Lillicrap et al.: "
                                     "1e-2)", NON_NEGATIVE, option=True)
    action_layer: str = param("input", "where the critic takes the action: input (with the "
                                       "state) or hidden (joined to the first hidden layer's "
                                       "output: the authors' code)", ("input", "hidden"),
                              option=True)
    store_unclipped: bool = param(False, "store μ(s) + ε unclipped in the buffer (the env "
                                         "clamps: the authors' code)", option=True)
    init_final: float = param(0.0, "final layers of actor and critic drawn from ±init_final "
                                   "(0: PyTorch's init; Lillicrap et al.: 3e-3)", NON_NEGATIVE,
                              option=True)
    final_lr: float = param(0.1, "AdaBound's final learning rate, where its bounds close in",
                            POSITIVE, option=True)

    def __post_init__(self):
        check_config(self)
        if self.batch_size > self.buffer_size:
            raise ValueError(f"DDPGConfig.batch_size ({self.batch_size}) must not exceed "
                             f"buffer_size ({self.buffer_size})")


# What the authors' code sets differently (train.py --preset authors). ddpg_ellipse.yaml:
# "learning_rate: 0.0001" for both actor and critic.
AUTHORS = {"lr_q": 1e-4, "action_layer": "hidden", "store_unclipped": True}


# --- 2. Networks -----------------------------------------------------------------------------
class DeterministicPolicy(nn.Module):
    """μ(s) ∈ [−1, 1]^act_dim: tanh on the last layer; to_env_action scales it to the env."""

    def __init__(self, obs_dim, act_dim, hidden, init_final=0.0):
        super().__init__()
        self.mu = mlp([obs_dim, *hidden, act_dim], nn.ReLU, nn.Tanh)
        init_last_layer(self.mu, init_final)

    def forward(self, o):
        return self.mu(o)


class QFunction(nn.Module):
    """Q(s, a): the state and the action concatenated at the input, or, with
    action_layer="hidden" (the authors' code, after Lillicrap et al.), the state through
    the first hidden layer alone and the action joined to its output:
        s → hidden[0] → concat(·, a) → hidden[1] → ... → Q
    """

    def __init__(self, obs_dim, act_dim, hidden, init_final=0.0, action_layer="input"):
        super().__init__()
        if action_layer == "input":
            self.obs_net, self.q = None, mlp([obs_dim + act_dim, *hidden, 1])
        else:
            self.obs_net = mlp([obs_dim, hidden[0]], nn.ReLU, nn.ReLU)
            self.q = mlp([hidden[0] + act_dim, *hidden[1:], 1])
        init_last_layer(self.q, init_final)

    def forward(self, o, a):
        x = o if self.obs_net is None else self.obs_net(o)
        return self.q(torch.cat([x, a], dim=-1)).squeeze(-1)


@torch.no_grad()
def init_last_layer(net, bound):
    """Lillicrap et al.'s init: the last Linear layer's weights and biases from U(±bound),
    so that the first outputs are near zero; bound 0 leaves PyTorch's init."""
    if bound > 0:
        last = [m for m in net if isinstance(m, nn.Linear)][-1]
        last.weight.uniform_(-bound, bound)
        last.bias.uniform_(-bound, bound)


# --- 3. Losses ---------------------------------------------------------------------------------
# Eq. (5): ∇_θμ J = 1/N Σ_i ∇_a Q(s, a | θ^Q)|_{s=s_i, a=μ(s_i)} ∇_θμ μ(s | θ^μ)|_{s_i}
#   ⇔ gradient descent on  L_μ = −1/N Σ_i Q(s_i, μ(s_i))  (autograd applies the chain rule)
def loss_pi(pi, q, batch):
    a = pi(batch["o"])
    return -q(batch["o"], a).mean(), a


# TD target: y = r + γ (1 − d) Q'(s', μ'(s')),   L_Q = 1/N Σ_i (Q(s_i, a_i) − y_i)²
# No ½ in front, as Lillicrap et al. write it (SAC's losses carry [18]'s ½): the factor
# only scales the gradient by 2, which Adam's normalisation all but cancels.
def loss_q(pi_targ, q, q_targ, batch, gamma):
    with torch.no_grad():                      # trap: the target must not be trained
        y = batch["r"] + gamma * (1 - batch["d"]) * q_targ(batch["o2"], pi_targ(batch["o2"]))
    q_sa = q(batch["o"], batch["a"])
    return ((q_sa - y) ** 2).mean(), q_sa


# --- 4. Update -----------------------------------------------------------------------------------
class DDPG:
    """Networks, targets and optimizers of DDPG, and one training step on a batch."""

    def __init__(self, obs_dim, act_dim, cfg: DDPGConfig):
        self.cfg = cfg
        self.pi = DeterministicPolicy(obs_dim, act_dim, cfg.hidden, cfg.init_final).to(cfg.device)
        self.q = QFunction(obs_dim, act_dim, cfg.hidden, cfg.init_final,
                           cfg.action_layer).to(cfg.device)
        self.pi_targ = DeterministicPolicy(obs_dim, act_dim, cfg.hidden).to(cfg.device)
        self.q_targ = QFunction(obs_dim, act_dim, cfg.hidden,
                                action_layer=cfg.action_layer).to(cfg.device)
        self.pi_targ.load_state_dict(self.pi.state_dict())
        self.q_targ.load_state_dict(self.q.state_dict())
        for p in [*self.pi_targ.parameters(), *self.q_targ.parameters()]:
            p.requires_grad_(False)            # targets move only by soft_update
        self.pi_opt = make_optimizer(cfg.optimizer, self.pi.parameters(), cfg.lr_pi,
                                     final_lr=cfg.final_lr)
        self.q_opt = make_optimizer(cfg.optimizer, self.q.parameters(), cfg.lr_q,
                                    weight_decay=cfg.weight_decay, final_lr=cfg.final_lr)

    PARTS = ("pi", "q", "pi_targ", "q_targ", "pi_opt", "q_opt")  # in a checkpoint
    # The parts' names in checkpoints and policy files written before they were renamed.
    RENAMED = {"actor": "pi", "critic": "q", "actor_targ": "pi_targ", "critic_targ": "q_targ"}
    POLICY_PARTS = ("pi",)                 # all that policy() needs (evaluate --export-policy)

    def update(self, batch):
        cfg = self.cfg
        self.q_opt.zero_grad()
        l_q, q = loss_q(self.pi_targ, self.q, self.q_targ, batch, cfg.gamma)
        l_q.backward()
        grad_q = grad_norm(self.q)
        self.q_opt.step()

        # The actor's loss goes through the critic: freeze the critic so that this step
        # computes no gradients for it.
        for p in self.q.parameters():
            p.requires_grad_(False)
        self.pi_opt.zero_grad()
        l_pi, a = loss_pi(self.pi, self.q, batch)
        l_pi.backward()
        grad_pi = grad_norm(self.pi)
        self.pi_opt.step()
        for p in self.q.parameters():
            p.requires_grad_(True)

        soft_update(self.pi_targ, self.pi, cfg.tau)
        soft_update(self.q_targ, self.q, cfg.tau)
        # Diagnostics. q_mean, q_max beside the returns seen: a critic that overestimates.
        # saturation: the share of μ(s) at the tanh's edge, where the actor learns no more.
        return {"loss_q": l_q.item(), "loss_pi": l_pi.item(), "q_mean": q.mean().item(),
                "q_max": q.max().item(), "saturation": (a.abs() > 0.99).float().mean().item(),
                "grad_q": grad_q, "grad_pi": grad_pi}

    # --- 5. Act ----------------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, o, noise=None):
        """μ(s), plus exploration noise when given, clipped to [−1, 1] (unless
        store_unclipped: the authors' code leaves the clamp to the env)."""
        o = torch.as_tensor(o, dtype=torch.float32, device=self.cfg.device)
        a = finite(self.pi(o), "the actor's μ(s)").cpu().numpy()
        if noise is None:
            return a
        return a + noise if self.cfg.store_unclipped else np.clip(a + noise, -1.0, 1.0)

    def policy(self, o):
        """The deterministic policy, for validation and evaluation: μ(s)."""
        return self.act(o)

    def state_dict(self):
        return pack(self, self.PARTS)

    def load_state_dict(self, state):
        unpack(self, self.PARTS, state)


# --- 6. Train --------------------------------------------------------------------------------------
# Per validation row, over the updates since the last: each statistic's mean, or its max.
LOGGED = {"loss_q": "mean", "loss_pi": "mean", "q_mean": "mean", "q_max": "max",
          "saturation": "mean", "grad_q": "mean", "grad_pi": "mean"}


def train(env_fn, cfg: DDPGConfig, run_dir=None, resume=False, progress=None):
    """Train DDPG on env_fn() for cfg.total_steps env steps; returns the log rows.

    run_dir, resume, progress: as training_run.TrainingRun, which does the plumbing (the log,
    checkpoints, Ctrl-C) and runs the validations. Ctrl-C saves a checkpoint, then raises KeyboardInterrupt.
    """
    seed_everything(cfg.seed)             # Python's, numpy's and torch's generators, first
    run = TrainingRun(ALGO, env_fn, cfg, run_dir, resume, progress)      # plumbing
    env, rng = run.env, run.rng           # plumbing: the training env, the algorithm's generator
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = DDPG(obs_dim, act_dim, cfg)
    buf = ReplayBuffer(obs_dim, act_dim, cfg.buffer_size, cfg.device)
    noise = OUNoise(act_dim, cfg.ou_mu, cfg.ou_theta, cfg.ou_sigma, cfg.ou_dt, rng)   # at rest
    # The first reset, env.reset(seed=cfg.seed); or, on a resume, every part loaded back
    # from the checkpoint and the episode under way replayed (training_run.py).
    start, o, ep_ret = run.reset_or_resume(agent=agent, buffer=buf, noise=noise)   # plumbing
    with run:                                      # plumbing: a Ctrl-C waits for end_step
        for t in range(start, cfg.total_steps):
            a = agent.act(o, noise())
            o2, r, terminated, truncated, _ = env.step(to_env_action(a, env.action_space))
            # Trap: store `terminated`, not `terminated or truncated`. At a time limit the
            # episode was cut short, not ended: the value of s' still counts in the target.
            buf.store(o, a, r, o2, terminated)
            o, ep_ret = o2, ep_ret + r
            if terminated or truncated:
                run.episode_done(ep_ret)                            # plumbing: for the log
                o, ep_ret = env.reset()[0], 0.0
                noise.reset()
            if buf.n >= cfg.update_after:
                stats = agent.update(buf.sample(cfg.batch_size, rng))
                run.record(stats)                                  # plumbing: for the log
            if run.validation_due(t + 1):              # every eval_every steps, and the last
                run.validate(t + 1, agent.policy, LOGGED)  # a point of Fig. 5a; a checkpoint
            run.end_step(t + 1)                        # plumbing: progress line, Ctrl-C
    return run.finish()                                                    # plumbing
