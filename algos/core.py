"""The pieces every algorithm is built from, the ones a student reads beside the paper:
seeding, networks, the soft target update, Ornstein-Uhlenbeck noise, the replay and rollout
buffers, the optimizers (AdaBound included) and validation episodes.

Nothing here knows about Laelaps: any gymnasium env with a Box action space works.
"""
import math
import random

import numpy as np
import torch
import torch.nn as nn


# --- Seeding ------------------------------------------------------------------------------
def seed_everything(seed: int):
    """Seed Python, numpy's global generator and torch. Envs are seeded via reset(seed=...)."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


# --- Networks -------------------------------------------------------------------------------
def mlp(sizes, activation=nn.ReLU, output_activation=nn.Identity):
    """A multilayer perceptron: Linear layers of the given sizes, activations between."""
    layers = []
    for i in range(len(sizes) - 1):
        act = activation if i < len(sizes) - 2 else output_activation
        layers += [nn.Linear(sizes[i], sizes[i + 1]), act()]
    return nn.Sequential(*layers)


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float):
    """Polyak averaging: θ_targ ← (1 − τ) θ_targ + τ θ, in place, outside the graph."""
    for p_targ, p in zip(target.parameters(), source.parameters()):
        p_targ.mul_(1.0 - tau).add_(p, alpha=tau)


def grad_norm(module: nn.Module):
    """The L2 norm of all of module's gradients, as one vector: a measurement, which
    changes nothing. Call between backward() and the optimizer's step()."""
    params = [p for p in module.parameters() if p.grad is not None]
    return float(torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(p.grad)
                                                       for p in params])))


def to_env_action(a, action_space):
    """Map a in [-1, 1] to the env's Box [low, high] (dimensions and bounds from the space).

    a is clipped to [-1, 1] first: PPO's Gaussian sample is unbounded (DDPG's and SAC's
    actions already lie inside, where the clip changes nothing).
    """
    low, high = action_space.low, action_space.high
    a = np.clip(a, -1.0, 1.0)
    return (low + (a + 1.0) * 0.5 * (high - low)).astype(action_space.dtype)


# --- Exploration noise (DDPG, and SAC as the authors' code ran it) ----------------------
class OUNoise:
    """Ornstein-Uhlenbeck process, temporally correlated exploration noise:

        x ← x + θ (μ − x) dt + σ √dt · N(0, 1)

    Its stationary standard deviation is σ / √(2θ − θ² dt) (0.38 for θ = 0.15, σ = 0.2,
    dt = 1). Trap: reset it at the start of every episode, or one episode's drift carries
    into the next.
    """

    def __init__(self, size, mu, theta, sigma, dt, rng: np.random.Generator):
        self.mu, self.theta, self.sigma, self.dt, self.rng = mu, theta, sigma, dt, rng
        self.x = np.full(size, mu, dtype=float)

    def reset(self):
        self.x[:] = self.mu

    def state_dict(self):                # the process's state x: in a checkpoint
        return {"x": torch.as_tensor(self.x)}

    def load_state_dict(self, state):
        self.x[:] = state["x"].numpy()

    def __call__(self):
        self.x += (self.theta * (self.mu - self.x) * self.dt
                   + self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(self.x.shape))
        return self.x.copy()


# --- An agent's parts in a checkpoint ----------------------------------------------------------
def renamed(state, names):
    """An agent's state with its parts' old names (names: old -> new) replaced, so that a
    checkpoint or policy file written before a part was renamed loads as it is."""
    return {names.get(key, key): value for key, value in state.items()}


def pack(agent, names):
    """The state dicts of the agent's parts `names` (networks, optimizers), as one dict:
    what a checkpoint (agent.PARTS) or a policy file (agent.POLICY_PARTS) holds."""
    return {name: getattr(agent, name).state_dict() for name in names}


def unpack(agent, names, state):
    """Load pack()'s dict back, every part of `names` (a missing one is a KeyError), under
    the parts' old names too (agent.RENAMED)."""
    state = renamed(state, getattr(agent, "RENAMED", {}))
    for name in names:
        getattr(agent, name).load_state_dict(state[name])


class Diverged(ArithmeticError):
    """The networks' outputs are no longer finite numbers: the training has diverged."""


def finite(x: torch.Tensor, what: str):
    """x itself, or Diverged if it holds a nan or an inf.

    Checked where a policy's output is made, so that a diverged run stops with one line
    instead of a distribution's ValueError (a nan mean) or a nan action sent to the env.
    """
    if not torch.isfinite(x).all():
        raise Diverged(f"{what} is not finite: the networks diverged (a smaller learning rate "
                       "may help)")
    return x


# --- Replay buffer (DDPG, SAC) ---------------------------------------------------------------
class ReplayBuffer:
    """A fixed-size FIFO of transitions (o, a, r, o2, d); d is `terminated`, never `truncated`."""

    def __init__(self, obs_dim, act_dim, size, device="cpu"):
        self.o = torch.zeros(size, obs_dim)
        self.a = torch.zeros(size, act_dim)
        self.r = torch.zeros(size)
        self.o2 = torch.zeros(size, obs_dim)
        self.d = torch.zeros(size)
        self.ptr, self.n, self.size, self.device = 0, 0, size, device

    def store(self, o, a, r, o2, d):
        i = self.ptr
        self.o[i] = torch.as_tensor(o, dtype=torch.float32)
        self.a[i] = torch.as_tensor(a, dtype=torch.float32)
        self.r[i], self.d[i] = float(r), float(d)
        self.o2[i] = torch.as_tensor(o2, dtype=torch.float32)
        self.ptr, self.n = (i + 1) % self.size, min(self.n + 1, self.size)

    def sample(self, batch_size, rng: np.random.Generator):
        idx = torch.as_tensor(rng.integers(0, self.n, size=batch_size))
        return {k: getattr(self, k)[idx].to(self.device) for k in ("o", "a", "r", "o2", "d")}

    def state_dict(self):
        return {"o": self.o, "a": self.a, "r": self.r, "o2": self.o2, "d": self.d,
                "ptr": self.ptr, "n": self.n}

    def load_state_dict(self, state):
        for k in ("o", "a", "r", "o2", "d"):
            getattr(self, k).copy_(state[k])
        self.ptr, self.n = int(state["ptr"]), int(state["n"])


