"""Every number that the labs' answers pages quote is what the labs' commands give.

An answers page explains the runs a student has just made, so each of its numbers has a
source: a column of a run's progress.csv at a step, a rollout of a policy, a benchmark, a
worked example, a formula. Below, each page has a ledger, {the number as the page prints
it: where it comes from}, and the test reads every decimal of the page and every whole
number past 10 (its code blocks left out) and asks that each is in the ledger and that its
source, rounded as printed, gives it. What a page takes as given rather than measures (a
seed, a budget, a step named by a command, a year) is listed apart, in GIVEN, with why;
whole numbers up to 10 (equations, tasks, rows, "2 of 3") are left to the tables' checks.
A number that the page changes, or one it adds without a source, fails here, named. The
tables of the same runs are checked cell by cell: labs 4, 5 and 6's "What you should see",
lab 8's episodes of the short SAC and the neutral action (and its sentences on the --fig6
episode and on task 5's), and the goals of answers 08's new slope (lab 7's table:
tests/test_results.py).

The labs' runs are kept, so the sources cost seconds, not trainings:
  - a 3000-step SAC or DDPG and a 5000-step PPO of seed 0 train exactly as the first
    steps of the study's runs of the same seed and settings (docs/results/rerun/: Fig.
    5a's, and Fig. 4a's for 1/α = 15), checked here row for row against the lab's own;
  - the lab runs that the study has not (lab 4's σ = 0.05, lab 5's fixed σ, lab 6's
    ε = 0.05), and the final policies of lab 5's (and lab 8's) two 3000-step SACs, under
    docs/labs/runs/;
  - the study's final policies and their rollouts, docs/results/rerun/.
`python -m benchmarks.check_kept_runs docs/labs/runs/lab*` retrains the kept lab runs from
their config.json and compares their first 1000 steps.
"""
import functools
import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats as scipy_stats

from algos.ddpg import DDPGConfig
from algos.ppo import PPOConfig
from algos.sac import SACConfig
from algos.training_run import VALIDATION_SEED
from benchmarks.bench_gaits import CANDIDATES, evaluate
from benchmarks.bench_planner import TICKS_PER_STEP
from envs import ENV_IDS, terrain
from envs.baselines import LEFT_Y, RIGHT_Y, YAW_GAIN, neutral, yaw_feedback
from envs.gait import TROT
from envs.laelaps_env import MAX_LATERAL, reward_terms
from envs.terrain import SCENARIOS
from planner import toe_position
from robot.kinematics import leg_ik
from robot.motor import MAX_SPEED, MAX_TORQUE, SPEED_TAPER, limit_torque
from robot.sim import DEFAULT_PHYSICS_DT
from robot.params import LEG_NAMES
from services import plots, stats
from services.claims import rollout_goals
from services.folder_contract import read_progress
from services.policies import load_policy, rollout, rollout_env
from tests.test_lab_builds import STEER_SEEDS
from tests.test_lab_exercises import diffs
from tests.test_planner import GAIT            # the gait of lab 1's checks

ROOT = Path(__file__).resolve().parents[1]
ANSWERS = ROOT / "docs" / "labs" / "answers"
LAB_RUNS = ROOT / "docs" / "labs" / "runs"
RERUN = ROOT / "docs" / "results" / "rerun"
# A decimal as a page prints it: "−8.04" (with the minus sign), "0.9" in "0.9-1.0".
DECIMAL = re.compile(r"(?<![\d.])[−-]?\d+\.\d+")
# A whole number: "676", "−50", "10,000" (in "10,000-10,009" both), not the 146 of "146K",
# the 2 of "2θ" or the digits of a decimal.
WHOLE = re.compile(r"(?<![\w.,−])−?\d+(?:,\d{3})*(?!\w|[.,]\d)")


def quoted(page):
    return numbers((ANSWERS / f"{page}.md").read_text())


def numbers(text):
    """The decimals and the whole numbers past 10 of a page in order, each once, its code
    blocks left out."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    wholes = [n for n in WHOLE.findall(text) if abs(int(n.replace(",", "").replace("−", "-"))) > 10]
    return list(dict.fromkeys(DECIMAL.findall(text) + wholes))


def agrees(printed, value):
    """Whether value (or each of a tuple of values), rounded to printed's decimals, prints
    as printed."""
    if isinstance(value, tuple):
        return all(agrees(printed, each) for each in value)
    if "." not in printed:                                  # a whole number, maybe "10,000"
        return f"{round(value):{',' if ',' in printed else ''}}".replace("-", "−") == printed
    decimals = len(printed.split(".")[1])
    return f"{value:.{decimals}f}".replace("-", "−") == printed.replace("-", "−")


class Run:
    """A kept run's progress.csv up to a step: a column at a step, or over a span of steps."""

    def __init__(self, folder, last=math.inf):
        self.rows = [row for row in read_progress(folder) if row["step"] <= last]

    def at(self, column, step):
        return next(row[column] for row in self.rows if row["step"] == step)

    def over(self, column, first=0, last=math.inf):
        return [row[column] for row in self.rows if first <= row["step"] <= last]


