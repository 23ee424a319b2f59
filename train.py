"""Train DDPG, SAC or PPO on Laelaps II (or any gymnasium env with a Box action space).

    python train.py --algo sac                          # the paper's SAC on the +10° ramp
    python train.py --algo ppo --seeds 0 1 2 --workers 2
    python train.py --algo ddpg sac ppo --seeds 0 1 2 --workers 2 --out runs/fig5a
    python train.py --algo ddpg --set optimizer=adabound --out runs/ddpg-adabound
    python train.py --algo sac --sweep inv_alpha=15,50,150,500,1500 --workers 2 --out runs/fig4a
    python train.py --resume runs/sac-Laelaps-Ramp10-v0-s0
    python train.py --resume runs/fig5a/* --workers 2   # finish a stopped multi-run command
    python train.py --algo ddpg sac ppo --seeds 0 1 2 --ray auto --out runs/fig5a   # a cluster

Each run folder holds config.json (every setting, library versions, git commit),
progress.csv (one row per validation), checkpoint.pt (the latest), and
learning_curve.png. A run folder is never overwritten; Ctrl-C saves a checkpoint and
prints the command that resumes it.
"""
import argparse
import dataclasses
import importlib.util
import itertools
import json
import os
import sys
from pathlib import Path

from services import numerics

# First of all: how torch, MKL and numpy compute is set before they load (services/numerics.py).
numerics.configure_command(__name__)

import gymnasium as gym

import envs  # registers the Laelaps env ids
from services import folder_contract
from services import launch
from algos import ALGOS
from algos.config import check_memory, config_fields
from services.cli import UsageError, as_command, make_env
from services.folder_contract import CONFIG

DEFAULT_ENV = "Laelaps-Ramp10-v0"


# --- Building a config from the command line -------------------------------------------------
def parse_value(name, text, default):
    """Turn the text of --set name=text into the type of the field's default."""
    kind = type(default)
    try:
        if kind is bool:
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.lower() in ("true", "1")
        if kind is tuple:
            return tuple(int(x) for x in text.split(","))
        return kind(text)
    except ValueError:
        expected = {bool: "true or false", tuple: "comma-separated integers, e.g. 500,400",
                    int: "an integer", float: "a number"}.get(kind, f"a {kind.__name__}")
        raise UsageError(f"--set {name}={text}: expected {expected}") from None


def make_config(algo, sets, overrides, preset=None):
    """The algorithm's config from its defaults, the preset's fields (--preset authors),
    --set pairs (which win over the preset's) and the named options."""
    config_class = ALGOS[algo].config
    defaults = {name: default for name, default, _ in config_fields(config_class)}
    values = dict(ALGOS[algo].authors) if preset == "authors" else {}
    for item in sets:
        name, sep, text = item.partition("=")
        if not sep:
            raise UsageError(f"--set {item}: expected field=value")
        if name not in defaults:
            raise UsageError(f"--set {name}: {algo} has no field {name!r}; fields: "
                             + ", ".join(defaults))
        values[name] = parse_value(name, text, defaults[name])
    values.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return config_class(**values)
    except ValueError as err:
        raise UsageError(str(err)) from None


def check_env_id(env_id):
    try:
        spec = gym.spec(env_id)
    except gym.error.Error:
        laelaps = ", ".join(envs.ENV_IDS)
        raise UsageError(f"unknown env id {env_id!r}; Laelaps ids: {laelaps} "
                         "(or any registered gymnasium id with a Box action space)") from None
    env = make_env(spec.id)
    box = isinstance(env.action_space, gym.spaces.Box)
    env.close()
    if not box:
        raise UsageError(f"env {env_id!r} has action space {env.action_space}; a Box is needed")
    return env.observation_space.shape[0], env.action_space.shape[0]


def run_settings(algo, env_id, cfg):
    """Everything config.json records, so that a run can be read and repeated."""
    return {"algo": algo, "env": env_id, "config": dataclasses.asdict(cfg),
            **folder_contract.provenance()}


