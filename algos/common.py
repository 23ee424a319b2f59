"""What the three algorithms truly share: config checks, networks, replay buffer, seeding,
optimizers, validation, logging, checkpoints, and the plumbing of a training run
(TrainingRun). Everything an algorithm *is* lives in its own file.

Nothing here knows about Laelaps: any gymnasium env with a Box action space works.
"""
import csv
import io
import math
import os
import random
import signal
import stat
import sys
import tempfile
import time
from dataclasses import asdict, field, fields
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn


# --- Config checks ----------------------------------------------------------------------
SEED_RANGE = (0, 2**32 - 1)       # numpy's legacy np.random.seed takes no other


def check_config(cfg, positive=(), unit_interval=(), choices=None, learning_rates=(),
                 non_negative=()):
    """Raise ValueError naming the first field of `cfg` that has the wrong type or range.

    Every field must have its default's type (a float field takes an int, never a nan or
    an inf; a tuple field holds positive integers); then the named checks.
    """
    name_of = type(cfg).__name__
    for f in fields(cfg):
        value, expected = getattr(cfg, f.name), _expected_type(f.default)
        if not _has_type(value, f.default):
            raise ValueError(f"{name_of}.{f.name} must be {expected}, got {value!r}")
    low, high = SEED_RANGE
    if not low <= cfg.seed <= high:
        raise ValueError(f"{name_of}.seed must lie in [{low}, {high}], got {cfg.seed!r}")
    for name in (*positive, *learning_rates):
        if not getattr(cfg, name) > 0:
            raise ValueError(f"{name_of}.{name} must be positive, got {getattr(cfg, name)!r}")
    for name in non_negative:
        if not getattr(cfg, name) >= 0:
            raise ValueError(f"{name_of}.{name} must be non-negative, got {getattr(cfg, name)!r}")
    # A learning rate above 1 sends the networks to inf within a few updates.
    for name in (*unit_interval, *learning_rates):
        value = getattr(cfg, name)
        if not 0.0 <= value <= 1.0:
            interval = "(0, 1]" if name in learning_rates else "[0, 1]"
            raise ValueError(f"{name_of}.{name} must lie in {interval}, got {value!r}")
    for name, allowed in (choices or {}).items():
        value = getattr(cfg, name)
        if value not in allowed:
            raise ValueError(f"{name_of}.{name} must be one of {list(allowed)}, got {value!r}")
    try:
        device = torch.device(cfg.device)
    except RuntimeError:
        device = None
    if device is None or device.type not in ("cpu", "cuda"):
        raise ValueError(f"{name_of}.device must be cpu, cuda or cuda:N, got {cfg.device!r}")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"{name_of}.device is {cfg.device!r} but CUDA is not available")


def _has_type(value, default):
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, int):
        return isinstance(value, int)
    if isinstance(default, float):
        try:
            return isinstance(value, (int, float)) and math.isfinite(value)
        except OverflowError:                # an int too large for a float
            return False
    if isinstance(default, tuple):
        return (isinstance(value, tuple) and len(value) > 0
                and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value))
    return isinstance(value, type(default))


def _expected_type(default):
    if isinstance(default, tuple):
        return "one or more positive integers"
    return {bool: "true or false", int: "an integer", float: "a finite number",
            str: "a string"}[type(default)]


def config_from_dict(config_class, data):
    """A config from a dict read from a file (config.json, a checkpoint): untrusted input.

    ValueError unless `data` names exactly the fields of `config_class`, each of the
    right type and range (JSON has no tuples: a list becomes one). An option field
    (param(option=True)) may be missing: the run was made before it existed, with its
    default.
    """
    if not isinstance(data, dict):
        raise ValueError(f"the config is a {type(data).__name__}, not a dict of fields")
    names = [f.name for f in fields(config_class)]
    unknown = sorted(set(data) - set(names))
    missing = [f.name for f in fields(config_class)
               if f.name not in data and not f.metadata.get("option")]
    if unknown or missing:
        raise ValueError(f"the config does not fit {config_class.__name__}: "
                         + "; ".join(filter(None, [unknown and f"unknown field(s) {unknown}",
                                                   missing and f"missing field(s) {missing}"])))
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    return config_class(**values)


def param(default, doc, option=False):
    """A config field with its one-line documentation: symbol, meaning, source.

    option=True marks a field added after the first runs were made, off (or at the paper's
    value) by default: a run folder written before it existed ran with that default.
    """
    return field(default=default, metadata={"doc": doc, "option": option})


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


