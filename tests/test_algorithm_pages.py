"""Every number of docs/algorithms/*.md is what its source gives, as the answers pages'
are (tests/test_answers.py, whose ledgers and rules these follow): a config's value, the
diagnostics run's column over the steps of its table, the rerun's kept runs, a formula, an
episode of the neutral trot. The diagnostics tables themselves are checked cell by cell by
tests/test_results.py, so their rows are left out here.
"""
import functools
import math
import re
from pathlib import Path

import numpy as np
import pytest

from algos import ddpg, ppo
from algos.ddpg import DDPGConfig
from algos.ppo import PPOConfig
from algos.sac import SACConfig
from algos.training_run import VALIDATION_SEED
from envs.baselines import neutral
from services.cli import make_env
from tests.test_answers import STEPS, Run, check_ledger, neutral_validation, numbers

ROOT = Path(__file__).resolve().parents[1]
PAGES = ROOT / "docs" / "algorithms"
RERUN = ROOT / "docs" / "results" / "rerun"
EARLIER = ROOT / "docs" / "results" / "runs"


def page_numbers(name):
    """numbers() of a page without the rows of its diagnostics table (a step first)."""
    text = (PAGES / f"{name}.md").read_text()
    return numbers("\n".join(line for line in text.splitlines() if not re.match(r"\| \d+ \|", line)))


def diagnostics(name):
    """The diagnostics run of a page, at the steps of its table."""
    text = (PAGES / f"{name}.md").read_text()
    steps = {float(step) for step in re.findall(r"^\| (\d+) \|", text, re.M)}
    folder = RERUN / "fig5a" / f"{name}-Laelaps-Ramp10-v0-s0"
    run = Run(folder, last=max(steps))
    run.rows = [row for row in run.rows if row["step"] in steps]
    return run


def rerun(algo):
    return [Run(folder) for folder in sorted((RERUN / "fig5a").glob(f"{algo}-*"))]


@functools.cache
def step_rewards(seed=101):
    """The least, mean and largest reward a step of the neutral trot's goal episode of seed
    101 on the training ramp earns."""
    env, rewards = make_env("Laelaps-Ramp10-v0"), []
    obs, _ = env.reset(seed=seed)
    ended = False
    while not ended:
        obs, r, terminated, truncated, info = env.step(neutral(obs))
        rewards.append(r)
        ended = terminated or truncated
    env.close()
    assert info["reached_goal"]
    return min(rewards), float(np.mean(rewards)), max(rewards)


CITED = "a section, reference or year of a paper, or a commit of the authors' code"
SEED = "the episode seed of the neutral trot's goal episode"


def ledger_ddpg():
    cfg, run, study = DDPGConfig(), diagnostics("ddpg"), rerun("ddpg")
    theta, sigma, dt = cfg.ou_theta, cfg.ou_sigma, cfg.ou_dt
    low, mean, high = step_rewards()
    final = [s.rows[-1] for s in study]
    return {
        "0.99": cfg.gamma, "0.15": theta, "0.2": sigma, "15": 100 * theta,
        "0.38": sigma / math.sqrt(2 * theta - theta ** 2 * dt),
        "0.0001": ddpg.AUTHORS["lr_q"], "2.85": neutral_validation(),
        "500": cfg.hidden[0], "400": cfg.hidden[1], "128": cfg.batch_size,
        "300": cfg.update_after, "1000": 1 / cfg.tau,
        "10000": VALIDATION_SEED, "10009": VALIDATION_SEED + cfg.eval_episodes - 1,
        "0.31": run.rows[0]["q_mean"], "0.98": run.rows[-1]["q_mean"],
        "0.69": run.rows[0]["q_max"], "2.15": run.rows[-1]["q_max"],
        "0.16": max(run.over("saturation")), "0.07": run.rows[-1]["saturation"],
        "0.26": low, "0.3": mean, "0.41": high,
        "6.3": min(r["q_mean"] for r in final), "32.4": max(r["q_mean"] for r in final),
        "12.6": min(r["q_max"] for r in final), "62.9": max(r["q_max"] for r in final),
        "3.7": max(max(s.over("train_return_max")) for s in study),
        "0.1": cfg.final_lr,
    }