# --- Command line ----------------------------------------------------------------------------------
def parser():
    fields_help = "\n".join(
        f"  {algo}:\n" + "\n".join(f"    {name} = {default!r}: {doc}"
                                   for name, default, doc in config_fields(cls))
        for algo, (cls, *_) in ALGOS.items())
    presets_help = "\n".join(
        f"  {algo}: " + ", ".join(f"{name}={value}" for name, value in entry.authors.items())
        for algo, entry in ALGOS.items())
    p = argparse.ArgumentParser(
        description="Train DDPG, SAC or PPO on Laelaps II.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="config fields for --set field=value (defaults: the paper's section 4.2):\n"
               + fields_help + "\n\n--preset authors sets (the code the authors ran; "
               "docs/algorithms/):\n" + presets_help)
    p.add_argument("--algo", nargs="+", choices=sorted(ALGOS),
                   help="the algorithm, or several (required unless --resume)")
    p.add_argument("--env", help=f"gymnasium env id (default {DEFAULT_ENV})")
    p.add_argument("--steps", type=int, help="env steps (default: the paper's, 20K; PPO 25K)")
    p.add_argument("--seed", type=int, help="seed of a single run (default 0)")
    p.add_argument("--seeds", type=int, nargs="+", help="several seeds, one run folder each")
    p.add_argument("--workers", type=int,
                   help="parallel processes for several runs on this machine (one torch thread "
                        "each; default 1)")
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="every run one Ray task: on a Ray started here (no ADDRESS), or on a "
                        "cluster (auto, or ray://HOST:10001); the run folders land under --out "
                        "here (docs/cluster.md; needs requirements-ray.txt)")
    p.add_argument("--cpus-per-run", type=int,
                   help="with --ray: CPUs (and torch threads) each run asks for (default 1)")
    p.add_argument("--out", help="run folder (default runs/<algo>-<env>-s<seed>); with --seeds or "
                                 "several --algo, the folder that holds the run folders "
                                 "(default runs)")
    p.add_argument("--device", help="torch device, cpu (default) or cuda")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="set a config field (repeatable); the fields are listed below")
    p.add_argument("--preset", choices=["authors"],
                   help="authors: the algorithm as the authors' code ran it (Lapan's book code, "
                        "their DDPG) instead of the paper's equations; the fields it sets are "
                        "listed below, and --set overrides any of them")
    p.add_argument("--sweep", metavar="FIELD=V1,V2,...",
                   help="one run per value of a config field (paper Fig. 4), named ...-FIELD-V")
    p.add_argument("--tensorboard", action="store_true",
                   help="also write each validation row to RUN/tensorboard/ for TensorBoard "
                        "(needs the optional tensorboard package; progress.csv stays the record)")
    p.add_argument("--native", action="store_true",
                   help="compute with this CPU's fastest kernels: faster, but the numbers then "
                        "hold only on CPUs like this one (default: portable numerics, the same "
                        "on every x86-64 CPU with AVX2; also LAELAPS_NUMERICS=native; "
                        "docs/performance.md)")
    p.add_argument("--resume", metavar="RUN_DIR", nargs="+",
                   help="continue runs from their last checkpoints (with --workers, in parallel); "
                        "a run that never started begins at step 0, a complete one is skipped; "
                        "takes --steps (a longer total) and --workers, nothing else")
    return p


# Everything else is in config.json. (--tensorboard only adds an output.)
RESUME_TAKES = ("resume", "steps", "workers", "algo", "tensorboard", "ray", "cpus_per_run",
                "native")


def check_resume_options(args):
    """A resume continues each run as its config.json records it: an option it cannot
    honour is refused, never ignored."""
    given = [f"--{name}" for name, value in vars(args).items() if name not in RESUME_TAKES
             and value is not None and value is not False and value != []]
    if given:
        raise UsageError(f"--resume continues runs with the settings in their config.json and "
                         f"takes only --steps (a longer total), --workers or --ray: remove "
                         f"{', '.join(given)}, or start a new run")


def sweep_values(sweep, algo):
    """[(run-name suffix, --set item)] of --sweep FIELD=V1,V2,..., or one empty entry."""
    if sweep is None:
        return [("", None)]
    name, sep, texts = sweep.partition("=")
    if not sep or not texts:
        raise UsageError(f"--sweep {sweep}: expected field=value1,value2,...")
    if name == "seed":
        raise UsageError(f"--sweep {sweep}: seeds are not a setting to compare; use --seeds "
                         + " ".join(texts.split(",")))
    defaults = {field: default for field, default, _ in config_fields(ALGOS[algo].config)}
    if isinstance(defaults.get(name), tuple):
        raise UsageError(f"--sweep {name}: a tuple field cannot be swept; use one --set per run")
    values = texts.split(",")
    if len(set(values)) < len(values):
        raise UsageError(f"--sweep {sweep}: a value is given twice")
    return [(f"-{name}-{text}", f"{name}={text}") for text in values]


def seeds_of(args):
    """The seeds to run: --seeds, or --seed, or None (the config's, from --set or its default)."""
    if args.seeds is not None and args.seed is not None:
        raise UsageError("give --seed (one run) or --seeds (several), not both")
    if args.seeds is not None and len(set(args.seeds)) < len(args.seeds):
        raise UsageError(f"--seeds {' '.join(map(str, args.seeds))}: a seed is given twice")
    if (args.seeds is not None or args.seed is not None) and any(
            item.partition("=")[0] == "seed" for item in args.set):
        raise UsageError("give the seed once: --set seed=... or --seed/--seeds")
    return args.seeds or [args.seed]