def grad_norm(module: nn.Module, max_norm=0.0):
    """The L2 norm of all of module's gradients, as one vector; with max_norm > 0, the
    gradients are first scaled down to that norm if above it (the norm returned is the
    one before). Call between backward() and the optimizer's step()."""
    params = [p for p in module.parameters() if p.grad is not None]
    if max_norm > 0:
        return float(nn.utils.clip_grad_norm_(params, max_norm))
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

    def __call__(self):
        self.x += (self.theta * (self.mu - self.x) * self.dt
                   + self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(self.x.shape))
        return self.x.copy()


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


# --- Reading a run's files back: untrusted data ------------------------------------------------
MiB = 2 ** 20
KINDS = {stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a device", stat.S_IFBLK: "a device",
         stat.S_IFDIR: "a folder", stat.S_IFSOCK: "a socket"}


def read_data(path, limit):
    """The bytes of a file that a run folder or a policy file holds, read as untrusted data:
    a regular file (a link to one is followed) of at most `limit` bytes. Trap: a FIFO would
    block its reader for ever and a device like /dev/zero never ends, so the kind and the
    size are checked on the opened file, before anything is read. ValueError naming what
    the path holds instead; OSError if it cannot be opened."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)      # a FIFO opens at once, unread
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = KINDS.get(stat.S_IFMT(info.st_mode), "not a file")
            raise ValueError(f"{path} is {kind}, not a regular file")
        if info.st_size > limit:
            raise ValueError(f"{path} holds {info.st_size:,} bytes, more than such a file "
                             f"can ({limit:,})")
        data = f.read(limit + 1)
    if len(data) > limit:                               # it grew while being read
        raise ValueError(f"{path} holds more than {limit:,} bytes")
    return data


def memory_needed(cfg, obs_dim, act_dim):
    """Bytes a run of cfg holds at least, estimated before anything is made: its replay
    buffer (or rollout) of float32 transitions, and up to six networks of cfg.hidden with
    Adam's two moments each. A typo of a size (buffer_size=1000000000000) is caught here,
    in one line, not by the allocator after the run folder is written."""
    widths = [obs_dim + act_dim, *cfg.hidden, max(obs_dim, act_dim)]
    params = sum((a + 1) * b for a, b in zip(widths, widths[1:]))
    transitions = getattr(cfg, "buffer_size", 0) + getattr(cfg, "rollout_steps", 0)
    return 4 * (6 * 3 * params + transitions * (2 * obs_dim + act_dim + 4))


def check_memory(cfg, obs_dim, act_dim):
    """ValueError if cfg's run would need more memory than this machine has."""
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    need = memory_needed(cfg, obs_dim, act_dim)
    if need > have:
        raise ValueError(f"hidden={','.join(map(str, cfg.hidden))} with "
                         f"{getattr(cfg, 'buffer_size', getattr(cfg, 'rollout_steps', 0)):,} "
                         f"stored transitions needs at least {need / 2**30:,.1f} GiB, more than "
                         f"this machine's {have / 2**30:,.1f} GiB")


