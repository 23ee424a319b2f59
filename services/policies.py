"""A trained policy, from a run folder or a policy file, loaded and checked as untrusted
input; the neutral action; one rolled-out episode. What evaluate.py, figures.py and the
benchmarks share.

A policy file (evaluate.py --export-policy) is the acting network's weights and the run's
settings, under 1 MB, loaded with weights_only: it can hold no code.
"""
import dataclasses
import io
import os
import stat
from collections import defaultdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from algos import ALGOS
from algos.config import check_memory
from algos.core import episode, pack, to_env_action, unpack
from algos.disk import CHECKPOINT, MiB, load_checkpoint, load_states, read_data
from services import folder_contract
from services.cli import UsageError, is_laelaps, make_env
from services.folder_contract import CONFIG, read_settings

SAMPLE_EVERY = 0.01       # s between the samples of Figs. 6a and 6b


def load_policy(source, env_id=None):
    """The deterministic policy of a run folder or of a policy file (--export-policy), as
    a function obs -> env action, and its settings.

    Everything read is checked first (folder_contract.read_settings, load_checkpoint, the
    networks' shapes); so is env_id (default: the run's own), which must have the
    observation and action spaces the policy was trained with.
    """
    agent, settings, space = load_agent(source, env_id)
    return (lambda o: to_env_action(agent.policy(o), space)), settings


def is_policy_file(source):
    """Whether `source` is a policy file (anything but a folder: read_policy_file checks
    what it is) rather than a run folder; UsageError if it cannot be looked at."""
    try:
        return not stat.S_ISDIR(os.stat(source).st_mode)
    except FileNotFoundError:
        return False
    except OSError as err:                  # a name too long, a folder one may not enter
        raise UsageError(f"{source}: {err.strerror}") from None


def load_agent(source, env_id=None):
    """(agent, settings, env_id's action space) of a run folder (its checkpoint) or a
    policy file; UsageError."""
    source = Path(source)
    exported = is_policy_file(source)
    settings = read_policy_file(source) if exported else read_settings(source, device="cpu")
    algo = settings["algo"]
    trained_on = make_env(settings["env"])
    target = make_env(env_id) if env_id else trained_on
    try:
        check_same_spaces(trained_on, target, settings["env"], env_id)
        agent_class = ALGOS[algo].agent
        if exported:
            cfg = settings["config"]
            state = {"agent": settings.pop("policy")}
        else:
            # The agent is config.json's; its checkpoint must be of that run (a copied-in
            # checkpoint of another run would roll out, or export, foreign weights).
            state = load_checkpoint(source / CHECKPOINT, algo)
            cfg, recorded = settings["config"], state.get("config")
            if not folder_contract.same_run(dataclasses.asdict(cfg), isinstance(recorded, dict)
                                       and {**recorded, "device": "cpu"}):
                raise ValueError(f"its {CHECKPOINT} is not of the run that its config.json "
                                 "describes")
        dims = trained_on.observation_space.shape[0], trained_on.action_space.shape[0]
        check_memory(cfg, *dims)                 # a file of 6 kB may ask for terabytes
        agent = agent_class(*dims, cfg)
        parts = PolicyParts(agent) if exported else agent
        load_states(state, {"agent": parts})
        # A run that diverged (or an edited file) holds nan or inf weights: its policy
        # would act with nan, and the rollout stop on Diverged at its first step.
        broken = [name for name in agent.POLICY_PARTS
                  if not all(torch.isfinite(p).all() for p in getattr(agent, name).parameters())]
        if broken:
            raise ValueError(f"the weights of its {', '.join(broken)} are not all finite "
                             "(nan or inf): a run that diverged, or an edited file")
    except (OSError, ValueError) as err:
        raise UsageError(f"cannot read {'policy' if exported else 'run'} {source}: {err}") \
            from None
    finally:
        trained_on.close()
        target.close()
    return agent, settings, target.action_space


class PolicyParts:
    """The networks of an agent that its deterministic policy needs (agent.POLICY_PARTS),
    saved and loaded as one state dict: what a policy file holds."""

    def __init__(self, agent):
        self.agent = agent

    def state_dict(self):
        return pack(self.agent, self.agent.POLICY_PARTS)

    def load_state_dict(self, state):
        unpack(self.agent, self.agent.POLICY_PARTS, state)


POLICY_FILE = "laelaps-policy"          # the kind a policy file says it is
POLICY_LIMIT = 64 * MiB                 # the paper's sizes: under 1 MB


