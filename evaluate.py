"""Roll out trained policies, record them, and draw the paper's figures.

    python evaluate.py RUN_DIR                          # its deterministic policy, its env
    python evaluate.py RUN_DIR --env Laelaps-VaryingRamp-v0 --episodes 5
    python evaluate.py --policy neutral --env Laelaps-Ramp10-v0      # a baseline row
    python evaluate.py --policy feedback --episodes 20   # the hand-made feedback baseline
    python evaluate.py RUN_DIR --video sac.gif          # an animated GIF, headless
    python evaluate.py RUN_DIR --gui                    # watch it in the PyBullet window
    python evaluate.py --interactive                    # drive the toe centres by hand

Figures, each from real runs (`RUNS` are run folders; curves are grouped by algorithm):
    python evaluate.py RUNS --summary                   # first step at the top, best, last
    python evaluate.py RUNS --fig5a fig5a.png           # learning curves: mean, band (--band)
    python evaluate.py runs/fig4a/* --fig4 fig4a.png    # one curve per value of a --sweep
    python evaluate.py RUNS --fig5b fig5b.png           # CoM paths on the varying ramp
    python evaluate.py RUN_DIR --fig6 fig6              # long ramp: fig6a.png and fig6b.png

A policy alone, a file of under 1 MB that rollouts, videos and Figs. 5b and 6 take in
place of a run folder (not the learning curves, which need progress.csv):
    python evaluate.py RUN_DIR --export-policy sac-s0.pt
    python evaluate.py sac-s0.pt --video sac.gif
"""
import argparse
import dataclasses
import io
import json
import math
import os
import signal
import stat
import sys
from collections import defaultdict
from pathlib import Path

import numerics

# First of all: how torch, MKL and numpy compute is set before they load (numerics.py).
numerics.configure(native=__name__ == "__main__" and "--native" in sys.argv[1:])

import gymnasium as gym
import numpy as np
import torch

import envs
import plots
import run_folder
import video
from algos import ALGOS
from algos.config import check_memory
from algos.core import episode, to_env_action
from algos.plumbing import (CHECKPOINT, STOP_SIGNALS, MiB, load_checkpoint, load_states, read_data,
                            renamed)
from envs.baselines import yaw_feedback
from run_folder import UsageError, read_settings

SAMPLE_EVERY = 0.01       # s between the samples of Figs. 6a and 6b
RH = envs.LEG_NAMES.index("RH")     # the right hind leg of Fig. 6b