# The lab runs that are the first steps of a kept run of the study, and how many steps.
STUDY = {"lab4-ddpg": ("fig5a/ddpg-Laelaps-Ramp10-v0-s0", 3000),
         "lab5-a150": ("fig5a/sac-Laelaps-Ramp10-v0-s0", 3000),
         "lab5-a15": ("fig4a/sac-Laelaps-Ramp10-v0-s0-inv_alpha-15", 3000),
         "lab5-authors": ("fig5a-authors/sac-authors-Laelaps-Ramp10-v0-s0", 3000),
         "lab6-ppo": ("fig5a/ppo-Laelaps-Ramp10-v0-s0", 5000)}


@functools.cache
def run(name):
    """The runs of labs 4-8, as their commands name them (runs/NAME)."""
    if name in STUDY:
        folder, steps = STUDY[name]
        return Run(RERUN / folder, last=steps)
    return Run(LAB_RUNS / name)


# --- Answers 01: toe trajectories ----------------------------------------------------------------
def ledger_01():
    t = np.arange(0, TROT.T_traj, 0.025)            # task 1's command: ten rows of (x, y)
    rows = np.stack(toe_position(t, 0.0, -0.535, TROT), 1)
    lift_off = GAIT.b * math.pi / GAIT.T_swing      # |dy/dt| if θ fell at a constant rate
    env = gym.make("Laelaps-Ramp10-v0")
    ticks = env.unwrapped.n_ticks                   # of a 1 s step at the 2.5 ms physics step
    env.close()
    return {"1000": TICKS_PER_STEP, "400": ticks,
            "0.1": TROT.T_swing, "−0.535": rows[4, 1], "−0.485": rows[2, 1],
            "1.57": TROT.b * math.pi / TROT.T_swing, "2.5": DEFAULT_PHYSICS_DT * 1000,
            "0.06": GAIT.b, "1.88": lift_off, "−1.88": -lift_off, "0.16": 4 * TROT.a}


# --- Answers 02: leg IK, the parallelogram and PID ----------------------------------------------
def ledger_02():
    theta_hip, theta_knee = leg_ik(0.0, -0.58)     # task 1: the toe straight below the hip
    # Task 5, `python -m benchmarks.bench_gaits`: each candidate's speed / v and drift.
    measured = {gait: evaluate(gait) for gait in CANDIDATES}
    share = {gait: speed / gait.v for gait, (speed, _, _, _) in measured.items()}
    drift = {gait: d for gait, (_, _, d, _) in measured.items()}
    authors, widest = CANDIDATES[-1], max(CANDIDATES, key=lambda g: g.T_stance + g.T_swing)
    tapered = limit_torque(np.full(8, MAX_TORQUE), 0.95 * MAX_SPEED)[0]   # task 3: at 95 % speed
    assert max(share, key=share.get) == authors and max(drift, key=drift.get) == widest
    return {"−0.31": -theta_hip, "0.22": -theta_knee,        # the authors' x points backwards
            "0.95": 0.95, "0.1": SPEED_TAPER,
            "0.5": tapered / MAX_TORQUE, "50": MAX_TORQUE, "−50": -MAX_TORQUE,
            # Driving torque tapered at 95 % of the speed limit; the Break it tapers braking
            # torque the same way.
            "25": tapered, "−25": -tapered,
            "0.105": (authors.T_stance, authors.T_swing), "0.03": authors.a, "0.06": authors.b,
            "0.93": share[authors], "0.90": share[TROT],
            "0.2": (widest.T_stance, widest.T_swing), "0.24": drift[widest]}


# --- Answers 03: the env by hand -----------------------------------------------------------------
def ledger_03():
    def reward(com, variant="paper"):                  # a step from the centre line's (0, 0)
        return sum(reward_terms((*com, 0.0), (0.0, 0.0, 0.0), variant=variant))
    # The Break it: the neutral trot's goal episode (seed 101) paid, at every step, for the
    # whole way from the start, reward_terms(com_t, com_0), instead of for its step.
    env, coms = rollout_env("Laelaps-Ramp10-v0"), []
    summary, _ = rollout(env, neutral, 101, recorder=lambda info: coms.append(info["com"]))
    start = env.unwrapped.com_start
    env.close()
    assert summary["reached_goal"]
    limit = ENV_IDS["Laelaps-Ramp10-v0"][1]
    # Task 4: the answer key's law is yaw_feedback, on the check's episodes.
    feedback = sum(watched(yaw_feedback, "Laelaps-Ramp10-v0", seed)[2]["reached_goal"]
                   for seed in STEER_SEEDS)
    return {"30": limit, "60": limit * reward((2.0, 0.0)),     # 2 m up, paid at every step
            "18": feedback, "25": YAW_GAIN,
            "851": env_md(r"of (\d+) constants\s+searched"),
            "64": env_md(r"^\| Ramp10 \| best constant \(shared\) \|.*?\| (\d+)/100"),
            "57": env_md(r"^\| Ramp10 \| neutral \|.*?\| (\d+)/100"),
            "88": env_md(r"^\| Ramp10 \| hand-made feedback \|.*?\| \*\*(\d+)/100"),
            "0.2": (MAX_LATERAL, -reward_terms((0.0, 0.1, 0.0), (0.0, 0.0, 0.0))[1]),
            "3.2": SCENARIOS["ramp10"].goal_distance,
            "−0.1": (-0.1, reward((0.1, 0.1)), reward((0.1, -0.1), "authors")),
            "0.1": 0.1, "0.3": reward((0.1, -0.1)),
            "14.87": sum(sum(reward_terms(com, start)) for com in coms),
            "3.04": summary["return"], "0.04": 1 / YAW_GAIN}


