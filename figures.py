"""The paper's figures and the summary of training runs, each from real run folders.

    python figures.py RUNS --summary                    # first step at the top, best, last
    python figures.py RUNS --compare                    # statistics over seeds, per pair
    python figures.py STUDY --verdicts                  # the claims' tests (docs/results.md)
    python figures.py POLICIES --goals                  # final policies' goal rates, over seeds
    python figures.py RUNS --compare --goals --csv s.csv  # and their per-seed values
    python figures.py RUNS --fig5a fig5a.png            # learning curves: mean, band (--band)
    python figures.py runs/fig4a/* --fig4 fig4a.png     # one curve per value of a --sweep
    python figures.py RUNS --fig5b fig5b.png            # CoM paths on the varying ramp
    python figures.py RUN_DIR --fig6 fig6               # long ramp: fig6a.png and fig6b.png

RUNS are run folders written by train.py; the curves are grouped by algorithm (and by
variant: the paper's equations or the authors' code). Figs. 5b and 6 roll the final
policies out (evaluate.py's rollouts) and, as --goals, also take policy files (evaluate.py
--export-policy); the summary and the learning curves need run folders, whose progress.csv
they read. Several figures may be drawn by one command. --verdicts reads a study folder
laid out as docs/results/rerun/ (fig5a/, fig4a/, fig4b/, their -authors/ and rollouts/).
"""
import argparse
import os
import sys

from services import numerics

# First of all: how torch, MKL and numpy compute is set before they load (services/numerics.py).
numerics.configure_command(__name__)

import numpy as np

import envs
from algos import variant_label
from envs import baselines
from services import claims, folder_contract, plots
from services.cli import (UsageError, as_command, check_episode_options, env_for, is_laelaps,
                          stoppable)
from services.policies import (GOAL_EPISODES, goals, is_policy_file, load_policy,
                               read_run_or_policy, rollout, rollout_env)
from services.folder_contract import read_settings
from services.summary import (compare, compare_goals, group_by_algo, group_by_setting, summary,
                              write_per_seed)

RH = envs.LEG_NAMES.index("RH")     # the right hind leg of Fig. 6b


# --- Learning curves and the summary: progress.csv -------------------------------------------
# Drawn beside Fig. 5a when it shows DDPG: the authors' own DDPG validation curve, one run on
# their Gazebo ramp pitched 0.2 rad (11.5 degrees, not the paper's 10), read from
# results/upward_reward.svg of mastns/Laelaps2_DDPG (../shared/reference/laelaps-facts.md):
# only its first five points are given as numbers there; after 2500 steps it stays about
# 2.8-3.2. And when it shows SAC past 8K steps, the paper's claim (section 4.3): "Using SAC,
# the robot learned to reach the top of the ramp after 8K steps". And the baselines'
# levels on the validation episodes (envs/baselines.py), when the runs validate on them.
AUTHORS_DDPG = {"authors' DDPG (their figure, 0.2 rad ramp)":
                ((500, 1000, 1500, 2000, 2500), (0.17, 1.33, 1.92, 2.26, 2.99))}
SAC_CLAIM = {"paper: SAC at the top after 8K steps": 8000}


def baseline_levels(settings):
    """The neutral action's and the hand-made feedback's levels, if every run of
    `settings` validates on their episodes: the lines any learning curve is read against."""
    levels = [baselines.validation_levels(s["env"], s["config"].eval_episodes) for s in settings]
    return levels[0] if all(levels) else {}


def fig5a_references(run_dirs, budget=None):
    """What Fig. 5a draws beside these runs: the references that concern their algorithms
    and steps (up to budget), and the baselines' levels if every run validates on their
    episodes."""
    settings = [read_settings(run_dir) for run_dir in run_dirs]
    algorithms = {s["algo"] for s in settings}
    last = max(folder_contract.read_progress(run_dir)[-1]["step"] for run_dir in run_dirs)
    last = min(last, budget or last)
    return {"references": AUTHORS_DDPG if "ddpg" in algorithms else {},
            "marks": SAC_CLAIM if "sac" in algorithms and last >= 8000 else {},
            "levels": baseline_levels(settings)}


def fig4_references(run_dirs, budget=None):
    """What Fig. 4 draws beside its settings' curves: the baselines' levels, as Fig. 5a."""
    return {"levels": baseline_levels([read_settings(run_dir) for run_dir in run_dirs])}


