"""The paper's claims as the plan's primary family: one statistic and one test per claim
and form, 14 in all, adjusted for their number (docs/results/plan.md, the addendum of
2026-12-22). What `figures.py STUDY --verdicts` prints, from a study folder laid out as
docs/results/rerun/: fig5a/, fig4a/, fig4b/ (and -authors/), rollouts/NAME.txt.
"""
import re
from pathlib import Path
from typing import NamedTuple

from services import folder_contract, stats
from services.cli import UsageError
from services.summary import group_by_algo, group_by_setting

FORMS = {"paper's equations": "", "authors' code": "-authors"}
TOP = 3.0                           # "at the top": a validation return of at least 3.0
FIG5A = 20_000                      # steps every Fig. 5a run is judged on (PPO trains 25K)
FIG4 = (4000, 1000)                 # Fig. 4: steps, and the mean return from this step on
BEFORE_19K, FROM_19K = (5000, 18_500), (19_000, 20_000)
# δ: about what one more of the ten validation episodes at the goal adds to a validation
# return (a goal gives about 3.2, a fall near it about 2.2: a tenth of the difference).
DELTA = 0.1
VARYING = "Laelaps-VaryingRamp-v0"
DEFAULT = {"fig4a": ("sac", "150"), "fig4b": ("ddpg", "adam")}   # the setting Fig. 5a shares
# The seeds per group at which the plan reads each verdict: Fig. 5a's 10 (its addendum of
# 2026-12-22), Fig. 4's 5; before that a verdict is printed as "so far".
PLANNED = {"fig5a": 10, "fig4": 5}


class Primary(NamedTuple):
    """One test of the family: what it compares, its n, the tests it joins and their p."""
    claim: str
    form: str
    statistic: str
    test: str
    n: str
    comparisons: list               # [(text, goes the claim's way, p)]
    p: float
    claims_way: bool
    final: bool                     # every group has the seeds the plan reads it at


# --- A study folder's groups ------------------------------------------------------------------
def short(label):
    """"sac (authors' code)" → "sac"; "inv_alpha=15.0" → "15"; "optimizer=sgd" → "sgd"."""
    return label.split()[0].split("=")[-1].removesuffix(".0")


def experiment(study, name):
    """The run folders of one experiment of the study (fig5a, fig4a-authors, ...)."""
    folder = Path(study) / name
    if not folder.is_dir():
        raise UsageError(f"{study} is no study folder: it has no {name}/ (docs/results/rerun/ "
                         "is one)")
    return sorted(folder.iterdir())


def fig5a_runs(study, form):
    return {short(label): runs for label, runs in group_by_algo(experiment(study, f"fig5a{form}")).items()}


def fig4_runs(study, name, form):
    """Fig. 4's groups by setting; its default setting (1/α = 150, Adam) is the first 4000
    steps of the same form's Fig. 5a runs of the seeds the other settings have."""
    swept = experiment(study, f"{name}{form}")
    seeds = {folder_contract.read_settings(run)["config"].seed for run in swept}
    algo, _ = DEFAULT[name]
    shared = [run for run in fig5a_runs(study, form)[algo]
              if folder_contract.read_settings(run)["config"].seed in seeds]
    return {short(label): runs for label, runs in group_by_setting(swept + shared).items()}


def policy_name(run):
    """A Fig. 5a run's name in policies/ and rollouts/: sac-authors-Laelaps-Ramp10-v0-s5 → sac-authors-s5."""
    return re.sub(r"-Laelaps-[A-Za-z0-9]+-v\d+", "", Path(run).name)


def rollout_goals(text):
    """{env id: (episodes, goals)} of a rollouts file (evaluate.py's output, one ramp after another)."""
    return {env_id: (int(n), int(k)) for env_id, n, k in re.findall(
        r"^(Laelaps-\S+): (\d+) episode\(s\)\n.*?reached the goal (\d+)/", text, re.S | re.M)}


def goal_rate(study, run, env_id):
    n, k = rollout_goals((Path(study) / "rollouts" / f"{policy_name(run)}.txt").read_text())[env_id]
    return k / n


def curves(runs, budget):
    return [[r["eval_return"] for r in folder_contract.read_progress(run) if r["step"] <= budget]
            for run in runs]


def sizes(groups):
    counts = {len(runs) for runs in groups.values()}
    return (f"{counts.pop()} per group" if len(counts) == 1
            else ", ".join(f"{name} {len(runs)}" for name, runs in groups.items()))


# --- The seven claims, each in both forms ------------------------------------------------------
def against_each(values, first, others, test, way, of=""):
    """first against each of others: [(text, goes the claim's way, p)]; of: what the
    difference is a difference of, when not of the means ("mean rank")."""
    out = []
    for other in others:
        difference, p = test(values[first], values[other])
        out.append((f"{of + ' ' if of else ''}{first} − {other} {difference:+.3f}, p = {p:.2g}",
                    way(difference), p))
    return out


def per_run(groups, value):
    return {name: [value(run) for run in runs] for name, runs in groups.items()}


def planned(groups, experiment):
    return all(len(runs) >= PLANNED[experiment] for runs in groups.values())