def check_where(args):
    """--workers (processes here) or --ray (Ray tasks), each with its own settings."""
    if args.workers is not None and args.workers <= 0:
        raise UsageError(f"--workers must be positive, got {args.workers}")
    if args.ray is None:
        if args.cpus_per_run is not None:
            raise UsageError("--cpus-per-run is a setting of --ray")
        return
    if args.workers is not None:
        raise UsageError("give --workers (processes on this machine) or --ray (Ray tasks), "
                         "not both")
    if args.cpus_per_run is not None and args.cpus_per_run <= 0:
        raise UsageError(f"--cpus-per-run must be positive, got {args.cpus_per_run}")
    if (args.cpus_per_run or 1) > 1 and numerics.mode() == "portable":
        raise UsageError(f"--cpus-per-run {args.cpus_per_run}: portable numerics compute on one "
                         "thread, so that a run gives the same numbers everywhere; add --native "
                         "to give each run more")
    if args.tensorboard:
        raise UsageError("--tensorboard writes on the worker's disk, which --ray does not bring "
                         "back; progress.csv holds every row")
    if importlib.util.find_spec("ray") is None:
        raise UsageError("--ray needs the optional ray package: pip install -r "
                         "requirements-ray.txt (or train with --workers)")


def resume_command(args, jobs):
    """The one command that resumes every run of this command where it stopped."""
    where = (f"--ray{'' if args.ray == 'local' else ' ' + args.ray}" if args.ray
             else f"--workers {args.workers or 1}")
    return (f"python train.py --resume {' '.join(str(job[3]) for job in jobs)} {where}"
            f"{launch.native_flag()}")


def plan(args):
    """Check everything and return (jobs, settings of the new runs to write); raises
    UsageError before anything is written."""
    if args.native and numerics.mode() != "native":
        raise UsageError(numerics.TOO_LATE)
    check_where(args)
    if args.steps is not None and args.steps <= 0:
        raise UsageError(f"--steps must be positive, got {args.steps}")
    if args.tensorboard and importlib.util.find_spec("tensorboard") is None:
        raise UsageError("--tensorboard needs the optional tensorboard package: pip install "
                         "tensorboard (or train without it: progress.csv is the record)")
    if args.resume:
        check_resume_options(args)
        if len(set(map(os.path.realpath, args.resume))) < len(args.resume):
            raise UsageError("--resume: a run folder is given twice")
        planned = [p for run_dir in args.resume
                   if (p := folder_contract.resume_job(Path(run_dir), args.algo, args.steps)) is not None]
        return [job for job, _ in planned], {job[3]: settings for job, settings in planned}

    if args.algo is None:
        raise UsageError("--algo is required: one of " + ", ".join(sorted(ALGOS)))
    if len(set(args.algo)) < len(args.algo):
        raise UsageError(f"--algo {' '.join(args.algo)}: an algorithm is given twice")
    env_id = args.env or DEFAULT_ENV
    dims = check_env_id(env_id)
    seeds = seeds_of(args)
    several = len(args.algo) > 1 or args.seeds is not None or args.sweep is not None
    if (args.set or args.sweep) and len(args.algo) > 1:
        raise UsageError("--set and --sweep apply to one algorithm's config: give a single --algo")
    jobs, settings = [], {}
    for algo in args.algo:
        for seed, (suffix, item) in itertools.product(seeds, sweep_values(args.sweep, algo)):
            cfg = make_config(algo, args.set + ([item] if item else []),
                              {"total_steps": args.steps, "seed": seed, "device": args.device},
                              args.preset)
            try:
                check_memory(cfg, *dims)
            except ValueError as err:
                raise UsageError(f"{algo}: {err}") from None
            name = f"{algo}{'-' + args.preset if args.preset else ''}-{env_id}-s{cfg.seed}{suffix}"
            run_dir = Path(args.out or "runs") / name if several else Path(args.out or Path("runs") / name)
            folder_contract.check_new_folder(run_dir)
            jobs.append((algo, env_id, cfg, run_dir, False))
            settings[run_dir] = run_settings(algo, env_id, cfg)
    return jobs, settings


def main(argv=None):
    args = parser().parse_args(argv)
    try:
        jobs, settings = plan(args)
        # Nothing is written before this line. A resume records a longer --steps; new runs'
        # folders are made, or none is (on a failure).
        texts = {run_dir / CONFIG: json.dumps(s, indent=2) for run_dir, s in settings.items()}
        if args.resume:
            for path, text in texts.items():
                folder_contract.write_atomically(path, text)
        else:
            folder_contract.make_folders(texts)
    except UsageError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if jobs and (note := numerics.bits_note()):
        print(note, file=sys.stderr)
    if args.ray and jobs:
        from services import cluster               # imports ray: only here
        return cluster.run_all(jobs, args.ray, args.cpus_per_run or 1, resume_command(args, jobs))
    if len(jobs) == 1:
        # The live line only on a terminal: with either stream sent to a file (a log,
        # nohup, a cluster job), one plain line per validation.
        interactive = sys.stderr.isatty() and sys.stdout.isatty()
        return launch.run(*jobs[0], interactive=interactive, tensorboard=args.tensorboard)
    return launch.run_many(jobs, args.workers or 1, args.tensorboard, resume_command(args, jobs))


if __name__ == "__main__":
    sys.exit(as_command(main))