# --- Rollout buffer (PPO) ------------------------------------------------------------------
class Rollout:
    """The last `size` transitions collected with the current policy (discarded after use)."""

    KEYS = ("o", "a", "r", "o2", "terminated", "ended", "logp")

    def __init__(self, obs_dim, act_dim, size, logp_dim=None):
        self.o, self.o2 = np.zeros((size, obs_dim)), np.zeros((size, obs_dim))
        self.a = np.zeros((size, act_dim))
        self.r, self.terminated, self.ended = (np.zeros(size) for _ in range(3))
        self.logp = np.zeros(size if logp_dim is None else (size, logp_dim))   # per dim: lapan
        self.n, self.size = 0, size

    def store(self, o, a, r, o2, terminated, ended, logp):
        for key, value in zip(self.KEYS, (o, a, r, o2, terminated, ended, logp)):
            getattr(self, key)[self.n] = value
        self.n += 1

    def full(self):
        return self.n == self.size

    def state_dict(self):
        return {**{k: torch.as_tensor(getattr(self, k)) for k in self.KEYS}, "n": self.n}

    def load_state_dict(self, state):
        for k in self.KEYS:
            getattr(self, k)[:] = state[k].numpy()
        self.n = int(state["n"])


# --- Optimizers -------------------------------------------------------------------------------
class AdaBound(torch.optim.Optimizer):
    """AdaBound (Luo, Xiong, Liu and Sun, ICLR 2019): Adam whose per-parameter step size is
    clipped to bounds that close in on `final_lr`, so it turns into SGD as training goes on.

        m_t = β1 m + (1 − β1) g,   v_t = β2 v + (1 − β2) g²
        η_t = clip(α_t / (√v_t + ε), η_l(t), η_u(t)),   α_t = lr · √(1 − β2^t) / (1 − β1^t)
        η_l(t) = final_lr · (1 − 1 / (γ t + 1)),   η_u(t) = final_lr · (1 + 1 / (γ t))
        θ ← θ − η_t ⊙ m_t
    """

    def __init__(self, params, lr=1e-3, final_lr=0.1, betas=(0.9, 0.999), gamma=1e-3, eps=1e-8,
                 weight_decay=0.0):
        super().__init__(params, dict(lr=lr, final_lr=final_lr, betas=betas, gamma=gamma, eps=eps,
                                      weight_decay=weight_decay))

    @torch.no_grad()
    def step(self, closure=None):
        for group in self.param_groups:
            beta1, beta2 = group["betas"]
            for p in group["params"]:
                if p.grad is None:
                    continue
                state = self.state[p]
                if not state:
                    state["t"] = 0
                    state["m"], state["v"] = torch.zeros_like(p), torch.zeros_like(p)
                state["t"] += 1
                t, m, v = state["t"], state["m"], state["v"]
                g = p.grad if group["weight_decay"] == 0 else p.grad + group["weight_decay"] * p
                m.mul_(beta1).add_(g, alpha=1 - beta1)
                v.mul_(beta2).addcmul_(g, g, value=1 - beta2)
                alpha_t = group["lr"] * math.sqrt(1 - beta2 ** t) / (1 - beta1 ** t)
                lower = group["final_lr"] * (1 - 1 / (group["gamma"] * t + 1))
                upper = group["final_lr"] * (1 + 1 / (group["gamma"] * t))
                eta = (alpha_t / (v.sqrt() + group["eps"])).clamp_(lower, upper)
                p.sub_(eta * m)


OPTIMIZERS = ("adam", "sgd", "adabound")


def make_optimizer(name, params, lr, weight_decay=0.0, final_lr=0.1):
    """adam (default of all three), sgd (plain), or adabound (paper Fig. 4b), with an L2
    weight decay (added to the gradient, as Lillicrap et al.'s critic has it) and
    AdaBound's final_lr, the rate its bounds close in on."""
    if name == "adam":
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    if name == "sgd":
        return torch.optim.SGD(params, lr=lr, weight_decay=weight_decay)
    if name == "adabound":
        return AdaBound(params, lr=lr, final_lr=final_lr, weight_decay=weight_decay)
    raise ValueError(f"optimizer must be one of {list(OPTIMIZERS)}, got {name!r}")


# --- Validation ---------------------------------------------------------------------------------
def episode(env, act, seed, each_step=None):
    """One episode of `act` (obs -> env action) from env.reset(seed=seed), called as
    each_step(info) after every step. Returns (return, length, the last info, truncated)."""
    o, info = env.reset(seed=seed)
    ret, length, done, truncated = 0.0, 0, False, False
    while not done:
        o, r, terminated, truncated, info = env.step(act(o))
        ret, length, done = ret + r, length + 1, terminated or truncated
        if each_step is not None:
            each_step(info)
    return ret, length, info, truncated


def validate(env, act, episodes, seed):
    """Mean return and length of `episodes` deterministic episodes; episode k uses seed + k.

    The same seeds at every validation, so that two validations differ by the policy only.
    """
    results = [episode(env, act, seed + k)[:2] for k in range(episodes)]
    return float(np.mean([r for r, _ in results])), float(np.mean([n for _, n in results]))