def export_policy(run_dir, path):
    """Write the deterministic policy of a run alone to `path`: the settings of its
    config.json and the weights of the networks it acts with, no optimizer and no replay
    buffer. Under 1 MB at the paper's sizes, against 7-9 MB for a SAC or DDPG checkpoint."""
    agent, settings, _ = load_agent(run_dir)
    data = {"kind": POLICY_FILE, "algo": settings["algo"], "env": settings["env"],
            "config": dataclasses.asdict(settings["config"]),
            "policy": PolicyParts(agent).state_dict()}
    buffer = io.BytesIO()
    torch.save(data, buffer)
    folder_contract.write_atomically(path, buffer.getvalue())
    return len(buffer.getvalue())


def read_policy_file(path):
    """The settings of a policy file, checked as a run's config.json is, with its weights
    under "policy"; loaded with weights_only, so it can hold no code."""
    try:
        data = torch.load(io.BytesIO(read_data(path, POLICY_LIMIT)), map_location="cpu",
                          weights_only=True)
        if not (isinstance(data, dict) and data.get("kind") == POLICY_FILE):
            raise ValueError("it is not a policy file (python evaluate.py RUN --export-policy "
                             "writes one)")
        if not isinstance(data.get("policy"), dict):
            raise ValueError("it holds no weights (its part 'policy' is missing or not a "
                             "dict of networks)")
        return folder_contract.checked_settings(data, device="cpu")
    except Exception as err:     # torch.load of a truncated or forged file raises many kinds
        raise UsageError(f"cannot read policy {path}: {type(err).__name__}: "
                         f"{' '.join(str(err).split())[:300]}") from None


def check_same_spaces(trained_on, target, trained_id, target_id):
    """ValueError unless `target` has the observation and action spaces of `trained_on`."""
    for name in ("observation_space", "action_space"):
        a, b = getattr(trained_on, name), getattr(target, name)
        if not (isinstance(b, gym.spaces.Box) and a.shape == b.shape):
            raise ValueError(f"it was trained on {trained_id}, whose {name} is {a}; "
                             f"{target_id} has {b}")


def neutral_policy(env_id):
    """The neutral constant action: every toe centre in the middle of its range."""
    env = make_env(env_id)      # closed at once: each open env holds its world
    space = env.action_space
    env.close()
    if not isinstance(space, gym.spaces.Box):
        raise UsageError(f"--policy neutral: {env_id}'s action space is {space}, not a Box: "
                         "the neutral action is the middle of a Box")
    middle = ((space.low + space.high) / 2).astype(space.dtype)
    return lambda o: middle


# --- Rollouts -------------------------------------------------------------------------------------
def rollout(env, policy, seed, recorder=None):
    """One episode (algos.core.episode); returns its summary and, for Laelaps, the sampled
    trajectory. With a video.Recorder, it gets every step's info (and so its frames)."""
    samples = defaultdict(list)

    def each_step(info):
        for key, value in info.get("samples", {}).items():
            samples[key].append(value)
        if recorder is not None:
            recorder(info)

    ret, steps, info, truncated = episode(env, policy, seed, each_step)
    summary = {"return": ret, "steps": steps,
               "distance": info.get("distance", float("nan")),
               "reached_goal": info.get("reached_goal", False),
               "ended_by": info.get("termination_reason") or ("time limit" if truncated else "-")}
    return summary, {key: np.concatenate(value) for key, value in samples.items()}


def rollout_env(env_id, **kwargs):
    """The env of a rollout, with the samples of Figs. 6a and 6b for Laelaps (cli.make_env)."""
    if is_laelaps(env_id):
        kwargs["sample_every"] = SAMPLE_EVERY
    return make_env(env_id, **kwargs)


# The final policies' goal rates of docs/results/plan.md: unseen episodes (seeds from 100,
# as evaluate.py's default) of the training, the varying and the long ramp.
GOAL_EPISODES = {"Laelaps-Ramp10-v0": 20, "Laelaps-VaryingRamp-v0": 10, "Laelaps-LongRamp-v0": 10}


def goals(source, env_id, episodes, seed=100):
    """How many of `episodes` deterministic episodes (seeds seed, seed + 1, ...) of env_id
    the policy of `source` (a run folder or a policy file) ends at the goal."""
    act, _ = load_policy(source, env_id)
    env = make_env(env_id)
    try:
        return sum(bool(rollout(env, act, seed + k)[0]["reached_goal"]) for k in range(episodes))
    finally:
        env.close()


def read_run_or_policy(source):
    """The settings of a run folder or a policy file, checked: UsageError naming it."""
    if is_policy_file(source):
        return read_policy_file(source)
    try:
        os.lstat(Path(source) / CONFIG)          # what kind of file it is: read_settings
    except FileNotFoundError:
        raise UsageError(f"{source} is not a run folder (no {CONFIG})") from None
    except OSError as err:                       # a folder one may not read, a name too long
        raise UsageError(f"cannot read {source}: {err.strerror or err}") from None
    return read_settings(source, device="cpu")