def umask():
    """The process's umask (os.umask sets it; this gives it back at once)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --- Logging -----------------------------------------------------------------------------------
PROGRESS = "progress.csv"
PROGRESS_LIMIT = 64 * MiB       # 300 bytes a row: 200,000 validations


def read_progress_csv(path):
    """(header, rows as dicts of floats) of a progress.csv; ValueError naming a broken line.

    An unfinished last line (no newline: a process stopped while writing it) is left
    out. Anything else that this module cannot have written is refused: a line with the
    wrong number of fields, a value that is not a number, steps that do not increase.
    """
    text = read_data(path, PROGRESS_LIMIT).decode()
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]          # drop the unfinished line
    lines = list(csv.reader(text.splitlines()))
    if not lines:
        return [], []
    header, rows, last_step = lines[0], [], -math.inf
    if not header or header[0] != "step":
        raise ValueError(f"{path}: line 1 is not a progress.csv header: {','.join(header)[:80]!r}")
    for number, values in enumerate(lines[1:], start=2):
        try:
            if len(values) != len(header):
                raise ValueError(f"{len(values)} fields, the header has {len(header)}")
            row = {k: float(v) for k, v in zip(header, values)}
            if not row["step"] > last_step:
                raise ValueError(f"step {row['step']:g} does not follow step {last_step:g}")
        except ValueError as err:
            raise ValueError(f"{path}: line {number} is broken ({err})") from None
        rows.append(row)
        last_step = row["step"]
    return header, rows


class ProgressLog:
    """Appends one row per validation to run_dir/progress.csv (kept across resumes)."""

    def __init__(self, run_dir):
        self.path = Path(run_dir) / PROGRESS if run_dir is not None else None
        self.rows = []

    def resume_at(self, step):
        """Cut progress.csv back to the rows up to `step`, the step of the checkpoint a run
        resumes from (0 for a run that starts again).

        A row is written just before the checkpoint that includes it: a process killed in
        between leaves that row behind (or half of it), and the resumed run writes its step
        again. The file is rewritten atomically, and only when something is cut; a broken
        line before `step` is refused (ValueError), never appended to.
        """
        if self.path is None or not self.path.exists():
            return
        _, rows = read_progress_csv(self.path)
        kept = sum(r["step"] <= step for r in rows)       # steps increase: a prefix
        if kept == 0:                 # a header alone, or nothing: the next row starts afresh
            self.path.unlink()
            return
        text = read_data(self.path, PROGRESS_LIMIT).decode()
        if kept == len(rows) and text.endswith("\n"):
            return
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=self.path.name, suffix=".tmp")
        os.fchmod(fd, 0o666 & ~umask())       # mkstemp makes it 0600: a run folder is shared
        with os.fdopen(fd, "w", newline="") as f:
            f.write("".join(text.splitlines(keepends=True)[:1 + kept]))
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


# --- Ctrl-C and SIGTERM -------------------------------------------------------------------------
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)     # Ctrl-C; timeout, schedulers, docker stop


class DeferredInterrupt:
    """Within `with DeferredInterrupt() as stop:`, a first Ctrl-C or SIGTERM only sets
    `stop.requested` (the signal's name), so the training loop can finish its step, save a
    consistent checkpoint and raise KeyboardInterrupt(name); a second one interrupts at once."""

    def __enter__(self):
        self.requested = None
        self._previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
        for s in STOP_SIGNALS:
            signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt(self.requested)
        self.requested = signal.Signals(signum).name

    def __exit__(self, *exc):
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        return False


# --- Checkpoints --------------------------------------------------------------------------------
CHECKPOINT = "checkpoint.pt"


KILL_AT_SAVE = "LAELAPS_KILL_AT_SAVE"    # tests: the process kills itself at the Nth save
# tests: at the Nth save, the process sends itself two SIGINTs, the second inside the save
INTERRUPT_AT_SAVE = "LAELAPS_INTERRUPT_AT_SAVE"
_saves = 0


def save_checkpoint(path, state: dict):
    """Write atomically: a temporary file in the same folder, then a rename over the old one.

    A failed write (a full disk) raises OSError and leaves the previous checkpoint whole.
    """
    global _saves
    _saves += 1
    if os.environ.get(KILL_AT_SAVE) == str(_saves):       # a SIGKILL just before this save
        os.kill(os.getpid(), signal.SIGKILL)
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    os.fchmod(fd, 0o666 & ~umask())       # mkstemp makes it 0600: a run folder is shared
    os.close(fd)
    try:
        if os.environ.get(INTERRUPT_AT_SAVE) == str(_saves):
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
        torch.save(state, tmp)
        os.replace(tmp, path)
    except RuntimeError as err:          # torch's writer reports a failed write this way
        raise OSError(f"cannot write {path}, is the disk full? (torch: "
                      f"{str(err).splitlines()[0]})") from None
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded: unreadable, of another algorithm, or with
    tensors that do not fit this config's agent."""


CHECKPOINT_LIMIT = 4096 * MiB      # a buffer of 10M transitions of Laelaps' sizes: 1 GB


def load_checkpoint(path, algo):
    """Load a checkpoint of `algo`; refuses pickled objects (weights_only) and other algorithms."""
    path = Path(path)
    if not os.path.lexists(path):
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        state = torch.load(io.BytesIO(read_data(path, CHECKPOINT_LIMIT)), map_location="cpu",
                           weights_only=True)
    except Exception as err:             # truncated, corrupt, or holding arbitrary objects
        raise CheckpointError(f"cannot load checkpoint {path}: "
                              + " ".join(str(err).split())[:300]) from err
    if not isinstance(state, dict) or state.get("algo") != algo:
        found = state.get("algo") if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(f"checkpoint {path} is from {found!r}, not {algo!r}")
    return state


def load_states(state, targets):
    """targets[key].load_state_dict(state[key]) for each key ("agent", "buffer", ...).

    A checkpoint whose tensors do not fit this config's networks (another algorithm's
    relabelled, an edited one) is a CheckpointError, in one line.
    """
    try:
        for key, target in targets.items():
            target.load_state_dict(state[key])
    except (RuntimeError, ValueError, KeyError, TypeError, AttributeError) as err:
        raise CheckpointError("the checkpoint does not fit this config's networks: "
                              + " ".join(str(err).split())[:300]) from None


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


# --- The training run: what every train() shares ---------------------------------------------
# Validation episode k of every run, whatever its training seed, uses seed VALIDATION_SEED + k:
# one fixed set, so that runs of different seeds and algorithms are measured on the same
# episodes and differ by their policies only. (Seed-dependent sets, seed + 10,000 + k,
# overlapped between training seeds 0, 1, 2 and correlated their curves.)
VALIDATION_SEED = 10_000


# The columns of a validation row that come from the wall clock: the only ones two runs
# with the same seed may differ in.
WALL_CLOCK = ("steps_per_s", "updates_per_s", "time")
REDUCERS = {"mean": mean_or_nan,
            "min": lambda values: float(np.min(values)) if len(values) else float("nan"),
            "max": lambda values: float(np.max(values)) if len(values) else float("nan")}


def parameter_counts(parts):
    """{network: number of parameters} of the nn.Modules among the agent's checkpoint parts."""
    agent = parts.get("agent")
    return {name: sum(p.numel() for p in getattr(agent, name).parameters())
            for name in getattr(agent, "PARTS", ()) if isinstance(getattr(agent, name), nn.Module)}


class TrainingRun:
    """The plumbing of a training run, the same for the three algorithms: seeding, the
    training and validation envs, resume, the validation schedule, progress.csv,
    checkpoints, Ctrl-C and SIGTERM, the progress callback. What an algorithm *is* (act,
    store, update) stays in its own train():

        run = TrainingRun(ALGO, env_fn, cfg, run_dir, resume, progress)
        agent, buf = ...(run.obs_dim, run.act_dim, cfg), ...
        o = run.start(agent=agent, buffer=buf)       # what a checkpoint holds
        for _ in run.steps(agent.policy, logged={"loss_q": "mean", ...}):
            a = agent.act(o)
            o2, r, terminated, truncated, o_next = run.env_step(to_env_action(a, ...))
            buf.store(o, a, r, o2, terminated)
            o = o_next
            run.record(agent.update(buf.sample(...)))
        return run.finish()

    run_dir: where progress.csv and checkpoint.pt go (None: keep nothing on disk).
    resume: continue from run_dir/checkpoint.pt. A new episode starts, seeded from the
        step count: the simulator's state within an episode is not saved.
    progress: called after every env step with (step, row), row being the latest
        validation's log row or None. If it returns a signal's name ("SIGINT",
        "SIGTERM"), the run stops as that signal would stop it (a Ray task's way to pass
        on its driver's Ctrl-C: a Ray worker never sees the signal itself).
    """

    def __init__(self, algo, env_fn, cfg, run_dir=None, resume=False, progress=None):
        seed_everything(cfg.seed)
        self.algo, self.cfg, self.run_dir, self.resumed, self.progress = \
            algo, cfg, run_dir, resume, progress
        self.rng = np.random.default_rng(cfg.seed)
        self.env, self.test_env = env_fn(), env_fn()
        self.action_space = self.env.action_space
        if not isinstance(self.action_space, gym.spaces.Box):
            raise ValueError(f"{algo.upper()} needs a Box action space, got {self.action_space}")
        self.obs_dim, self.act_dim = self.env.observation_space.shape[0], self.action_space.shape[0]
        self.log, self.step, self.episodes, self.elapsed = ProgressLog(run_dir), 0, 0, 0.0
        self.parts, self.stats, self.train_returns, self.ep_ret = {}, [], [], 0.0

    def start(self, **parts):
        """Register what a checkpoint holds (name=object with state_dict); on resume, load
        it all back. Returns the first observation."""
        self.parts = parts
        if self.resumed:
            state = load_checkpoint(Path(self.run_dir) / CHECKPOINT, self.algo)
            load_states(state, parts)
            restore_rngs(state["rngs"], self.rng)
            self.step, self.episodes = state["step"], state["episodes"]
            self.elapsed = state["elapsed"]
            self.log.resume_at(self.step)        # rows after the checkpoint are written again
        self.t0 = time.time()
        self.last_row_time, self.last_row_step = self.t0, self.step
        if self.progress is not None:            # a command line run: say what is trained
            print(f"{self.algo}: " + ", ".join(f"{name} {count:,}" for name, count
                                               in parameter_counts(parts).items())
                  + " parameters", file=sys.stderr)
        self.action_space.seed(self.cfg.seed + self.step)   # for a wrapper that samples it
        o, _ = self.env.reset(seed=self.cfg.seed + self.step)
        return o

    def env_step(self, env_action):
        """One env step. Returns (o2, r, terminated, truncated, o_next): o_next is o2, or,
        when the episode ended, the first observation of the next one (the env is reset)."""
        o2, r, terminated, truncated, _ = self.env.step(env_action)
        self.step, self.ep_ret = self.step + 1, self.ep_ret + r
        o_next = o2
        if terminated or truncated:
            self.train_returns.append(self.ep_ret)
            o_next, _ = self.env.reset()
            self.ep_ret, self.episodes = 0.0, self.episodes + 1
        return o2, r, terminated, truncated, o_next

    def record(self, stats: dict):
        """The statistics of one update, averaged into the next validation row."""
        self.stats.append(stats)

    def steps(self, policy, logged):
        """Yield once per env step until cfg.total_steps. After each step's body: every
        eval_every steps (and at the last) validate `policy` (obs -> action in [-1, 1]),
        write the row and a checkpoint; call progress; and on a first Ctrl-C or SIGTERM
        save a checkpoint and stop. `logged` maps each column to how the updates since
        the last row are summed up in it: "mean", "min" or "max" of the statistic of
        record() of that name, or (statistic, "mean" | "min" | "max")."""
        cfg = self.cfg
        with DeferredInterrupt() as stop:
            while self.step < cfg.total_steps:
                yield self.step
                row = None
                if self.step % cfg.eval_every == 0 or self.step == cfg.total_steps:
                    row = self._validation_row(policy, logged)
                    self.log.write(row)
                    self.checkpoint()
                    self.train_returns, self.stats = [], []
                if self.progress is not None:
                    stop.requested = stop.requested or self.progress(self.step, row)
                if stop.requested:
                    self.checkpoint()
                    raise KeyboardInterrupt(stop.requested)

    def _validation_row(self, policy, logged):
        now = time.time()
        seconds, steps = now - self.last_row_time, self.step - self.last_row_step
        self.last_row_time, self.last_row_step = now, self.step
        eval_return, eval_length = validate(
            self.test_env, lambda o: to_env_action(policy(o), self.action_space),
            self.cfg.eval_episodes, VALIDATION_SEED)
        returns = self.train_returns
        return {"step": self.step, "eval_return": eval_return, "eval_length": eval_length,
                "train_return": mean_or_nan(returns), "train_return_min": REDUCERS["min"](returns),
                "train_return_max": REDUCERS["max"](returns), "episodes": self.episodes,
                **self._summary(logged),
                # Since the last row, before this validation: training's own pace.
                "steps_per_s": steps / seconds, "updates_per_s": len(self.stats) / seconds,
                "time": self.elapsed + time.time() - self.t0}

    def _summary(self, logged):
        """The updates' statistics since the last row, summed up as `logged` says."""
        row = {}
        for column, how in logged.items():
            stat, how = (column, how) if isinstance(how, str) else how
            row[column] = REDUCERS[how]([s[stat] for s in self.stats])
        return row

    def checkpoint(self):
        if self.run_dir is None:
            return
        save_checkpoint(Path(self.run_dir) / CHECKPOINT, {
            "algo": self.algo, "config": asdict(self.cfg), "step": self.step,
            "episodes": self.episodes, "elapsed": self.elapsed + time.time() - self.t0,
            **{name: part.state_dict() for name, part in self.parts.items()},
            "rngs": rng_states(self.rng)})

    def finish(self):
        """Close both envs; returns the rows logged."""
        self.env.close()
        self.test_env.close()
        return self.log.rows