# --- Answers 04: DDPG and OU noise ---------------------------------------------------------------
def ledger_04():
    paper, quiet = run("lab4-ddpg"), run("lab4-ddpg-quiet")
    study = [Run(folder) for folder in sorted((RERUN / "fig5a").glob("ddpg-*"))]
    cfg = DDPGConfig()
    theta, sigma, dt = cfg.ou_theta, cfg.ou_sigma, cfg.ou_dt
    return {
        "0.31": paper.at("q_mean", 500), "0.98": paper.at("q_mean", 3000),
        "4.4": 3000 / paper.at("episodes", 3000),
        "3.2": SCENARIOS["ramp10"].goal_distance,
        "2.15": paper.at("q_max", 3000), "3.56": paper.at("train_return_max", 3000),
        "6.3": min(s.rows[-1]["q_mean"] for s in study),
        "32.4": max(s.rows[-1]["q_mean"] for s in study),
        "3.70": max(max(s.over("train_return_max")) for s in study),
        "0.05": 0.05,                                      # the quiet run's σ
        "1.86": min(quiet.over("eval_return")), "2.92": max(quiet.over("eval_return")),
        "0.45": min(paper.over("eval_return")), "2.67": max(paper.over("eval_return")),
        "2.85": neutral_validation(),
        "2.1": min(quiet.over("train_return")), "2.5": max(quiet.over("train_return")),
        "0.9": min(paper.over("train_return")), "2.2": max(paper.over("train_return")),
        "0.2": sigma, "0.22": paper.at("saturation", 1000),
        # Question 4: the OU process's stationary sd, σ / √(2θ − θ² dt).
        "0.3": 2 * theta, "0.0225": theta ** 2 * dt, "0.15": theta,
        "0.38": sigma / math.sqrt(2 * theta - theta ** 2 * dt),
        "1.04": quiet.at("q_mean", 3000), "0.07": paper.at("saturation", 3000),
        "676": paper.at("episodes", 3000), "402": quiet.at("episodes", 3000),
        "30": ENV_IDS["Laelaps-Ramp10-v0"][1],
        "2.0": min(paper.over("eval_length")), "8.6": max(paper.over("eval_length")),
    }


# --- Answers 05: SAC and the entropy parameter (3000 steps) --------------------------------------
def ledger_05():
    a150, a15, fixed, authors = (run(n) for n in ("lab5-a150", "lab5-a15", "lab5-fixed",
                                                  "lab5-authors"))
    return {
        "0.40": a150.at("entropy", 500), "−8.0": a150.at("entropy", 3000),
        "−1.39": a150.at("log_std", 3000),
        "0.9": min(a150.over("mu_abs", 1000)), "1.0": max(a150.over("mu_abs", 1000)),
        "3.9": a15.at("entropy", 3000), "3.88": a15.at("entropy", 3000),
        "−0.39": a15.at("log_std", 3000), "0.35": a15.at("mu_abs", 3000),
        "2.89": min(a15.over("eval_return")), "3.20": max(a15.over("eval_return")),
        "2.85": neutral_validation(),
        "1.00": min(a150.over("eval_return")), "3.18": max(a150.over("eval_return")),
        "2.96": a150.at("eval_return", 2500), "1.70": a150.at("eval_return", 3000),
        "1.63": min(a15.over("train_return", 1000)), "1.85": max(a15.over("train_return", 1000)),
        "1.43": min(a150.over("train_return", 1000)),
        "2.36": max(a150.over("train_return", 1000)),
        "1.81": a15.at("train_return", 3000),
        # Question 4: the tanh correction log(1 − tanh²(u)) at u = 3, per dimension.
        "0.99505": math.tanh(3), "−4.62": math.log(1 - math.tanh(3) ** 2),
        "4.62": -math.log(1 - math.tanh(3) ** 2),
        "0.00": fixed.at("log_std", 3000), "−1.08": fixed.at("entropy", 500),
        "−1.89": fixed.at("entropy", 3000), "1.08": fixed.at("mu_abs", 3000),
        # The entropy of N(tanh μ, 1) in 8 dimensions, and α times it at 1/α = 150.
        "11.35": 8 * 0.5 * math.log(2 * math.pi * math.e),
        "0.076": 8 * 0.5 * math.log(2 * math.pi * math.e) / 150,
        "1.52": authors.at("eval_return", 3000), "1.17": authors.at("eval_return", 2000),
        "1.47": authors.at("mu_abs", 3000),
        # The squash break's check draws its samples at μ = 2 (tests/test_sac.py).
        "0.96": math.tanh(2),
        "150": SACConfig().inv_alpha, "1078": authors.at("episodes", 3000),
    }


