"""What figures.py's --summary and --compare print, from run folders' progress.csv: runs
grouped by algorithm (Fig. 5a) or by the setting a sweep changes (Fig. 4), each run's
first step at the top, best and last return, and the statistics over seeds of
docs/results/plan.md (services/stats.py).
"""
import dataclasses
import itertools
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

import algos
from services import folder_contract, stats
from services.cli import UsageError
from services.folder_contract import read_settings


def group_by_algo(run_dirs):
    """Runs grouped by algorithm, and by variant: "sac" (the paper's equations, or other
    changes) apart from "sac (authors' code)" (every field of --preset authors)."""
    groups = defaultdict(list)
    for run_dir in run_dirs:
        settings = read_settings(run_dir)
        groups[algos.variant_label(settings["algo"], settings["config"])].append(run_dir)
    return dict(sorted(groups.items()))


def group_by_setting(run_dirs):
    """Runs grouped by the config fields they differ in, the seed apart (Fig. 4's sweeps).
    The run's length (total_steps) is no setting either: no update reads it, so a run's
    first 4000 steps are the same whether it stops there or at 20K (the plan's Fig. 4 takes
    its default setting from the Fig. 5a runs); --budget cuts them to one length."""
    configs = {}
    for run_dir in run_dirs:
        settings = read_settings(run_dir)
        configs[run_dir] = dict(dataclasses.asdict(settings["config"]), algo=settings["algo"])
    names = sorted({c["algo"] for c in configs.values()})
    if len(names) > 1:
        raise UsageError(f"--fig4 compares runs of one algorithm, not {', '.join(names)}; "
                         "use --fig5a")
    first = next(iter(configs.values()))
    fields = [k for k in first if k not in ("seed", "total_steps")
              and len({json.dumps(c.get(k)) for c in configs.values()}) > 1]
    if not fields:
        raise UsageError("--fig4: the runs differ in nothing but the seed (or their length); use --fig5a")
    groups = defaultdict(list)
    for run_dir, config in sorted(configs.items(), key=lambda kv: [kv[1][k] for k in fields]):
        groups[setting_label(config, fields, names[0])].append(run_dir)
    return dict(groups)


def setting_label(config, fields, algo):
    """"k=v, ..." of the fields a sweep changes. Where the runs differ in fields of --preset
    authors, a run with the whole preset is "authors' code" and the others name only the
    preset's fields they change from the paper's equations, so that a comparison of the
    two forms gets a legend of three words, not two lists of every field the preset sets."""
    authors = algos.ALGOS[algo].authors
    if not any(k in authors for k in fields):
        return ", ".join(f"{k}={config[k]}" for k in fields)
    whole = all(config[k] == v for k, v in authors.items())
    paper = dataclasses.asdict(algos.ALGOS[algo].config())
    named = [k for k in fields if k not in authors or (not whole and config[k] != paper[k])]
    parts = ["authors' code"] * whole + [f"{k}={config[k]}" for k in named]
    return ", ".join(parts) or "paper's equations"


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
            stats = run_stats(folder_contract.read_progress(run_dir), top)
            per_algo[algo].append(stats)
            print(stats_row(Path(run_dir).name, stats, width))
    for algo, rows in per_algo.items():
        firsts = [r[0] for r in rows if r[0] is not None]
        last, share = np.array([r[3] for r in rows]), np.array([r[5] for r in rows])
        print(f"{algo}: reached {top} in {len(firsts)}/{len(rows)} runs"
              + (f" (first at {min(firsts)}-{max(firsts)} steps)" if firsts else "")
              + f"; last return {last.mean():.3f} ± {last.std(ddof=1) if len(last) > 1 else 0:.3f} (sd)"
              + f"; share >= {top}: {share.mean():.2f}")


# --- Verdicts over seeds: --compare -------------------------------------------------------
def comparison_groups(run_dirs):
    """Runs grouped by algorithm and variant, as Fig. 5a; runs of one algorithm and variant
    that differ in a config field (a --sweep), by its value, as Fig. 4."""
    groups = group_by_algo(run_dirs)
    if len(groups) > 1:
        return groups
    try:
        return group_by_setting(run_dirs)
    except UsageError:                     # the runs differ in the seed alone: one group
        return groups