# --- Figs. 5b and 6 and the goal rates: rollouts of the final policies ------------------
def goals_of_groups(sources):
    """--goals: each final policy's goals on the three ramps (GOAL_EPISODES), grouped by
    algorithm and variant, compared over seeds (summary.compare_goals); returns each
    source's goals: {source: {"group", "seed", "goals_ENV": count}}."""
    settings = {source: read_run_or_policy(source) for source in sources}
    groups = {}
    for source, s in settings.items():
        groups.setdefault(variant_label(s["algo"], s["config"]), []).append(source)
    per_source = {source: {"group": name, "seed": settings[source]["config"].seed,
                           **{f"goals_{env_id}": goals(source, env_id, n)
                              for env_id, n in GOAL_EPISODES.items()}}
                  for name, members in sorted(groups.items()) for source in members}
    compare_goals({name: {env_id: [per_source[s][f"goals_{env_id}"] for s in members]
                          for env_id in GOAL_EPISODES}
                   for name, members in sorted(groups.items())}, GOAL_EPISODES)
    return per_source


def fig5b(run_dirs, path, env_id, seed):
    """CoM path of each run's policy on the varying ramp (or another scenario)."""
    env = rollout_env(env_id)
    paths = {}
    policies = [load_policy(run_dir, env_id) for run_dir in run_dirs]   # all checked first
    for policy, settings in policies:
        result, samples = rollout(env, policy, seed)
        label = (f"{settings['algo']} s{settings['config'].seed}"
                 f" ({'top' if result['reached_goal'] else result['ended_by']})")
        paths[label] = samples["com"]
        print(f"{label}: distance {result['distance']:.2f} m, return {result['return']:.3f}")
    scenario = env.unwrapped.scenario
    env.close()
    x = np.linspace(-0.5, scenario.profile()[-1, 0] + 1.0, 300)
    plots.com_paths(paths, path, terrain=(x, np.array([scenario.height(v) for v in x])),
                    title=f"CoM path on {env_id}")


def fig6(run_dir, prefix, env_id, seed):
    """Roll and yaw (Fig. 6a) and the right hind leg's torques (Fig. 6b) on the long ramp."""
    policy, settings = load_policy(run_dir, env_id)
    env = rollout_env(env_id)
    result, samples = rollout(env, policy, seed)
    env.close()
    name = f"{settings['algo']} s{settings['config'].seed} on {env_id}"
    plots.roll_and_yaw(samples["t"], samples["rpy"], f"{prefix}a.png", title=f"Roll and yaw: {name}")
    tau = samples["motor_torques"]
    plots.leg_torques(samples["t"], tau[:, 2 * RH], tau[:, 2 * RH + 1], f"{prefix}b.png",
                      title=f"Right hind leg: {name}")
    print(f"{name}: distance {result['distance']:.2f} m, ended by {result['ended_by']}; "
          f"max |roll| {np.abs(samples['rpy'][:, 0]).max():.3f}, max |yaw| "
          f"{np.abs(samples['rpy'][:, 2]).max():.3f} rad; max |RH torque| "
          f"{np.abs(tau[:, 2 * RH:2 * RH + 2]).max():.1f} Nm")


# --- Command line ------------------------------------------------------------------------------
FIGURES = ("summary", "compare", "goals", "fig4", "fig5a", "fig5b", "fig6")
CURVES = ("summary", "compare", "fig4", "fig5a")   # what needs run folders' progress.csv


def parser():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n", 2)[2])
    p.add_argument("runs", nargs="+", metavar="RUN_DIR",
                   help="run folders written by train.py (Figs. 5b and 6: or policy files)")
    p.add_argument("--summary", action="store_true",
                   help="first step at the top, best and last validation return of RUNS")
    p.add_argument("--compare", action="store_true",
                   help="statistics over seeds per group of RUNS, with t intervals, and per "
                        "pair P(X > Y) and the exact test's unadjusted p (docs/results/plan.md)")
    p.add_argument("--verdicts", action="store_true",
                   help="the claims' tests of the study folder given (docs/results/rerun), "
                        "with Holm-adjusted p and the verdicts (docs/results/plan.md)")
    p.add_argument("--goals", action="store_true",
                   help="goal rates of the final policies of RUNS (or policy files) on the "
                        "three ramps, compared over seeds per group as --compare's statistics")
    p.add_argument("--csv", metavar="FILE",
                   help="--compare, --goals: also write their per-seed values, one row per "
                        "group and seed")
    p.add_argument("--budget", type=int, metavar="STEPS",
                   help="--compare: judge every run on its first STEPS steps (default: the "
                        "shortest run's length); --fig4, --fig5a: draw those steps")
    p.add_argument("--from", dest="start", type=int, metavar="STEP",
                   help="--compare: the mean validation return from STEP on (default: a "
                        "quarter of the budget)")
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
    p.add_argument("--env", help="env id of Figs. 5b and 6 (default: the varying, the long ramp)")
    p.add_argument("--scenario", choices=sorted({s for s, _ in envs.ENV_IDS.values()}),
                   help="a Laelaps scenario instead of --env (e.g. varying, long)")
    p.add_argument("--seed", type=int, default=100, help="episode seed of Figs. 5b and 6")
    p.add_argument("--native", action="store_true",
                   help="compute with this CPU's fastest kernels (default: portable numerics, "
                        "the same on every x86-64 CPU with AVX2; docs/performance.md)")
    return p