# --- Answers 06: PPO and sample efficiency (5000 steps) ------------------------------------------
def advantages(bootstrap, carry):
    """GAE on the worked example of tests/test_ppo.py (γ = λ = 0.5): δ bootstraps where
    bootstrap is 1, Â carries over from the next step where carry is 1."""
    r, v = np.array([1.0, 2.0, 0.0, 1.0, 3.0]), np.array([0.5, 1.0, 0.0, 2.0, 1.0])
    v_next, g = np.array([1.0, 9.0, 2.0, 4.0, 2.0]), 0.5
    delta, adv, running = r + g * v_next * np.array(bootstrap) - v, np.zeros(5), 0.0
    for t in reversed(range(5)):
        running = delta[t] + g * 0.5 * carry[t] * running
        adv[t] = running
    return adv


def ledger_06():
    ppo, eps005 = run("lab6-ppo"), run("lab6-ppo-eps005")
    not_terminated, not_ended = [1, 0, 1, 1, 1], [1, 0, 1, 0, 1]
    right = advantages(not_terminated, not_ended)
    across_ends = advantages(not_terminated, [1] * 5)      # (1 − ended) dropped from Â
    no_bootstrap = advantages(not_ended, not_ended)        # (1 − ended) in δ
    assert right[3] == right[1] == 1.0
    # Question 2: PPO's gradient steps in 5000 steps, SAC's in 3000, and each one's samples.
    cfg, sac = PPOConfig(), SACConfig()
    updates, per_update = 5000 // cfg.rollout_steps, cfg.epochs * cfg.rollout_steps // cfg.minibatch_size
    sac_steps = 3000 - sac.update_after
    assert len(ppo.rows) == 10 and ppo.rows[-1]["step"] == 5000
    return {
        "19": updates, "256": cfg.rollout_steps, "136": 5000 - updates * cfg.rollout_steps,
        "30": cfg.epochs, "64": cfg.minibatch_size, "120": per_update,
        "2280": updates * per_update, "2700": sac_steps, "300": sac.update_after,
        "128": sac.batch_size, "115": sac.batch_size * sac_steps / 3000,
        "0.05": 0.05, "0.2": PPOConfig().clip_eps,         # task 3's clip range ε, the paper's
        "0.005": min(eps005.over("kl")), "0.009": max(eps005.over("kl")),
        "0.03": min(ppo.over("kl")), "0.06": max(ppo.over("kl")),
        "0.57": min(eps005.over("clip_frac")), "0.65": max(eps005.over("clip_frac")),
        "0.41": min(ppo.over("clip_frac")), "0.51": max(ppo.over("clip_frac")),
        "0.55": eps005.at("std", 5000), "0.49": ppo.at("std", 5000),
        "1.38": eps005.at("train_return", 5000), "1.91": ppo.at("train_return", 5000),
        "2.85": neutral_validation(),
        "2.84": min(ppo.over("eval_return")), "3.17": max(ppo.over("eval_return")),
        "2.95": min(eps005.over("eval_return")), "3.08": max(eps005.over("eval_return")),
        # The Break it exercises on the worked example: the truncated step (t = 3) and
        # the terminated one (t = 1) with Â flowing across ends; t = 3 and t = 2 when a
        # time limit does not bootstrap.
        "1.0": right[3], "1.75": across_ends[3], "0.25": 0.5 * 0.5, "3.0": right[4],
        "1.36": across_ends[1], "−1.0": no_bootstrap[3],
        "1.25": right[2], "0.75": no_bootstrap[2],
        "0.5": ppo.at("std", 5000),
        "0.94": min(ppo.over("train_return")), "2.06": max(ppo.over("train_return")),
    }


