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
import sys
from pathlib import Path

from services import numerics

# First of all: how torch, MKL and numpy compute is set before they load (services/numerics.py).
numerics.configure_command(__name__)

import numpy as np

import algos
import envs
from envs.baselines import yaw_feedback
from services import folder_contract, video
from services.cli import (UsageError, as_command, check_episode_options, env_for, is_laelaps,
                          stoppable)
from services.policies import (export_policy, load_policy, neutral_policy, read_run_or_policy,
                               rollout, rollout_env)
from services.stats import wilson_interval


# --- Rollouts ---------------------------------------------------------------------------------------
def evaluate(policy, env_id, episodes, seed, film=None, gui=False):
    """Print one line per episode and a mean. With film (a dict of fps, speed, camera,
    label), episode 0 is filmed: returns (the episodes' summaries, its video.Recorder or
    None)."""
    kwargs = {"render_mode": "human"} if gui else {"render_mode": "rgb_array"} if film else {}
    if film:
        kwargs.update(frame_every=1.0 / film["fps"], camera=film["camera"])
    env = rollout_env(env_id, **kwargs)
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


# --- Driving by hand -------------------------------------------------------------------------------
def interactive(env_id, seed):
    """The PyBullet GUI with one slider per toe centre; each step reads the sliders."""
    env = rollout_env(env_id, render_mode="human").unwrapped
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
        folder_contract.check_writable(args.video, "--video")
    if args.export_policy:
        if Path(args.export_policy).suffix != ".pt":
            raise UsageError(f"--export-policy {args.export_policy}: name the file .pt")
        folder_contract.check_writable(args.export_policy, "--export-policy")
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
    sys.exit(as_command(main))