def check_args(args):
    """Every check that needs no rollout, before any: UsageError naming the input."""
    if args.verdicts:
        others = [f"--{name}" for name in FIGURES if getattr(args, name)]
        if others or args.csv or len(args.runs) != 1 or not os.path.isdir(args.runs[0]):
            raise UsageError("--verdicts takes one study folder (docs/results/rerun) and no "
                             "other output" + (f", not {' '.join(others)}" if others else ""))
        return
    check_episode_options(args)
    if not any(getattr(args, name) for name in FIGURES):
        raise UsageError("give a figure: " + ", ".join(f"--{name}" for name in (*FIGURES, "verdicts")))
    if args.band and not (args.fig5a or args.fig4):
        raise UsageError("--band is the band of --fig5a or --fig4: give one of them")
    if args.budget is not None and not (args.compare or args.fig4 or args.fig5a):
        raise UsageError("--budget is an option of --compare, --fig4 and --fig5a: give one of them")
    if args.start is not None and not args.compare:
        raise UsageError("--from is an option of --compare: give it")
    for option, value in (("--budget", args.budget), ("--from", args.start)):
        if value is not None and value < (1 if option == "--budget" else 0):
            raise UsageError(f"{option} must be {'positive' if option == '--budget' else 'non-negative'}")
    if args.csv and not (args.compare or args.goals):
        raise UsageError("--csv writes the values of --compare or --goals: give one of them")
    if args.budget and args.start is not None and args.start > args.budget:
        raise UsageError(f"--from {args.start} lies past --budget {args.budget}")
    if args.fig6 and len(args.runs) != 1:
        raise UsageError("--fig6 takes one run folder")
    outputs = [(option, path) for option, path in (
        ("--csv", args.csv), ("--fig4", args.fig4), ("--fig5a", args.fig5a), ("--fig5b", args.fig5b),
        ("--fig6", args.fig6 and f"{args.fig6}a.png"),
        ("--fig6", args.fig6 and f"{args.fig6}b.png")) if path]
    for option, path in outputs:
        folder_contract.check_writable(path, option)
    paths = [os.path.realpath(path) for _, path in outputs]
    if len(set(paths)) < len(paths):
        raise UsageError("two outputs of this command name the same file: "
                         + " and ".join(f"{option} {path}" for (option, path), real
                                        in zip(outputs, paths) if paths.count(real) > 1))
    for default, given in (("Laelaps-VaryingRamp-v0", args.fig5b), ("Laelaps-LongRamp-v0", args.fig6)):
        if given and not is_laelaps(env_for(args, default)):
            raise UsageError(f"{env_for(args, default)!r} is not a Laelaps env: this draws "
                             "Laelaps II")
    for run_dir in args.runs:
        read_run_or_policy(run_dir)
        if any(getattr(args, name) for name in CURVES):
            if is_policy_file(run_dir):
                raise UsageError(f"{run_dir} holds a policy, not a run's validations: the "
                                 "learning curves need run folders")
            folder_contract.read_progress(run_dir)


def main(argv=None):
    args = parser().parse_args(argv)
    return stoppable(lambda: draw(args))


def draw(args):
    """Every figure the command line asks for, checked first (check_args)."""
    check_args(args)
    if args.verdicts:
        rows = claims.verdicts(args.runs[0])
        print(claims.glance_table(rows) + "\n" + claims.verdict_table(rows), end="")
        return
    if args.summary:
        summary(args.runs)
    # The per-seed values, one row per group and seed: a run folder's statistics and its
    # exported policy's goals (or the run folder's own) meet in one row.
    per_seed = {}
    for asked, values_of in ((args.compare, lambda: compare(args.runs, args.budget, args.start)),
                             (args.goals, lambda: goals_of_groups(args.runs))):
        for values in (values_of().values() if asked else ()):
            per_seed.setdefault((values["group"], values["seed"]), {}).update(values)
    if args.csv:
        write_per_seed(args.csv, per_seed)
        print(f"wrote {args.csv}")
    for path, groups, extra in ((args.fig5a, group_by_algo, fig5a_references),
                                (args.fig4, group_by_setting, fig4_references)):
        if path:
            try:
                plots.learning_curves(groups(args.runs), path, band=args.band or "range",
                                      budget=args.budget, **extra(args.runs, args.budget))
            except ValueError as err:       # the runs share no validation step
                raise UsageError(f"{path}: {err}") from None
            print(f"wrote {path}")
    if args.fig5b:
        fig5b(args.runs, args.fig5b, env_for(args, "Laelaps-VaryingRamp-v0"), args.seed)
        print(f"wrote {args.fig5b}")
    if args.fig6:
        fig6(args.runs[0], args.fig6, env_for(args, "Laelaps-LongRamp-v0"), args.seed)
        print(f"wrote {args.fig6}a.png and {args.fig6}b.png")


if __name__ == "__main__":
    sys.exit(as_command(main))