# --- Answers 07: reproducibility, seeds and confidence bands ------------------------------------
def ledger_07():
    seeds = [Run(RERUN / "fig5a" / f"sac-Laelaps-Ramp10-v0-s{s}", last=3000) for s in range(3)]
    _, mean, half = plots.mean_and_band([([r["step"] for r in s.rows],
                                          [r["eval_return"] for r in s.rows]) for s in seeds])
    t2, t9, t1, z = (scipy_stats.t.ppf(0.975, df) for df in (2, 9, 1, math.inf))
    # Question 5: each seed's mean validation return over steps 750-3000, and its share
    # of validations at the top (as `figures.py --compare` prints them).
    means = [np.mean(s.over("eval_return", 750)) for s in seeds]
    m, reach = np.mean(means), t2 * np.std(means, ddof=1) / math.sqrt(3)
    shares = [np.mean([v >= 3.0 for v in s.over("eval_return")]) for s in seeds]
    p5, p6 = stats.smallest_p(5, 5), stats.smallest_p(6, 6)
    return {
        # Question 3: ten seeds against three, t · s / √n for the same s.
        "2.26": (t9, mean[4], mean[3] - half[3]), "4.30": t2,
        "0.29": (t9 / math.sqrt(10)) / (t2 / math.sqrt(3)),
        "3.5": (t2 / math.sqrt(3)) / (t9 / math.sqrt(10)), "1.9": t2 / t9, "1.8": math.sqrt(10 / 3),
        # Question 4: the band over the six validations.
        "2.5": t2 / math.sqrt(3), "0.63": half.min(), "1.55": half.max(),
        "2.85": neutral_validation(), "2.93": mean[3],
        "2.256": m, "1.919": m - reach, "2.593": m + reach,
        "2.156": min(means), "2.411": max(means), "0.167": max(shares),
        "0.1": stats.smallest_p(3, 3), "0.05": 0.05, "0.029": stats.smallest_p(4, 4),
        # Question 6: Holm over 30 (or 14) p-values of 0.008, and the smallest p at n seeds.
        "0.008": p5, "0.24": 30 * p5, "0.11": 14 * p5, "1.5": 30 * 0.05,
        "0.0022": p6, "0.030": 14 * p6, "0.065": 30 * p6,
        "0.00058": stats.smallest_p(7, 7), "1.1": stats.smallest_p(10, 10) * 1e5,   # 1.1e-5
        # The Break it: a normal quantile for Student's t, over three runs and over two.
        "1.96": z, "2.2": t2 / z, "0.60": half[0] * z / t2, "1.31": half[0],
        "12.7": t1, "6.5": t1 / z,
        "20": math.comb(6, 3), "70": math.comb(8, 4),           # the splits of 3 + 3, 4 + 4
        "10,000": VALIDATION_SEED, "10,009": VALIDATION_SEED + 9,
    }


# --- Answers 08: generalization to new slopes ----------------------------------------------------
def kept_episodes(policy, env_id):
    """[(distance, reached the goal, steps)] of each episode of a study policy's kept
    rollouts on env_id."""
    text = (RERUN / "rollouts" / f"{policy}.txt").read_text()
    block = text.split(f"{env_id}: ")[1].split("mean return")[0]
    return [(float(d), goal == "yes", int(steps)) for d, goal, steps in
            re.findall(r"^\s+\d+\s+\d+\s+\S+\s+(\S+)\s+(yes|no)\s+(\d+)\s", block, re.M)]


def kept_goals(policy, env_id):
    return rollout_goals((RERUN / "rollouts" / f"{policy}.txt").read_text())[env_id][1]


@functools.cache
def at_the_limit(policy, env_id, seed):
    """The shares of an episode's samples at which the right hind hip and knee motors sit
    at the torque limit (what `figures.py --fig6` draws), and the episode's summary and
    samples."""
    act, _ = load_policy(policy, env_id)
    env = rollout_env(env_id)
    summary, samples = rollout(env, act, seed)
    env.close()
    rh = 2 * LEG_NAMES.index("RH")
    shares = (np.abs(samples["motor_torques"][:, rh:rh + 2]) >= MAX_TORQUE - 1e-6).mean(axis=0)
    return tuple(shares), summary, samples


@functools.cache
def watched(policy, env_id, seed):
    """(observations, actions, summary) of one episode: what the policy saw before each step
    and did. The policy is a policy file or a function obs -> action."""
    act, _ = load_policy(policy, env_id) if isinstance(policy, Path) else (policy, None)
    seen, chosen = [], []

    def watching(o):
        seen.append(o)
        chosen.append(act(o))
        return chosen[-1]
    env = rollout_env(env_id)
    summary, _ = rollout(env, watching, seed)
    env.close()
    return np.array(seen), np.array(chosen), summary


def ledger_08():
    varying = "Laelaps-VaryingRamp-v0"
    episodes = kept_episodes("ddpg-authors-s0", varying)
    failed = [d for d, goal, _ in episodes if not goal]
    failed_steps = [n for _, goal, n in episodes if not goal]
    goal_steps = [n for _, goal, n in episodes if goal]
    (hip, _), _, _ = at_the_limit(LAB_RUNS / "policies" / "lab5-a150.pt", "Laelaps-LongRamp-v0", 102)
    neutral_failed = []
    for seed in range(100, 110):
        _, _, summary = watched(neutral, varying, seed)
        if not summary["reached_goal"]:
            neutral_failed.append(summary["distance"])
    # Task 5: seed 102 of the varying ramp, the two 3000-step SACs; the yaw is obs[2], and
    # the legs' split is the mean a_y of the left legs less that of the right ones.
    views = {name: watched(LAB_RUNS / "policies" / f"{name}.pt", varying, 102)
             for name in ("lab5-a150", "lab5-a15")}
    (o150, a150, _), (o15, a15, end15) = views["lab5-a150"], views["lab5-a15"]

    def split(actions):
        return actions[:, LEFT_Y].mean(axis=1) - actions[:, RIGHT_Y].mean(axis=1)
    return {
        "3.93": min(failed), "4.42": max(failed),
        "3.51": float(SCENARIOS["varying"].profile()[2, 0]),      # where the 15° section starts
        "0.2": MAX_LATERAL,
        "1.54": min(neutral_failed), "3.85": max(neutral_failed),
        "−0.07": (o150[1, 2], o15[1, 2]),                 # both, after the first step
        "0.02": o150[5, 2],                                # after the fifth
        "0.6": split(a150[:5]).min(), "0.7": split(a150[:5]).max(),
        "0.35": run("lab5-a15").at("mu_abs", 3000),
        "0.3": sorted(split(a15))[1], "0.5": split(a15).max(),     # all steps but one
        "−0.08": o15[2:, 2].max(), "−0.12": o15[2:, 2].min(), "2.0": end15["distance"],
        # Task 2: the study's policies on the training ramp, and the DDPG's varying ramp.
        "19": kept_goals("ppo-s2", "Laelaps-Ramp10-v0"),
        "20": (kept_goals("ddpg-authors-s0", "Laelaps-Ramp10-v0"), max(failed_steps)),
        "15": (SCENARIOS["varying"].sections[-1][1], min(failed_steps),
               SCENARIOS["ramp15"].sections[0][1]),
        "13": min(goal_steps), "17": max(goal_steps),
        # Task 3: the right hind hip at the 50 Nm limit (and the Build it's 12° ramp).
        "50": MAX_TORQUE, "12": (100 * hip, 12),
    }


