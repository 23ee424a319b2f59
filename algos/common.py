"""What the three algorithms truly share: networks, replay buffer, seeding, optimizers,
validation, logging and checkpoints. Everything an algorithm *is* lives in its own file.

Nothing here knows about Laelaps: any gymnasium env with a Box action space works.
"""
import csv
import math
import os
import random
import signal
import tempfile
from dataclasses import field, fields
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn


# --- Config checks ----------------------------------------------------------------------
def check_config(cfg, positive=(), unit_interval=(), choices=None):
    """Raise ValueError naming the first field of `cfg` that is out of range."""
    for name in positive:
        value = getattr(cfg, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{type(cfg).__name__}.{name} must be positive, got {value!r}")
    for name in unit_interval:
        value = getattr(cfg, name)
        if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
            raise ValueError(f"{type(cfg).__name__}.{name} must lie in [0, 1], got {value!r}")
    for name, allowed in (choices or {}).items():
        value = getattr(cfg, name)
        if value not in allowed:
            raise ValueError(f"{type(cfg).__name__}.{name} must be one of {list(allowed)}, "
                             f"got {value!r}")
    if cfg.device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"{type(cfg).__name__}.device is {cfg.device!r} but CUDA is not available")


def param(default, doc):
    """A config field with its one-line documentation: symbol, meaning, source."""
    return field(default=default, metadata={"doc": doc})


def config_fields(cfg_class):
    """(name, default, doc) of every field of a config dataclass, for --help."""
    return [(f.name, f.default, f.metadata.get("doc", "")) for f in fields(cfg_class)]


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


def to_env_action(a, action_space):
    """Map a in [-1, 1] to the env's Box [low, high] (dimensions and bounds from the space)."""
    low, high = action_space.low, action_space.high
    return (low + (np.asarray(a) + 1.0) * 0.5 * (high - low)).astype(action_space.dtype)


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


# --- Optimizers -------------------------------------------------------------------------------
class AdaBound(torch.optim.Optimizer):
    """AdaBound (Luo, Xiong, Liu and Sun, ICLR 2019): Adam whose per-parameter step size is
    clipped to bounds that close in on `final_lr`, so it turns into SGD as training goes on.

        m_t = β1 m + (1 − β1) g,   v_t = β2 v + (1 − β2) g²
        η_t = clip(α_t / (√v_t + ε), η_l(t), η_u(t)),   α_t = lr · √(1 − β2^t) / (1 − β1^t)
        η_l(t) = final_lr · (1 − 1 / (γ t + 1)),   η_u(t) = final_lr · (1 + 1 / (γ t))
        θ ← θ − η_t ⊙ m_t
    """

    def __init__(self, params, lr=1e-3, final_lr=0.1, betas=(0.9, 0.999), gamma=1e-3, eps=1e-8):
        super().__init__(params, dict(lr=lr, final_lr=final_lr, betas=betas, gamma=gamma, eps=eps))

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
                m.mul_(beta1).add_(p.grad, alpha=1 - beta1)
                v.mul_(beta2).addcmul_(p.grad, p.grad, value=1 - beta2)
                alpha_t = group["lr"] * math.sqrt(1 - beta2 ** t) / (1 - beta1 ** t)
                lower = group["final_lr"] * (1 - 1 / (group["gamma"] * t + 1))
                upper = group["final_lr"] * (1 + 1 / (group["gamma"] * t))
                eta = (alpha_t / (v.sqrt() + group["eps"])).clamp_(lower, upper)
                p.sub_(eta * m)


OPTIMIZERS = ("adam", "sgd", "adabound")


def make_optimizer(name, params, lr):
    """adam (default of all three), sgd (plain), or adabound (paper Fig. 4b)."""
    if name == "adam":
        return torch.optim.Adam(params, lr=lr)
    if name == "sgd":
        return torch.optim.SGD(params, lr=lr)
    if name == "adabound":
        return AdaBound(params, lr=lr)
    raise ValueError(f"optimizer must be one of {list(OPTIMIZERS)}, got {name!r}")