def ledger_ppo():
    cfg, run = PPOConfig(), diagnostics("ppo")
    updates = cfg.total_steps // cfg.rollout_steps
    per_update = cfg.epochs * cfg.rollout_steps // cfg.minibatch_size
    sac = SACConfig()
    early = {form: [Run(f).rows[-1]["std"] for f in sorted((EARLIER / form).glob("ppo*"))]
             for form in ("fig5a", "fig5a-authors")}
    ablation = {name: Run(EARLIER / "ablation-ppo" / f"ppo-Laelaps-Ramp10-v0-s0{name}")
                for name in ("", "-log_prob-lapan", "-log_std_init-0.0")}

    def share(name):
        return np.mean([v >= 3.0 for v in ablation[name].over("eval_return")])
    return {
        "0.99": cfg.gamma, "0.95": cfg.lam, "0.2": cfg.clip_eps,
        "256": cfg.rollout_steps, "64": (cfg.minibatch_size, cfg.hidden[0]), "30": cfg.epochs,
        "500": cfg.eval_every, "−0.5": cfg.log_std_init, "0.0": ppo.AUTHORS["log_std_init"],
        "0.035": min(run.over("kl")), "0.062": max(run.over("kl")),
        "43": 100 * min(run.over("clip_frac")), "50": 100 * max(run.over("clip_frac")),
        "0.43": min(run.over("clip_frac")), "0.50": max(run.over("clip_frac")),
        "0.00": min(run.over("explained_variance")), "0.17": max(run.over("explained_variance")),
        "0.60": run.rows[0]["std"], "0.55": (run.rows[-1]["std"], share("")),
        "0.01": 0.01, "0.015": 1.5 * 0.01, "1.5": 1.5,        # Spinning Up's target_kl, its factor
        "0.5": 0.5, "0.71": math.sqrt(0.5),   # the variance e^{log σ} = σ read as a deviation √σ
        "97": updates, "11,640": updates * per_update, "25,000": cfg.total_steps,
        "10,000": sac.buffer_size, "128": sac.batch_size,
        "0.10": min(early["fig5a-authors"]), "0.15": max(early["fig5a-authors"]),
        "0.30": min(early["fig5a"]), "0.33": max(early["fig5a"]),
        "3.0": 3.0, "0.25": share("-log_prob-lapan"),
        "0.12": ablation["-log_prob-lapan"].rows[-1]["std"], "0.85": share("-log_std_init-0.0"),
        "2.85": neutral_validation(),
    }


def ledger_sac():
    cfg, run = SACConfig(), diagnostics("sac")
    low, mean, high = step_rewards()
    final = [s.rows[-1]["entropy"] for s in rerun("sac")]
    gaussian = 8 * 0.5 * math.log(2 * math.pi * math.e)
    first, last = run.rows[0], run.rows[-1]
    return {
        "0.15": DDPGConfig().ou_theta, "0.2": DDPGConfig().ou_sigma,
        "11.35": gaussian, "0.076": gaussian / cfg.inv_alpha, "150": cfg.inv_alpha,
        "−8.04": last["entropy"], "0.40": first["entropy"],
        "−17.6": max(final), "27.5": -min(final),
        "0.26": low, "0.3": mean, "0.41": high,
        "0.003": first["entropy"] / cfg.inv_alpha, "−0.05": last["entropy"] / cfg.inv_alpha,
        "−0.12": first["log_std"], "−1.39": last["log_std"],
        "0.89": math.exp(first["log_std"]), "0.25": math.exp(last["log_std"]),
        "0.74": min(run.over("mu_abs")), "0.95": max(run.over("mu_abs")),
        "0.76": math.tanh(1), "2.85": neutral_validation(),
        "500": cfg.hidden[0], "400": cfg.hidden[1], "128": cfg.batch_size,
    }


LEDGERS = {"ddpg": ledger_ddpg, "ppo": ledger_ppo, "sac": ledger_sac}
GIVEN = {
    "ddpg": {"101": SEED, "3.2": CITED, "4.2": CITED, "2015": CITED, "2014": CITED, "12": CITED,
             "14": CITED, "0637926": CITED, "3000": STEPS, "1500": STEPS,
             "100": "AdaBound's own default, 100 × the learning rate"},
    "ppo": {"3.4": CITED, "4.2": CITED, "2017": CITED, "2016": CITED, "19": CITED,
            "2049": "the book's rollout length (docs/algorithms/ppo.md's table of the authors' "
                    "code)", "3000": STEPS},
    "sac": {"101": SEED, "3.3": CITED, "4.2": CITED, "2018": CITED, "18": CITED, "15": CITED,
            "3000": STEPS},
}


@pytest.mark.recorded_bits
@pytest.mark.parametrize("name", LEDGERS)
def test_every_number_of_the_algorithm_page_is_what_its_source_gives(name):
    check_ledger(f"docs/algorithms/{name}.md", page_numbers(name), LEDGERS[name](), GIVEN[name],
                 "tests/test_algorithm_pages.py")
