"""Roll out trained policies and baselines, film them, drive the robot by hand, and export a
run's policy (the paper's figures: figures.py).

    python evaluate.py RUN_DIR                          # its deterministic policy, its env
    python evaluate.py RUN_DIR --env Laelaps-VaryingRamp-v0 --episodes 5
    python evaluate.py --policy neutral --env Laelaps-Ramp10-v0      # a baseline row
    python evaluate.py --policy feedback --episodes 20   # the hand-made feedback baseline
    python evaluate.py RUN_DIR --video sac.gif          # an animated GIF, headless
    python evaluate.py RUN_DIR --gui                    # watch it in the PyBullet window
    python evaluate.py --interactive                    # drive the toe centres by hand

A policy alone, a file of under 1 MB that rollouts, videos and Figs. 5b and 6 take in
place of a run folder (not the learning curves, which need progress.csv):
    python evaluate.py RUN_DIR --export-policy sac-s0.pt
    python evaluate.py sac-s0.pt --video sac.gif
"""
import argparse
import dataclasses
import io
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
import run_folder
import video
import algos
from algos import ALGOS
from algos.config import check_memory
from algos.core import episode, to_env_action
from algos.plumbing import (CHECKPOINT, STOP_SIGNALS, MiB, load_checkpoint, load_states, read_data,
                            renamed)
from envs.baselines import yaw_feedback
from run_folder import CONFIG, UsageError, read_settings

SAMPLE_EVERY = 0.01       # s between the samples of Figs. 6a and 6b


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
    trained_on = run_folder.make_env(settings["env"])
    target = run_folder.make_env(env_id) if env_id else trained_on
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
        if not isinstance(data.get("policy"), dict):
            raise ValueError("it holds no weights (its part 'policy' is missing or not a "
                             "dict of networks)")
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
    env = run_folder.make_env(env_id)      # closed at once: each open env holds its world
    space = env.action_space
    env.close()
    if not isinstance(space, gym.spaces.Box):
        raise UsageError(f"--policy neutral: {env_id}'s action space is {space}, not a Box: "
                         "the neutral action is the middle of a Box")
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
    return run_folder.make_env(env_id, **kwargs)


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


def check_episode_options(args):
    """The options this command and figures.py share: --native, --seed, --env/--scenario."""
    if args.native and numerics.mode() != "native":
        raise UsageError(numerics.TOO_LATE)
    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    if args.env and args.scenario:
        raise UsageError("give --env or --scenario, not both")


def check_args(args):
    """Every check that needs no rollout, before any: UsageError naming the input."""
    check_episode_options(args)
    if args.episodes <= 0:
        raise UsageError(f"--episodes must be positive, got {args.episodes}")
    if args.video:
        video.check_path(args.video)
        if not 1 <= args.fps <= 100:
            raise UsageError(f"--fps must lie in [1, 100] frames per simulated second, got "
                             f"{args.fps:g}")
        if not 0.05 <= args.speed <= 20:
            raise UsageError(f"--speed must lie in [0.05, 20], got {args.speed:g}")
        if len(args.runs) > 2:
            raise UsageError(f"--video films one run, or two side by side, not {len(args.runs)}")
        run_folder.check_writable(args.video, "--video")
    if args.export_policy:
        if Path(args.export_policy).suffix != ".pt":
            raise UsageError(f"--export-policy {args.export_policy}: name the file .pt")
        run_folder.check_writable(args.export_policy, "--export-policy")
        if len(args.runs) != 1 or not Path(args.runs[0]).is_dir():
            raise UsageError("--export-policy takes one run folder")
    modes = [m for m, given in (("--policy", args.policy), ("--interactive", args.interactive),
                                ("--export-policy", args.export_policy)) if given]
    if len(modes) > 1:
        raise UsageError(f"{' and '.join(modes)} do different things: give one of them")
    if (args.policy or args.interactive) and args.runs:
        raise UsageError(f"{modes[0]} takes no run folder")
    if args.video and args.gui:
        raise UsageError("--video films headless and --gui opens the window: give one of them")
    env_id = env_for(args, "Laelaps-Ramp10-v0")
    if (args.interactive or args.policy == "feedback") and not is_laelaps(env_id):
        raise UsageError(f"{env_id!r} is not a Laelaps env: this drives Laelaps II")
    if not (args.runs or args.policy or args.interactive):
        raise UsageError("give a run folder, --policy neutral|feedback, or --interactive")
    if args.video and args.policy and not is_laelaps(env_id):
        raise UsageError(f"--video films Laelaps II, not {env_id!r}")
    for run_dir in args.runs:
        settings = read_run_or_policy(run_dir)
        if args.video and not is_laelaps(env_for(args, settings["env"])):
            raise UsageError(f"--video films Laelaps II, not {env_for(args, settings['env'])!r}")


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


def stop_signal(signum, frame):
    """SIGTERM (or SIGINT) as a KeyboardInterrupt that names it."""
    raise KeyboardInterrupt(signal.Signals(signum).name)


def stoppable(work):
    """work()'s exit status as a command's: 0, or 2 and one line for bad input
    (UsageError), or 128 + the signal's number and one line after Ctrl-C or SIGTERM, which
    end it alike, even where a parent shell ignores SIGINT (a background job's)."""
    previous = {s: signal.signal(s, stop_signal) for s in STOP_SIGNALS}
    try:
        work()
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


def main(argv=None):
    args = parser().parse_args(argv)
    return stoppable(lambda: roll_out(args))


def roll_out(args):
    """What the command line asks for, checked first (check_args)."""
    check_args(args)
    if args.interactive:
        interactive(env_for(args, "Laelaps-Ramp10-v0"), args.seed)
        return
    if args.policy:
        env_id = env_for(args, "Laelaps-Ramp10-v0")
        policy = neutral_policy(env_id) if args.policy == "neutral" else yaw_feedback
        _, frames = evaluate(policy, env_id, args.episodes, args.seed,
                             film_of(args, f"{args.policy} ({env_id})"), args.gui)
        write_film(args, [frames])
        return
    if args.export_policy:
        size = export_policy(args.runs[0], args.export_policy)
        print(f"wrote {args.export_policy} ({size / 1e3:.0f} kB): python evaluate.py "
              f"{args.export_policy}")
        return
    chosen = env_for(args, None) if (args.env or args.scenario) else None
    policies = [load_policy(run_dir, chosen) for run_dir in args.runs]   # all checked first
    films = []
    for run_dir, (policy, settings) in zip(args.runs, policies):
        print(f"run {run_dir}: {settings['algo']}, trained on {settings['env']}")
        label = f"{Path(run_dir).name}: {algos.variant_label(settings['algo'], settings['config'])}"
        films.append(evaluate(policy, env_for(args, settings["env"]), args.episodes,
                              args.seed, film_of(args, label), args.gui)[1])
    write_film(args, films)




if __name__ == "__main__":
    sys.exit(run_folder.as_command(main))