# --- Validation ---------------------------------------------------------------------------------
def validate(env, act, episodes, seed):
    """Mean return and length of `episodes` deterministic episodes; episode k uses seed + k.

    The same seeds at every validation, so that two validations differ by the policy only.
    """
    returns, lengths = [], []
    for k in range(episodes):
        o, _ = env.reset(seed=seed + k)
        ret, length, done = 0.0, 0, False
        while not done:
            o, r, terminated, truncated, _ = env.step(act(o))
            ret, length, done = ret + r, length + 1, terminated or truncated
        returns.append(ret)
        lengths.append(length)
    return float(np.mean(returns)), float(np.mean(lengths))


# --- Logging -----------------------------------------------------------------------------------
class ProgressLog:
    """Appends one row per validation to run_dir/progress.csv (kept across resumes)."""

    def __init__(self, run_dir):
        self.path = Path(run_dir) / "progress.csv" if run_dir is not None else None
        self.rows = []

    def resume_at(self, step):
        """Drop the rows after `step`, the step of the checkpoint a run resumes from.

        A row is written just before the checkpoint that includes it: a process killed in
        between leaves that row behind, and the resumed run would write its step again.
        """
        if self.path is None or not self.path.exists():
            return
        with open(self.path, newline="") as f:
            reader = csv.DictReader(f)
            fields, rows = reader.fieldnames, list(reader)
        kept = [r for r in rows if float(r["step"]) <= step]
        if len(kept) == len(rows):
            return
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=self.path.name, suffix=".tmp")
        with os.fdopen(fd, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows(kept)
        os.replace(tmp, self.path)

    def write(self, row: dict):
        self.rows.append(row)
        if self.path is None:
            return
        new = not self.path.exists()
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(row))
            if new:
                writer.writeheader()
            writer.writerow(row)


def mean_or_nan(values):
    return float(np.mean(values)) if len(values) else float("nan")


# --- Ctrl-C ------------------------------------------------------------------------------------
class DeferredInterrupt:
    """Within `with DeferredInterrupt() as stop:`, a first Ctrl-C only sets `stop.requested`,
    so the training loop can finish its step, save a consistent checkpoint and stop; a
    second Ctrl-C interrupts at once."""

    def __enter__(self):
        self.requested = False
        self._previous = signal.getsignal(signal.SIGINT)
        signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self._previous)
        return False


# --- Checkpoints --------------------------------------------------------------------------------
CHECKPOINT = "checkpoint.pt"


KILL_AT_SAVE = "LAELAPS_KILL_AT_SAVE"    # tests: the process kills itself at the Nth save
_saves = 0


def save_checkpoint(path, state: dict):
    """Write atomically: a temporary file in the same folder, then a rename over the old one."""
    global _saves
    _saves += 1
    if os.environ.get(KILL_AT_SAVE) == str(_saves):       # a SIGKILL just before this save
        os.kill(os.getpid(), signal.SIGKILL)
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    os.close(fd)
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def load_checkpoint(path, algo):
    """Load a checkpoint of `algo`; refuses pickled objects (weights_only) and other algorithms."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:             # truncated, corrupt, or holding arbitrary objects
        raise ValueError(f"cannot load checkpoint {path}: {err}") from err
    if not isinstance(state, dict) or state.get("algo") != algo:
        found = state.get("algo") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"checkpoint {path} is from {found!r}, not {algo!r}")
    return state


def restore_rngs(state, rng: np.random.Generator):
    """Restore Python, numpy, torch and the algorithm's own generator from a checkpoint."""
    random.setstate(_to_tuple(state["python"]))
    np.random.set_state(_to_tuple(state["numpy"]))
    torch.set_rng_state(state["torch"])
    rng.bit_generator.state = state["generator"]


def rng_states(rng: np.random.Generator):
    """Python, numpy, torch and the algorithm's own generator, as plain checkpoint data."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    return {"python": random.getstate(),
            "numpy": (kind, torch.as_tensor(keys), pos, has_gauss, cached),
            "torch": torch.get_rng_state(), "generator": rng.bit_generator.state}


def _to_tuple(value):
    if isinstance(value, list):
        return tuple(_to_tuple(v) for v in value)
    if isinstance(value, tuple):
        return tuple(_to_tuple(v) for v in value)
    if isinstance(value, torch.Tensor):
        return value.numpy()
    return value