def compare(run_dirs, budget=None, start=None, top=3.0):
    """Per group: each statistic of docs/results/plan.md per seed and its mean with the
    95 % t interval over the seeds; per pair of groups: P(X > Y) with Newcombe's interval
    and the exact test's p, unadjusted. These are the secondary comparisons: the claims'
    tests, adjusted for their number, are `figures.py STUDY --verdicts` (services/claims.py).
    budget: the steps every run is judged on (default: the shortest run's); start: where
    the mean validation return begins (default: a quarter of it).
    Returns each run's values: {run_dir: {"group", "seed", statistic: value}}."""
    members = comparison_groups(run_dirs)
    groups = {name: [folder_contract.read_progress(d) for d in dirs] for name, dirs in members.items()}
    budget = budget or int(min(rows[-1]["step"] for runs in groups.values() for rows in runs))
    start = budget // 4 if start is None else start
    per_run = {name: [stats.run_statistics(rows, budget, start, top) for rows in runs]
               for name, runs in groups.items()}
    print(f"{len(groups)} group(s): " + ", ".join(f"{name} n = {len(runs)}"
                                                 for name, runs in groups.items())
          + f"; every run judged on its first {budget} steps; intervals: 95 % over seeds "
            "(t; Newcombe's for P); p: exact tests, unadjusted (secondary comparisons: the "
            "claims' tests are --verdicts)")
    width = max(len(name) for name in groups)
    for key, title in (("mean", f"mean validation return, steps {start}-{budget}"),
                       ("share", f"share of validations >= {top}, steps up to {budget}")):
        statistic(title, {name: [r[key] for r in runs] for name, runs in per_run.items()}, width)
    distances = distance_of_groups(groups, budget, width)
    print(f"\nfirst step >= {top} (within {budget} steps; never: last; exact Mann-Whitney test)")
    for name, runs in per_run.items():
        firsts = [r["first"] for r in runs]
        reached = [f for f in firsts if math.isfinite(f)]
        print(f"  {name:{width}s}  reached in {len(reached)}/{len(firsts)}"
              + (f", median {np.median(firsts):.0f}" if len(reached) * 2 > len(firsts) else "")
              + "; seeds: " + " ".join(f"{f:.0f}" if math.isfinite(f) else "never" for f in firsts))
    for a, b in itertools.combinations(per_run, 2):
        # Earlier is better: P(first of X < first of Y), "never" later than any step.
        x, y = [-r["first"] for r in per_run[a]], [-r["first"] for r in per_run[b]]
        print(f"  P({a} there before {b}) = {comparison(x, y, stats.rank_test)}")
    return {run_dir: {"group": name, "seed": read_settings(run_dir)["config"].seed,
                      "mean_return": s["mean"], "share_at_top": s["share"],
                      "first_at_top": s["first"],
                      **({"distance_from_median": distances[name][k]} if name in distances else {})}
            for name, dirs in members.items() for k, (run_dir, s) in enumerate(zip(dirs, per_run[name]))}


def comparison(x, y, test=stats.means_test, data=None):
    """P(X > Y) [Newcombe's 95 % interval], and the exact test's two-sided p: of x and y, or
    of data (the distance test takes the runs' curves, not their distances)."""
    low, high = stats.newcombe_interval(x, y)
    return (f"{stats.probability_of_improvement(x, y):.2f} [{low:.2f}, {high:.2f}], "
            f"p = {test(*(data or (x, y))).p:.3g}")


def group_line(name, x, width):
    """A group's mean over its seeds, its t interval (none at n = 1), IQM and every seed."""
    interval = stats.t_interval(x)
    shown = "" if interval is None else "[{:6.3f}, {:6.3f}]".format(*interval)
    return (f"  {name:{width}s}  {np.mean(x):6.3f} {shown:16s}  IQM {stats.iqm(x):6.3f}  seeds: "
            + " ".join(f"{v:.3f}" for v in x))


def statistic(title, values, width):
    """One statistic of --compare: per group its mean over the seeds with its t interval,
    its IQM and every seed's value; per pair P(X > Y) and the exact means test's p."""
    print(f"\n{title}")
    for name, x in values.items():
        print(group_line(name, x, width))
    for a, b in itertools.combinations(values, 2):
        print(f"  P({a} > {b}) = {comparison(values[a], values[b])}")


def compare_goals(goals, episodes):
    """--goals: the goal rate of each group's final policies on each ramp, compared over
    seeds as --compare's statistics. goals: {group: {env id: [goals of each policy]}};
    episodes: {env id: episodes per policy}."""
    print(f"{len(goals)} group(s): " + ", ".join(f"{name} n = {len(next(iter(g.values())))}"
                                                for name, g in goals.items())
          + "; intervals: 95 % over seeds (policies), never over pooled episodes; p: exact "
            "tests, unadjusted")
    width = max(len(name) for name in goals)
    for env_id, n in episodes.items():
        statistic(f"goal rate on {env_id}, {n} episodes per policy",
                  {name: [k / n for k in g[env_id]] for name, g in goals.items()}, width)


def distance_of_groups(groups, budget, width):
    """--compare's reproducibility: each run's mean distance from its group's median curve
    (stats.median_distances), for each group of two or more runs, and per pair P(X > Y)
    and the exact test that recomputes the medians in every split. Returns {group: distances}."""
    curves = {}
    for name, runs in groups.items():
        steps = {tuple(r["step"] for r in rows if r["step"] <= budget) for rows in runs}
        if len(steps) > 1:
            raise UsageError(f"{name}: its runs are not validated at the same steps, so "
                             "their distance from the group's median curve is not defined")
        if len(runs) > 1:
            curves[name] = [[r["eval_return"] for r in rows if r["step"] <= budget]
                            for rows in runs]
    if not curves:
        return {}
    distances = {name: [float(d) for d in stats.median_distances(c)] for name, c in curves.items()}
    print(f"\ndistance from the group's median curve: each run's mean |return - median|, "
          f"validations up to {budget}")
    for name, d in distances.items():
        print(group_line(name, d, width))
    for a, b in itertools.combinations(curves, 2):
        if len(curves[a][0]) == len(curves[b][0]):     # else validated at other steps
            print(f"  P({a} > {b}) = " + comparison(distances[a], distances[b], stats.distance_test,
                                                    (curves[a], curves[b])))
    return distances


def write_per_seed(path, rows):
    """--csv: the values behind --compare and --goals, one row per group and seed, from
    {(group, seed): {column: value}}; "first_at_top" of a run that never got there is
    "never"; a value one of the two did not give is left empty."""
    columns = list(dict.fromkeys(k for row in rows.values() for k in row))
    lines = [",".join(columns)]
    for row in rows.values():
        lines.append(",".join("never" if row.get(c) == math.inf else str(row.get(c, ""))
                              for c in columns))
    folder_contract.write_atomically(path, "\n".join(lines) + "\n")
