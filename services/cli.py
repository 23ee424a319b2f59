"""What the three commands share as command lines: bad input as one line and exit status 2,
Ctrl-C and SIGTERM as one line, no traceback for anything a user can hand them, and the env
ids they take (--env, --scenario).
"""
import os
import signal
import sys

import gymnasium as gym

import envs
from algos.training_run import STOP_SIGNALS
from services import numerics

DEBUG = "LAELAPS_DEBUG"           # =1: an unexpected error shows its traceback


class UsageError(Exception):
    """Bad input, found before any work starts: printed as one line, exit status 2."""


def as_command(main):
    """main()'s exit status, as the commands run it: no input reaches the user as a
    traceback. An exception that still escapes is a bug, printed as one line that names
    it, exit status 1."""
    try:
        return main()
    except Exception as err:
        if os.environ.get(DEBUG):
            raise
        print(f"error: unexpected {type(err).__name__}: {' '.join(str(err).split())[:300]}; "
              f"this is a bug, please report it with the command ({DEBUG}=1 shows where it "
              "happened)", file=sys.stderr)
        return 1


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


# --- Env ids ---------------------------------------------------------------------------------------
def make_env(env_id, **kwargs):
    """gym.make of an env id that a user or a run folder names; UsageError, naming why, for
    an env this machine cannot make (a package it needs is missing, no display for a
    window)."""
    try:
        return gym.make(env_id, **kwargs)
    except gym.error.DependencyNotInstalled as err:
        raise UsageError(f"env {env_id!r} cannot be made here: "
                         + " ".join(str(err).split())) from None
    except RuntimeError as err:          # robot.sim: "the PyBullet window needs a display"
        raise UsageError(str(err)) from None


def is_laelaps(env_id):
    return env_id in envs.ENV_IDS


def env_for(args, default):
    """The env id that --scenario or --env names, else `default`; UsageError if unknown."""
    if args.scenario:
        return next(i for i, (s, _) in envs.ENV_IDS.items() if s == args.scenario)
    env_id = args.env or default
    try:
        gym.spec(env_id)
    except gym.error.Error:
        raise UsageError(f"unknown env id {env_id!r}; Laelaps ids: {', '.join(envs.ENV_IDS)}") from None
    return env_id


def check_episode_options(args):
    """The options evaluate.py and figures.py share: --native, --seed, --env/--scenario."""
    if args.native and numerics.mode() != "native":
        raise UsageError(numerics.TOO_LATE)
    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    if args.env and args.scenario:
        raise UsageError("give --env or --scenario, not both")