# --- The check ----------------------------------------------------------------------------------
def env_md(pattern):
    """A count that docs/env.md's baseline tables give (100 seeds each: benchmarks/bench_baselines.py)."""
    return int(re.search(pattern, (ROOT / "docs" / "env.md").read_text(), re.M)[1])


STEPS = "a step of the runs' validations, or the lab's budget, named by its commands"
# What each page takes as given, not measured: the numbers and why each needs no source.
GIVEN = {
    "01": {"56": "the benchmark's ratio, a timing (docs/performance.md)", "98": "the same"},
    "02": {"95": "the question's speed, 95 % of the limit"},
    "03": {"101": "the episode seed of the lab's command", "100": "docs/env.md's 100 seeds",
           "20": "the lab's search over 20 constants; the check's 20 episodes (STEER_SEEDS)"},
    "04": {"500": STEPS, "1000": STEPS, "2501": STEPS, "3000": STEPS},
    "05": {"2018": "the year of Haarnoja et al.", "15": "the lab's 1/α = 15", "1000": STEPS,
           "2000": STEPS, "2500": STEPS, "3000": STEPS},
    "06": {"3000": STEPS, "5000": STEPS, "7500": "docs/results/earlier.md's reading"},
    "07": {"64": "x86-64", "95": "the level of a 95 % interval", "100": "the same",
           "14": "the plan's primary family", "30": "the comparisons of the earlier table",
           "500": STEPS, "750": STEPS, "2000": STEPS, "2500": STEPS, "3000": STEPS,
           "11,000": "the Break it's validation seeds", "11,009": "the same",
           "12,000": "the same", "12,009": "the same"},
    "08": {"3000": STEPS, "100": "the episode seeds of the lab's commands", "102": "the same"},
}
@functools.cache
def neutral_validation():
    """The neutral action's mean return on the validation episodes (seeds 10,000-10,009)."""
    return float(np.mean([watched(neutral, "Laelaps-Ramp10-v0", 10_000 + k)[2]["return"]
                          for k in range(10)]))


LEDGERS = {"01": ledger_01, "02": ledger_02, "03": ledger_03, "04": ledger_04,
           "05": ledger_05, "06": ledger_06, "07": ledger_07, "08": ledger_08}


def check_ledger(where, printed, ledger, given, test):
    """Every number printed is in the ledger or given, each in the ledger prints as its
    source gives it, and neither lists a number the page no longer prints."""
    assert not set(ledger) & set(given), f"{where}: a number is both measured and given"
    unsourced = [n for n in printed if n not in ledger and n not in given]
    assert not unsourced, (
        f"{where} quotes {', '.join(unsourced)}, which no source in {test} gives: add the "
        "run, rollout or formula that gives each to the page's ledger, or correct the page")
    wrong = [f"{n} where its source gives {np.round(ledger[n], 4)}" for n in printed
             if n in ledger and not agrees(n, ledger[n])]
    assert not wrong, f"{where} quotes {'; '.join(wrong)}: the page is wrong or its source moved"
    stale = [n for n in (*ledger, *given) if n not in printed]
    assert not stale, f"the ledger of {where} lists {', '.join(stale)}, which the page no longer quotes"


@pytest.mark.recorded_bits
@pytest.mark.parametrize("page", LEDGERS)
def test_every_decimal_of_the_answers_page_is_what_its_source_gives(page):
    check_ledger(f"docs/labs/answers/{page}.md", quoted(page), LEDGERS[page](),
                 GIVEN.get(page, {}), "tests/test_answers.py")