def fig5a_claims(study, form):
    groups = fig5a_runs(study, form)
    rows = {name: [folder_contract.read_progress(run) for run in runs] for name, runs in groups.items()}
    n, final = sizes(groups), planned(groups, "fig5a")
    summed = {k: [stats.run_statistics(r, FIG5A, 0, TOP) for r in v] for k, v in rows.items()}
    first = {k: [s["first"] for s in v] for k, v in summed.items()}
    share = {k: [s["share"] for s in v] for k, v in summed.items()}
    early = {k: [stats.window_mean(r, *BEFORE_19K) for r in v] for k, v in rows.items()}
    late = {k: [stats.window_mean(r, *FROM_19K) for r in v] for k, v in rows.items()}
    distance = {k: curves(v, FIG5A) for k, v in groups.items()}
    varying = per_run(groups, lambda run: goal_rate(study, run, VARYING))
    earlier, above = (lambda d: d < 0), (lambda d: d > 0)
    return [
        ("SAC is the most sample-efficient (at the top after 8K steps)",
         "first step at 3.0 (never: censored, last)", "exact Mann-Whitney, SAC earlier", (n, final),
         against_each(first, "sac", ("ddpg", "ppo"), stats.rank_test, earlier, "mean rank")),
        ("SAC is the most stable", "share of validations at 3.0", "exact means, SAC above", (n, final),
         against_each(share, "sac", ("ddpg", "ppo"), stats.means_test, above)),
        ("PPO reaches DDPG's level only after about 19K steps",
         "mean return, steps 5000-18,500; 19,000-20,000",
         f"exact means: PPO below DDPG; then not below by more than δ = {DELTA}", (n, final),
         against_each(early, "ddpg", ("ppo",), stats.means_test, above)
         + against_each({"ppo + δ": [v + DELTA for v in late["ppo"]], "ddpg": late["ddpg"]},
                        "ppo + δ", ("ddpg",), stats.means_test, above)),
        ("DDPG suffers the most from reproducibility",
         "distance from the group's median curve", "exact means (medians per split), DDPG above",
         (n, final), against_each(distance, "ddpg", ("sac", "ppo"), stats.distance_test, above)),
        ("only SAC reaches the top of the varying ramp (Fig. 5b)", "goal rate, varying ramp",
         "exact means, SAC above", (n, final),
         against_each(varying, "sac", ("ddpg", "ppo"), stats.means_test, above)),
    ]


def fig4_claims(study, form):
    budget, start = FIG4
    mean = {}
    for name in ("fig4a", "fig4b"):
        groups = fig4_runs(study, name, form)
        mean[name] = ((sizes(groups), planned(groups, "fig4")), {
            setting: [stats.run_statistics(folder_contract.read_progress(run), budget, start, TOP)["mean"]
                      for run in runs] for setting, runs in groups.items()})
    (n_a, alpha), (n_b, optimizer) = mean["fig4a"], mean["fig4b"]
    f = stats.f_test(list(alpha.values()))
    order = stats.order_test([optimizer[k] for k in ("adam", "adabound", "sgd")])
    return [
        ("SAC is mainly sensitive to α (Fig. 4a)", "mean return, steps 1000-4000",
         "permutation one-way F across the five 1/α", n_a,
         [(f"F = {f.difference:.2f}, p = {f.p:.2g}", True, f.p)]),
        ("DDPG: Adam first, AdaBound a bit slower, SGD third (Fig. 4b)",
         "mean return, steps 1000-4000", "permutation Jonckheere-Terpstra, Adam > AdaBound > SGD",
         n_b, [(f"J − E[J] = {order.difference:+.1f}, p = {order.p:.2g}", order.difference > 0,
                order.p)]),
    ]


def family(study):
    """The 14 primary tests of a study folder, claim by claim, each claim in both forms."""
    tests = {}
    for form, suffix in FORMS.items():
        for claim, statistic, test, (n, final), comparisons in (fig5a_claims(study, suffix)
                                                                + fig4_claims(study, suffix)):
            p, way = stats.intersection_union([(w, p) for _, w, p in comparisons])
            tests.setdefault(claim, []).append(
                Primary(claim, form, statistic, test, n, comparisons, p, way, final))
    return [test for claim in tests.values() for test in claim]


def verdicts(study):
    """[(test, Holm-adjusted p, Benjamini-Hochberg's adjusted p, the verdict)] of the family."""
    tests = family(study)
    holm = stats.holm([t.p for t in tests])
    bh = stats.benjamini_hochberg([t.p for t in tests])
    return [(t, h, b, ("" if t.final else "so far: ")
             + stats.ruling(h, t.claims_way, t.n.removesuffix(" per group")))
            for t, h, b in zip(tests, holm, bh)]


def verdict_table(rows):
    """The family as a table, from verdicts(): raw and Holm-adjusted p, the verdict, and
    BH's p beside."""
    lines = ["| paper's claim | form | n | statistic | test | comparisons | p | Holm p | BH p "
             "| verdict |", "|---|---|---|---|---|---|---|---|---|---|"]
    previous = None
    for t, holm, bh, said in rows:
        lines.append(f"| {t.claim if t.claim != previous else ''} | {t.form} | {t.n} | "
                     f"{t.statistic} | {t.test} | {'; '.join(text for text, _, _ in t.comparisons)} "
                     f"| {t.p:.2g} | {holm:.2g} | {bh:.2g} | {said} |")
        previous = t.claim
    return "\n".join(lines) + "\n"


def glance_table(rows):
    """Each claim's verdict in each form, one row per claim, from verdicts()."""
    said = {(t.claim, t.form): verdict for t, _, _, verdict in rows}
    lines = ["| paper's claim | " + " | ".join(FORMS) + " |", "|---" * (len(FORMS) + 1) + "|"]
    for claim in dict.fromkeys(claim for claim, _ in said):
        lines.append(f"| {claim} | " + " | ".join(said[(claim, form)] for form in FORMS) + " |")
    return "\n".join(lines) + "\n"