# --- Policies -----------------------------------------------------------------------------------
def load_policy(source, env_id=None):
    """The deterministic policy of a run folder or of a policy file (--export-policy), as
    a function obs -> env action, and its settings.

    Everything read is checked first (run_folder.read_settings, load_checkpoint, the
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
    trained_on = gym.make(settings["env"])
    target = gym.make(env_id) if env_id else trained_on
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
            if not run_folder.same_run(dataclasses.asdict(cfg), isinstance(recorded, dict)
                                       and {**recorded, "device": "cpu"}):
                raise ValueError(f"its {CHECKPOINT} is not of the run that its config.json "
                                 "describes")
        dims = trained_on.observation_space.shape[0], trained_on.action_space.shape[0]
        check_memory(cfg, *dims)                 # a file of 6 kB may ask for terabytes
        agent = agent_class(*dims, cfg)
        parts = PolicyParts(agent) if exported else agent
        load_states(state, {"agent": parts})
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
        return {name: getattr(self.agent, name).state_dict() for name in self.agent.POLICY_PARTS}

    def load_state_dict(self, state):
        state = renamed(state, getattr(self.agent, "RENAMED", {}))
        for name in self.agent.POLICY_PARTS:     # a missing part is a KeyError
            getattr(self.agent, name).load_state_dict(state[name])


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
    run_folder.write_atomically(path, buffer.getvalue())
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
        return run_folder.checked_settings(data, device="cpu")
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
    env = gym.make(env_id)                 # closed at once: each open env holds its world
    space = env.action_space
    env.close()
    middle = ((space.low + space.high) / 2).astype(space.dtype)
    return lambda o: middle


# --- Rollouts -------------------------------------------------------------------------------------
def is_laelaps(env_id):
    return env_id in envs.ENV_IDS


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


def make_env(env_id, **kwargs):
    """The env, with the samples of Figs. 6a and 6b for Laelaps; UsageError if a window
    was asked for where none can open."""
    if is_laelaps(env_id):
        kwargs["sample_every"] = SAMPLE_EVERY
    try:
        return gym.make(env_id, **kwargs)
    except RuntimeError as err:          # robot.sim: "the PyBullet window needs a display"
        raise UsageError(str(err)) from None


def evaluate(policy, env_id, episodes, seed, film=None, gui=False):
    """Print one line per episode and a mean. With film (a dict of fps, speed, camera,
    label), episode 0 is filmed: returns (the episodes' summaries, its video.Recorder or
    None)."""
    kwargs = {"render_mode": "human"} if gui else {"render_mode": "rgb_array"} if film else {}
    if film:
        kwargs.update(frame_every=1.0 / film["fps"], camera=film["camera"])
    env = make_env(env_id, **kwargs)
    results, recorder = [], None
    print(f"{env_id}: {episodes} episode(s)")
    print("episode  seed    return  distance [m]  goal   steps  ended by")
    for k in range(episodes):
        if film and k == 0:
            recorder = video.Recorder(film["label"], film["speed"])
        summary, _ = rollout(env, policy, seed + k, recorder if k == 0 else None)
        results.append(summary)
        print(f"{k:7d}  {seed + k:4d}  {summary['return']:8.3f}  {summary['distance']:12.3f}  "
              f"{'yes' if summary['reached_goal'] else 'no':5s}  {summary['steps']:5d}  "
              f"{summary['ended_by']}")
    env.close()
    mean = np.mean([r["return"] for r in results])
    goals = sum(r["reached_goal"] for r in results)
    low, high = wilson_interval(goals, episodes)
    print(f"mean return {mean:.3f}; reached the goal {goals}/{episodes} "
          f"(95 % interval of the rate: {low:.2f}-{high:.2f})")
    return results, recorder


def wilson_interval(k, n, z=1.96):
    """Wilson's score interval for a rate from k successes in n trials (95 % for z = 1.96).

    Unlike k/n ± z √(p(1−p)/n), it stays inside [0, 1] and is not empty at k = 0 or n:
    with 20 episodes a goal rate of 0.55 carries an interval of 0.34-0.74.
    """
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


# --- Figures ---------------------------------------------------------------------------------
def group_by_algo(run_dirs):
    """Runs grouped by algorithm, and by variant: "sac" (the paper's equations, or other
    changes) apart from "sac (authors' code)" (every field of --preset authors)."""
    groups = defaultdict(list)
    for run_dir in run_dirs:
        settings = read_settings(run_dir)
        groups[variant_label(settings["algo"], settings["config"])].append(run_dir)
    return dict(sorted(groups.items()))


def variant_label(algo, cfg):
    authors = ALGOS[algo].authors
    return f"{algo} (authors' code)" if all(getattr(cfg, k) == v for k, v in authors.items()) \
        else algo


def group_by_setting(run_dirs):
    """Runs grouped by the config fields they differ in, the seed apart (Fig. 4's sweeps)."""
    configs = {}
    for run_dir in run_dirs:
        settings = read_settings(run_dir)
        configs[run_dir] = dict(dataclasses.asdict(settings["config"]), algo=settings["algo"])
    algos = sorted({c["algo"] for c in configs.values()})
    if len(algos) > 1:
        raise UsageError(f"--fig4 compares runs of one algorithm, not {', '.join(algos)}; "
                         "use --fig5a")
    first = next(iter(configs.values()))
    fields = [k for k in first if k != "seed"
              and len({json.dumps(c.get(k)) for c in configs.values()}) > 1]
    if not fields:
        raise UsageError("--fig4: the runs differ in nothing but the seed; use --fig5a")
    groups = defaultdict(list)
    for run_dir, config in sorted(configs.items(), key=lambda kv: [kv[1][k] for k in fields]):
        groups[", ".join(f"{k}={config[k]}" for k in fields)].append(run_dir)
    return dict(groups)


def run_stats(rows, top=3.0):
    """(first step at or above `top` or None, best return, its step, last return, mean of
    the last five, share of validations at or above `top`) of a run's progress rows."""
    returns = np.array([r["eval_return"] for r in rows])
    steps = np.array([int(r["step"]) for r in rows])
    first = steps[returns >= top][0] if (returns >= top).any() else None
    return (first, returns.max(), steps[returns.argmax()], returns[-1], returns[-5:].mean(),
            (returns >= top).mean())


def stats_header(width, top=3.0):
    """The header line of --summary's per-run rows, the run names `width` wide."""
    return f"{'run':{width}s}first >= {top}   best  (step)    last  last-5 mean  share >= {top}"


def stats_row(name, stats, width):
    """One run's line of --summary, from run_stats."""
    return (f"{name:{width}s} {str(stats[0] or '-'):>9s}  {stats[1]:6.3f} ({stats[2]:5d})"
            f"  {stats[3]:6.3f}  {stats[4]:11.3f}  {stats[5]:13.2f}")


def summary(run_dirs, top=3.0):
    """Per run and per algorithm: first step with a validation return of at least `top`
    (the goal of the training ramp gives about 3.2), best, last, mean of the last five
    validations, and the share of all validations at or above `top` (how steadily the
    policy stays at the top)."""
    width = max(36, *(len(Path(run_dir).name) for run_dir in run_dirs))
    print(stats_header(width, top))
    per_algo = defaultdict(list)
    for algo, dirs in group_by_algo(run_dirs).items():
        for run_dir in dirs:
            stats = run_stats(run_folder.read_progress(run_dir), top)
            per_algo[algo].append(stats)
            print(stats_row(Path(run_dir).name, stats, width))
    for algo, rows in per_algo.items():
        firsts = [r[0] for r in rows if r[0] is not None]
        last, share = np.array([r[3] for r in rows]), np.array([r[5] for r in rows])
        print(f"{algo}: reached {top} in {len(firsts)}/{len(rows)} runs"
              + (f" (first at {min(firsts)}-{max(firsts)} steps)" if firsts else "")
              + f"; last return {last.mean():.3f} ± {last.std(ddof=1) if len(last) > 1 else 0:.3f} (sd)"
              + f"; share >= {top}: {share.mean():.2f}")


def fig5b(run_dirs, path, env_id, seed):
    """CoM path of each run's policy on the varying ramp (or another scenario)."""
    env = make_env(env_id)
    paths = {}
    policies = [load_policy(run_dir, env_id) for run_dir in run_dirs]   # all checked first
    for policy, settings in policies:
        summary, samples = rollout(env, policy, seed)
        label = (f"{settings['algo']} s{settings['config'].seed}"
                 f" ({'top' if summary['reached_goal'] else summary['ended_by']})")
        paths[label] = samples["com"]
        print(f"{label}: distance {summary['distance']:.2f} m, return {summary['return']:.3f}")
    scenario = env.unwrapped.scenario
    env.close()
    x = np.linspace(-0.5, scenario.profile()[-1, 0] + 1.0, 300)
    plots.com_paths(paths, path, terrain=(x, np.array([scenario.height(v) for v in x])),
                    title=f"CoM path on {env_id}")


def fig6(run_dir, prefix, env_id, seed):
    """Roll and yaw (Fig. 6a) and the right hind leg's torques (Fig. 6b) on the long ramp."""
    policy, settings = load_policy(run_dir, env_id)
    env = make_env(env_id)
    summary, samples = rollout(env, policy, seed)
    env.close()
    name = f"{settings['algo']} s{settings['config'].seed} on {env_id}"
    plots.roll_and_yaw(samples["t"], samples["rpy"], f"{prefix}a.png", title=f"Roll and yaw: {name}")
    tau = samples["motor_torques"]
    plots.leg_torques(samples["t"], tau[:, 2 * RH], tau[:, 2 * RH + 1], f"{prefix}b.png",
                      title=f"Right hind leg: {name}")
    print(f"{name}: distance {summary['distance']:.2f} m, ended by {summary['ended_by']}; "
          f"max |roll| {np.abs(samples['rpy'][:, 0]).max():.3f}, max |yaw| "
          f"{np.abs(samples['rpy'][:, 2]).max():.3f} rad; max |RH torque| "
          f"{np.abs(tau[:, 2 * RH:2 * RH + 2]).max():.1f} Nm")


# --- Driving by hand -------------------------------------------------------------------------------
def interactive(env_id, seed):
    """The PyBullet GUI with one slider per toe centre; each step reads the sliders."""
    env = make_env(env_id, render_mode="human").unwrapped
    env.add_centre_sliders()
    env.reset(seed=seed)
    print("move the sliders; close the window or press Ctrl-C to stop")
    try:
        while env.is_open():
            _, r, terminated, truncated, info = env.step(env.slider_action())
            print(f"reward {r:+.3f}  distance {info['distance']:.2f} m  "
                  f"rpy {np.round(info['rpy'], 3)}", flush=True)
            if terminated or truncated:
                print(f"episode ended: {info['termination_reason'] or 'time limit'}; resetting")
                env.reset()
    except KeyboardInterrupt:
        pass
    env.close()


# --- Command line ------------------------------------------------------------------------------------
def parser():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n", 2)[2])
    p.add_argument("runs", nargs="*", metavar="RUN_DIR",
                   help="run folders written by train.py, or policy files (--export-policy)")
    p.add_argument("--env", help="env id to evaluate on (default: the run's own)")
    p.add_argument("--scenario", choices=sorted({s for s, _ in envs.ENV_IDS.values()}),
                   help="a Laelaps scenario instead of --env (e.g. varying, long)")
    p.add_argument("--policy", choices=["neutral", "feedback"],
                   help="evaluate a baseline: the neutral constant action, or the hand-made yaw "
                        "feedback of envs/baselines.py (Laelaps envs only)")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=100, help="seed of the first episode")
    p.add_argument("--video", metavar="FILE.gif",
                   help="film the first episode: a GIF, or an MP4 with imageio-ffmpeg; with "
                        "two runs or policy files, both side by side on the same episode seed")
    p.add_argument("--fps", type=float, default=25.0,
                   help="frames of --video per simulated second (default 25)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="playback speed of --video: 1 real time (default), 0.5 slow motion")
    p.add_argument("--camera", choices=["side", "chase"], default="side",
                   help="--video's camera: side (default, the ramp's profile) or chase "
                        "(behind and above)")
    p.add_argument("--gui", action="store_true", help="show the rollout in the PyBullet window")
    p.add_argument("--interactive", action="store_true", help="drive the robot with sliders")
    p.add_argument("--summary", action="store_true",
                   help="first step at the top, best and last validation return of RUNS")
    p.add_argument("--fig4", metavar="PNG",
                   help="learning curves of RUNS grouped by the config field they differ in")
    p.add_argument("--fig5a", metavar="PNG", help="learning curves of RUNS grouped by algorithm "
                                                  "(and by variant: the paper's equations or "
                                                  "the authors' code)")
    p.add_argument("--band", choices=sorted(plots.BANDS),
                   help="the band of --fig5a and --fig4: range (default), from the lowest to "
                        "the highest run; t, the 95 %% t interval of the mean (the paper's)")
    p.add_argument("--fig5b", metavar="PNG", help="CoM paths of RUNS (default env: varying ramp)")
    p.add_argument("--fig6", metavar="PREFIX", help="roll/yaw and RH torques (default: long ramp)")
    p.add_argument("--export-policy", metavar="FILE.pt",
                   help="write the run's deterministic policy alone (weights only, under 1 MB)")
    p.add_argument("--native", action="store_true",
                   help="compute with this CPU's fastest kernels (default: portable numerics, "
                        "the same on every x86-64 CPU with AVX2; docs/performance.md)")
    return p


def env_for(args, default):
    if args.scenario:
        return next(i for i, (s, _) in envs.ENV_IDS.items() if s == args.scenario)
    env_id = args.env or default
    try:
        gym.spec(env_id)
    except gym.error.Error:
        raise UsageError(f"unknown env id {env_id!r}; Laelaps ids: {', '.join(envs.ENV_IDS)}") from None
    return env_id


FIGURES = ("summary", "fig4", "fig5a", "fig5b", "fig6")
# Drawn beside Fig. 5a. The authors' own DDPG validation curve, one run on their Gazebo ramp
# pitched 0.2 rad (11.5 degrees, not the paper's 10), read from results/upward_reward.svg of
# mastns/Laelaps2_DDPG (../shared/reference/laelaps-facts.md): only its first five points
# are given as numbers there; after 2500 steps it stays about 2.8-3.2. And the paper's claim
# (section 4.3): "Using SAC, the robot learned to reach the top of the ramp after 8K steps".
# And the baselines on the validation episodes themselves (seeds 10000-10009), measured by
# python evaluate.py --policy neutral --episodes 10 --seed 10000 (and --policy feedback):
# a curve above the neutral line reacts to what it observes (tests/test_evaluate.py).
FIG5A_REFERENCES = {
    "references": {"authors' DDPG (their figure, 0.2 rad ramp)":
                   ((500, 1000, 1500, 2000, 2500), (0.17, 1.33, 1.92, 2.26, 2.99))},
    "marks": {"paper: SAC at the top after 8K steps": 8000},
    "levels": {"neutral action, same 10 episodes": 2.855,
               "hand-made feedback, same 10 episodes": 3.187},
}


def check_args(args):
    """Every check that needs no rollout, before any: UsageError naming the input."""
    figures = [name for name in FIGURES if getattr(args, name)]
    if args.native and numerics.mode() != "native":
        raise UsageError(numerics.TOO_LATE)
    if args.episodes <= 0:
        raise UsageError(f"--episodes must be positive, got {args.episodes}")
    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    if args.env and args.scenario:
        raise UsageError("give --env or --scenario, not both")
    if args.video:
        video.check_path(args.video)
        if not 1 <= args.fps <= 100:
            raise UsageError(f"--fps must lie in [1, 100] frames per simulated second, got "
                             f"{args.fps:g}")
        if not 0.05 <= args.speed <= 20:
            raise UsageError(f"--speed must lie in [0.05, 20], got {args.speed:g}")
        if len(args.runs) > 2:
            raise UsageError(f"--video films one run, or two side by side, not {len(args.runs)}")
    outputs = [(option, path) for option, path in (
        ("--video", args.video), ("--fig4", args.fig4), ("--fig5a", args.fig5a),
        ("--fig5b", args.fig5b), ("--fig6", args.fig6 and f"{args.fig6}a.png"),
        ("--fig6", args.fig6 and f"{args.fig6}b.png")) if path]
    for option, path in outputs:
        run_folder.check_writable(path, option)
    paths = [os.path.realpath(path) for _, path in outputs]
    if len(set(paths)) < len(paths):
        raise UsageError("two outputs of this command name the same file: "
                         + " and ".join(f"{option} {path}" for (option, path), real
                                        in zip(outputs, paths) if paths.count(real) > 1))
    if args.export_policy:
        if Path(args.export_policy).suffix != ".pt":
            raise UsageError(f"--export-policy {args.export_policy}: name the file .pt")
        run_folder.check_writable(args.export_policy, "--export-policy")
        if len(args.runs) != 1 or not Path(args.runs[0]).is_dir():
            raise UsageError("--export-policy takes one run folder")
    modes = [m for m, given in (("--policy", args.policy), ("--interactive", args.interactive),
                                ("figures", figures), ("--export-policy", args.export_policy))
             if given]
    if len(modes) > 1:
        raise UsageError(f"{' and '.join(modes)} do different things: give one of them")
    if (args.policy or args.interactive) and args.runs:
        raise UsageError(f"{modes[0]} takes no run folder")
    if args.band and not (args.fig5a or args.fig4):
        raise UsageError("--band is the band of --fig5a or --fig4: give one of them")
    if args.video and args.gui:
        raise UsageError("--video films headless and --gui opens the window: give one of them")
    if figures and (args.video or args.gui):
        raise UsageError("--video and --gui show a rollout of one run, not a figure")
    if args.fig6 and len(args.runs) != 1:
        raise UsageError("--fig6 takes one run folder")
    env_id = env_for(args, "Laelaps-Ramp10-v0")
    if (args.fig5b or args.fig6 or args.interactive or args.policy == "feedback") and not \
            is_laelaps(env_id):
        raise UsageError(f"{env_id!r} is not a Laelaps env: this draws or drives Laelaps II")
    if figures and not args.runs:
        raise UsageError(f"--{figures[0]} needs run folders")
    if not (args.runs or args.policy or args.interactive):
        raise UsageError("give a run folder, --policy neutral|feedback, or --interactive")
    if args.video and args.policy and not is_laelaps(env_id):
        raise UsageError(f"--video films Laelaps II, not {env_id!r}")
    for run_dir in args.runs:
        if is_policy_file(run_dir):
            settings = read_policy_file(run_dir)
            if args.summary or args.fig4 or args.fig5a:
                raise UsageError(f"{run_dir} holds a policy, not a run's validations: the "
                                 "learning curves need run folders")
        else:
            if not os.path.lexists(Path(run_dir) / "config.json"):  # its kind: read_settings
                raise UsageError(f"{run_dir} is not a run folder (no config.json)")
            settings = read_settings(run_dir, device="cpu")
            if args.summary or args.fig4 or args.fig5a:
                run_folder.read_progress(run_dir)
        if args.video and not is_laelaps(env_for(args, settings["env"])):
            raise UsageError(f"--video films Laelaps II, not {env_for(args, settings['env'])!r}")


def film_of(args, label):
    """What evaluate() films, from the command line: None without --video."""
    return args.video and {"fps": args.fps, "speed": args.speed, "camera": args.camera,
                           "label": label}


def write_film(args, films):
    """Write --video: one episode's frames, or two side by side (video.Recorders)."""
    if not args.video:
        return
    frames = films[0].frames if len(films) == 1 else \
        video.side_by_side(*(film.frames for film in films))
    fps = films[0].rate(args.fps)
    size = video.write(frames, args.video, fps, args.speed)
    print(f"video of episode 0 (seed {args.seed}): {args.video}, {len(frames)} frames at "
          f"{fps:.4g} per simulated second, played at {args.speed:g}x, {size / 1e6:.1f} MB")


def _stop(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def main(argv=None):
    args = parser().parse_args(argv)
    # Ctrl-C and SIGTERM end a rollout alike, even where a parent shell ignores SIGINT
    # (a background job's).
    previous = {s: signal.signal(s, _stop) for s in STOP_SIGNALS}
    try:
        check_args(args)
        if args.interactive:
            interactive(env_for(args, "Laelaps-Ramp10-v0"), args.seed)
            return 0
        if args.policy:
            env_id = env_for(args, "Laelaps-Ramp10-v0")
            policy = neutral_policy(env_id) if args.policy == "neutral" else yaw_feedback
            _, frames = evaluate(policy, env_id, args.episodes, args.seed,
                                 film_of(args, f"{args.policy} ({env_id})"), args.gui)
            write_film(args, [frames])
            return 0
        if args.export_policy:
            size = export_policy(args.runs[0], args.export_policy)
            print(f"wrote {args.export_policy} ({size / 1e3:.0f} kB): python evaluate.py "
                  f"{args.export_policy}")
            return 0
        if args.summary:
            summary(args.runs)
        for path, groups, extra in ((args.fig5a, group_by_algo, FIG5A_REFERENCES),
                                    (args.fig4, group_by_setting, {})):
            if path:
                try:
                    plots.learning_curves(groups(args.runs), path, band=args.band or "range",
                                          **extra)
                except ValueError as err:       # the runs share no validation step
                    raise UsageError(f"{path}: {err}") from None
                print(f"wrote {path}")
        if args.fig5b:
            fig5b(args.runs, args.fig5b, env_for(args, "Laelaps-VaryingRamp-v0"), args.seed)
            print(f"wrote {args.fig5b}")
        if args.fig6:
            fig6(args.runs[0], args.fig6, env_for(args, "Laelaps-LongRamp-v0"), args.seed)
            print(f"wrote {args.fig6}a.png and {args.fig6}b.png")
        if any(getattr(args, name) for name in FIGURES):
            return 0
        chosen = env_for(args, None) if (args.env or args.scenario) else None
        policies = [load_policy(run_dir, chosen) for run_dir in args.runs]   # all checked first
        films = []
        for run_dir, (policy, settings) in zip(args.runs, policies):
            print(f"run {run_dir}: {settings['algo']}, trained on {settings['env']}")
            label = f"{Path(run_dir).name}: {variant_label(settings['algo'], settings['config'])}"
            films.append(evaluate(policy, env_for(args, settings["env"]), args.episodes,
                                  args.seed, film_of(args, label), args.gui)[1])
        write_film(args, films)
    except UsageError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:
        name = stop.args[0] if stop.args else "SIGINT"
        print(f"\ninterrupted ({name}); every file written is whole", file=sys.stderr)
        return 128 + signal.Signals[name].value
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


if __name__ == "__main__":
    sys.exit(run_folder.as_command(main))