@pytest.mark.parametrize("name", STUDY)
def test_the_labs_short_runs_are_the_first_steps_of_the_studys_runs(name):
    # Which is why the ledgers may read the study's kept runs for them: every column but
    # the clock's, at every validation of the lab's run.
    clock = {"steps_per_s", "updates_per_s", "time"}
    lab, study = Run(LAB_RUNS / name).rows, run(name).rows
    assert len(lab) == len(study)
    assert [{k: v for k, v in row.items() if k not in clock} for row in lab] == \
        [{k: v for k, v in row.items() if k not in clock} for row in study], name


@pytest.mark.recorded_bits
def test_lab_8s_rows_of_the_short_sac_and_the_neutral_action_are_their_episodes():
    # docs/labs/08-generalization.md, "What you should see": seeds 100-102 of the varying
    # and the long ramp, the 3000-step SAC (its kept policy) and the neutral action.
    lab = (ROOT / "docs" / "labs" / "08-generalization.md").read_text()
    policies = {"SAC, 3000 steps": LAB_RUNS / "policies" / "lab5-a150.pt", "neutral": neutral}
    rows = re.findall(r"^\| (varying|long) ramp[^|]*\| (SAC, 3000 steps|neutral) \| (.*?) \| "
                      r"(\d+) of 3 \| (.*?) \|$", lab, re.M)
    assert len(rows) == 4
    for scenario, policy, returns, goals, others in rows:
        env_id = f"Laelaps-{scenario.capitalize()}Ramp-v0"
        episodes = [watched(policies[policy], env_id, seed)[2] for seed in (100, 101, 102)]
        ended = {}
        for e in episodes:
            if not e["reached_goal"]:
                ended.setdefault(e["ended_by"], []).append(f"{e['distance']:.1f}")
        row = (", ".join(f"{e['return']:.2f}" for e in episodes),
               str(sum(e["reached_goal"] for e in episodes)),
               ", ".join(f"`{why}` at {' and '.join(where)} m" for why, where in ended.items()))
        assert row == (returns, goals, others), f"{scenario} ramp, {policy}"
    # "On the training ramp the same SAC reaches the top in 4 of 20 episodes and the
    # neutral action in 9."
    quoted = re.search(r"reaches the top in (\d+) of 20 episodes and the neutral\s+action in "
                       r"(\d+) ", lab)
    training = [sum(watched(policies[p], "Laelaps-Ramp10-v0", 100 + k)[2]["reached_goal"]
                    for k in range(20)) for p in ("SAC, 3000 steps", "neutral")]
    assert list(map(int, quoted.groups())) == training
    # Task 5: "as the seventh step begins their yaws read +0.014 and −0.083 rad", seed 102
    # of the varying ramp, the SACs of 1/α = 150 and 15 (the observation before step 7).
    (o150, _, _), (o15, _, end15) = (watched(LAB_RUNS / "policies" / f"{name}.pt",
                                             "Laelaps-VaryingRamp-v0", 102)
                                     for name in ("lab5-a150", "lab5-a15"))
    task5 = re.search(r"leaves the corridor after (\S+) m\s+\(`(\w+)`, (\d+) steps, return "
                      r"(\S+)\); as the seventh step begins their yaws read (\S+) and\s+(\S+) rad", lab)
    assert list(task5.groups()) == [
        f"{end15['distance']:.1f}", end15["ended_by"], str(end15["steps"]), f"{end15['return']:.2f}",
        *(f"{o[6, 2]:+.3f}".replace("-", "−") for o in (o150, o15))]


# --- The labs' own tables of the same runs ------------------------------------------------------
@pytest.mark.recorded_bits
def test_lab_8s_fig6_sentence_is_the_long_ramp_episode_it_draws():
    # "`--fig6` prints, for the long ramp's seed 102 (it leaves the corridor at 2.64 m): max
    # |roll| 0.156 rad, max |yaw| 0.160 rad, max |RH torque| 50.0 Nm. The right hind hip
    # motor sits at the 50 Nm limit for about 12 % of the episode and the knee motor for
    # about 9 %": the 3000-step SAC's episode, with the samples --fig6 draws.
    lab = " ".join((ROOT / "docs" / "labs" / "08-generalization.md").read_text().split())
    (hip, knee), summary, samples = at_the_limit(LAB_RUNS / "policies" / "lab5-a150.pt",
                                                 "Laelaps-LongRamp-v0", 102)
    quoted = re.search(r"leaves the corridor at (\S+) m\): max \|roll\| (\S+) rad, max \|yaw\| "
                       r"(\S+) rad, max \|RH torque\| (\S+) Nm\. The right hind hip motor sits at "
                       r"the 50 Nm limit for about (\d+) % of the episode and the knee motor for "
                       r"about (\d+) %", lab)
    rh = 2 * LEG_NAMES.index("RH")
    assert summary["ended_by"] == "lateral"
    assert list(quoted.groups()) == [
        f"{summary['distance']:.2f}", f"{np.abs(samples['rpy'][:, 0]).max():.3f}",
        f"{np.abs(samples['rpy'][:, 2]).max():.3f}",
        f"{np.abs(samples['motor_torques'][:, rh:rh + 2]).max():.1f}",
        f"{100 * hip:.0f}", f"{100 * knee:.0f}"]


