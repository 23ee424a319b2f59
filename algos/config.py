"""Config fields and their checks, the same for the three algorithms: `param` declares a
field with its doc, `check_config` refuses a bad value in one line before anything is made,
`config_from_dict` reads a recorded config back, and `check_memory` refuses a config whose
buffer and networks could never fit in this machine's memory.
"""
import math
import os
from dataclasses import field, fields

import torch


# --- Config checks ----------------------------------------------------------------------
SEED_RANGE = (0, 2**32 - 1)       # numpy's legacy np.random.seed takes no other


# The range a field may declare with param(check=...): one of these, or a tuple of the
# values it may take. check_config reads them; only rules between fields stay in a
# config's __post_init__.
POSITIVE = "positive"
NON_NEGATIVE = "non-negative"
UNIT_INTERVAL = "in [0, 1]"            # a discount, GAE's λ
RATE = "in (0, 1]"                     # a learning rate, τ: above 1 the networks blow up
CHECKS = (POSITIVE, NON_NEGATIVE, UNIT_INTERVAL, RATE)


def check_config(cfg):
    """Raise ValueError naming the first field of `cfg` that has the wrong type or range.

    Every field must have its default's type (a float field takes an int, never a nan or
    an inf; a tuple field holds positive integers); the seed one numpy takes; then each
    field the range its param(check=...) declares.
    """
    name_of = type(cfg).__name__
    for f in fields(cfg):
        value, expected = getattr(cfg, f.name), _expected_type(f.default)
        if not _has_type(value, f.default):
            raise ValueError(f"{name_of}.{f.name} must be {expected}, got {value!r}")
    low, high = SEED_RANGE
    if not low <= cfg.seed <= high:
        raise ValueError(f"{name_of}.seed must lie in [{low}, {high}], got {cfg.seed!r}")
    for f in fields(cfg):
        problem = _out_of_range(getattr(cfg, f.name), f.metadata.get("check"))
        if problem:
            raise ValueError(f"{name_of}.{f.name} must {problem}, got {getattr(cfg, f.name)!r}")
    try:
        device = torch.device(cfg.device)
    except RuntimeError:
        device = None
    if device is None or device.type not in ("cpu", "cuda"):
        raise ValueError(f"{name_of}.device must be cpu, cuda or cuda:N, got {cfg.device!r}")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"{name_of}.device is {cfg.device!r} but CUDA is not available")


def _out_of_range(value, check):
    """What `value` must do and does not ("be positive", ...), or None."""
    if isinstance(check, tuple):
        return None if value in check else f"be one of {list(check)}"
    if check in (POSITIVE, RATE) and not value > 0:
        return "be positive"
    if check == NON_NEGATIVE and not value >= 0:
        return "be non-negative"
    if check == UNIT_INTERVAL and not 0 <= value <= 1:
        return "lie in [0, 1]"
    if check == RATE and not value <= 1:
        return "lie in (0, 1]"
    return None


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


def param(default, doc, check=None, option=False):
    """A config field with its one-line documentation (symbol, meaning, source) and the
    range check_config holds it to: one of CHECKS, a tuple of the values it may take, or
    None (its type only).

    option=True marks a field added after the first runs were made, off (or at the paper's
    value) by default: a run folder written before it existed ran with that default.
    """
    if not (check is None or check in CHECKS or isinstance(check, tuple)):
        raise ValueError(f"param check must be one of {list(CHECKS)} or a tuple, got {check!r}")
    return field(default=default, metadata={"doc": doc, "check": check, "option": option})


def config_fields(cfg_class):
    """(name, default, doc) of every field of a config dataclass, for --help."""
    return [(f.name, f.default, f.metadata.get("doc", "")) for f in fields(cfg_class)]


# --- Memory, estimated from a config ------------------------------------------------------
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