LAB_TABLES = {   # the lab page, and the run under each column heading of its tables
    "04-ddpg-and-ou-noise.md": {"σ = 0.2 (paper)": "lab4-ddpg", "σ = 0.05": "lab4-ddpg-quiet"},
    "05-sac-and-alpha.md": {"1/α = 150 (paper)": "lab5-a150", "1/α = 15": "lab5-a15",
                            "paper's equations (`runs/lab5-a150`)": "lab5-a150",
                            "`fixed_std=true`": "lab5-fixed", "`--preset authors`": "lab5-authors"},
    "06-ppo-and-sample-efficiency.md": {"ε = 0.2 (default)": "lab6-ppo",
                                        "ε = 0.05": "lab6-ppo-eps005"},
}


def printed_cell(name, label, cell):
    """(printed, value) pairs of one cell: its row label names the columns ("`kl`",
    "validation return") and the steps ("at 500 and 3000", "in 3000 steps") or the span
    ("over the run": lowest-highest), the cell's numbers one per column and step."""
    label = re.sub(r"\(.*?\)", "", label)               # "(with sampling)", "(paper)"
    columns = re.findall(r"`(\w+)`", label) or ["eval_return"]
    if "over the run" in label:
        (column,) = columns
        values = run(name).over(column)
        return list(zip(cell.split("-"), (min(values), max(values))))
    steps = [int(s) for s in re.findall(r"\d+", label.split(" at ")[-1].split(" in ")[-1])]
    if "..." in label:                                    # "at 500, 1000, ..., 3000 steps"
        steps = list(range(steps[0], steps[-1] + 1, steps[1] - steps[0]))
    values = [run(name).at(column, step) for column in columns for step in steps]
    numbers = [n.strip().replace("−", "-") for n in cell.split(",")]
    assert len(numbers) == len(values), f"{label}: {cell}"
    return list(zip(numbers, values))


@pytest.mark.parametrize("page", LAB_TABLES)
def test_the_labs_tables_of_its_runs_are_their_progress_files(page):
    text = (ROOT / "docs" / "labs" / page).read_text()
    seen = text[text.index("## What you should see"):text.index("## Exercises")]
    checked = 0
    for table in re.findall(r"^(\| \|.*?)\n\n", seen, re.M | re.S):
        heading, _, *rows = table.splitlines()
        names = [LAB_TABLES[page][h.strip()] for h in heading.strip("|").split("|")[1:]]
        for row in rows:
            label, *cells = [c.strip() for c in row.strip("|").split("|")]
            assert len(cells) == len(names), f"{page}: {label}"
            for name, cell in zip(names, cells):
                for printed, value in printed_cell(name, label, cell):
                    if "." in printed:
                        assert agrees(printed, value), f"{page}: {label}, {name}: {printed} ≠ {value}"
                    else:
                        assert int(printed) == value, f"{page}: {label}, {name}: {printed} ≠ {value}"
                    checked += 1
    assert checked, f"{page}: no table of its runs found"


@pytest.mark.recorded_bits
def test_answers_8s_table_of_the_new_slope_is_what_the_answer_keys_code_gives(monkeypatch):
    # The Build it of lab 8 adds a 12° ramp; its answer key's two lines, taken from the
    # page's diff blocks, make it here, and each row's goals of 3 (seeds 100-102) on the
    # trained 10°, the new 12° and the 15° ramp are counted again.
    added = {path: next(line for line in new.splitlines() if line not in old.splitlines())
             for path, old, new in diffs(ANSWERS / "08.md")}
    scenario = eval("{" + added["envs/terrain.py"] + "}", vars(terrain))     # noqa: S307
    (env_id, (name, steps)), = eval("{" + added["envs/__init__.py"] + "}").items()  # noqa: S307
    monkeypatch.setitem(terrain.SCENARIOS, name, scenario[name])
    monkeypatch.setitem(gym.envs.registry, env_id, gym.envs.registration.EnvSpec(
        env_id, "envs.laelaps_env:LaelapsEnv", kwargs={"scenario": name}, max_episode_steps=steps))
    policies = {"DDPG, authors' code, seed 0 (study)": RERUN / "policies" / "ddpg-authors-s0.pt",
                "PPO, paper's equations, seed 2 (study)": RERUN / "policies" / "ppo-s2.pt",
                "SAC, 3000 steps (task 1)": LAB_RUNS / "policies" / "lab5-a150.pt",
                "neutral": neutral, "hand-made feedback": yaw_feedback}
    rows = re.findall(r"^  \| (.+?) \| (\d) \| (\d) \| (\d) \|$",
                      (ANSWERS / "08.md").read_text(), re.M)
    assert [policy for policy, *_ in rows] == list(policies)
    for policy, *quoted_goals in rows:
        goals = [str(sum(watched(policies[policy], ramp, seed)[2]["reached_goal"]
                         for seed in (100, 101, 102)))
                 for ramp in ("Laelaps-Ramp10-v0", env_id, "Laelaps-Ramp15-v0")]
        assert goals == quoted_goals, f"answers/08.md, {policy}: goals {goals}, not {quoted_goals}"
