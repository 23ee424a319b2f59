"""What a training step costs, per algorithm, and the predicted wall time of Fig. 5a.

Each algorithm's own train() runs a short budget on Laelaps-Ramp10-v0 with the paper's
sizes, one torch thread. The benchmark times, inside that real loop:
  - the simulation: every env.step of the training env (1 s simulated);
  - the update: the agent's update() (DDPG and SAC: one per env step; PPO: 30 epochs of
    4 minibatches per 256-step rollout, counted per env step);
  - the validation: each validate() call (eval_episodes deterministic episodes);
  - the rest: acting, storing, logging and checkpoints (the wall time left over).
The update is also set against the env step's floor, the time spent inside
pybullet.stepSimulation (benchmarks/bench_floor.py).

Then the prediction of the full Fig. 5a set (3 seeds each of DDPG and SAC at 20K steps
and PPO at 25K, validation every 500 steps). A short run's policies fall early, and a
step that ends an episode stops at the tick it ends, so its steps are cheaper than a
trained policy's, which run their whole second: the simulation and the validation are
therefore counted per physics tick and scaled to whole steps (400 ticks). The
validations are counted two ways: with episodes as long as in the kept Fig. 5a runs
(their eval_length column, docs/results/runs/fig5a: the best estimate) and at their upper
bound (every one of the eval_episodes episodes running to the 30-step time limit). On 1
worker the runs follow each other; on 2 workers the longest runs go first to whichever
worker is free, and every cost is multiplied by the slowdown measured with two processes
training side by side (`--pair`; they share the memory and the caches of one machine).

Usage, from the repository root:
    python -m benchmarks.bench_budget [--steps 600] [--pair] [--runs docs/results/runs/fig5a]
"""
import argparse
import heapq
import multiprocessing
import os
import time
from pathlib import Path

import gymnasium as gym
import pybullet
import torch

import envs  # noqa: F401  (registers the ids)
from algos import ALGOS, training_run
from services.folder_contract import read_progress

ENV_ID = "Laelaps-Ramp10-v0"
FIG5A = {"ddpg": 20_000, "sac": 20_000, "ppo": 25_000}      # steps per run, 3 seeds each
SEEDS = 3
EPISODE_LIMIT = 30                                          # steps: the training ramp's
STEP_TICKS = 400                                            # physics ticks of a whole step


class Timer:
    """Sums of wall time per part, filled by the wrappers below."""

    def __init__(self):
        self.total = {"sim": 0.0, "inside": 0.0, "update": 0.0, "validation": 0.0}
        self.count = {"validation": 0, "validation_steps": 0, "ticks": 0, "validation_ticks": 0}

    def wrap(self, part, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[part] += time.perf_counter() - start
        return timed


class TimedEnv(gym.Wrapper):
    """Times env.step; the training env counts as "sim", the validation env not (its steps
    are inside the validation's time)."""

    def __init__(self, env, timer, training):
        super().__init__(env)
        self.timer, self.training = timer, training

    def step(self, action):
        robot, count = self.env.unwrapped.robot, self.timer.count
        t_before = robot.t
        if self.training:
            result = self.timer.wrap("sim", self.env.step)(action)
        else:
            count["validation_steps"] += 1
            result = self.env.step(action)
        ticks = round((robot.t - t_before) / robot.physics_dt)
        count["ticks" if self.training else "validation_ticks"] += ticks
        return result


def measure(algo, steps):
    """Per env step: seconds of simulation, of update, of the rest; per validation: seconds
    and env steps. One short run of the algorithm's train()."""
    torch.set_num_threads(1)
    config_class, agent_class, train, _ = ALGOS[algo]
    timer = Timer()
    update, validate, step_sim = agent_class.update, training_run.validate, pybullet.stepSimulation

    def inside(*args, **kwargs):          # stepSimulation, timed wherever it is called from
        start = time.perf_counter()
        step_sim(*args, **kwargs)
        timer.total["inside"] += time.perf_counter() - start

    def counted_validate(*args, **kwargs):
        timer.count["validation"] += 1
        return timer.wrap("validation", validate)(*args, **kwargs)

    made = []

    def env_fn():
        made.append(None)
        return TimedEnv(gym.make(ENV_ID), timer, training=len(made) == 1)

    cfg = config_class(total_steps=steps, eval_every=steps // 2)
    agent_class.update = lambda self, *a, **k: timer.wrap("update", update)(self, *a, **k)
    training_run.validate, pybullet.stepSimulation = counted_validate, inside
    try:
        start = time.perf_counter()
        train(env_fn, cfg)
        wall = time.perf_counter() - start
    finally:
        agent_class.update, training_run.validate, pybullet.stepSimulation = update, validate, step_sim
    # Updates start after update_after steps (DDPG, SAC) or each full rollout (PPO): count
    # the updates' cost per step from the steps that had them.
    updated_steps = steps - getattr(cfg, "update_after", 0)
    n_val = timer.count["validation"]
    rest = wall - timer.total["sim"] - timer.total["update"] - timer.total["validation"]
    count = timer.count
    return {"sim": timer.total["sim"] / steps, "update": timer.total["update"] / updated_steps,
            "rest": rest / steps, "validation": timer.total["validation"] / n_val,
            "validation_steps": count["validation_steps"] / n_val,
            "floor": timer.total["inside"] / (steps + count["validation_steps"]),
            "ticks": count["ticks"] / steps,
            "sim_full": timer.total["sim"] / count["ticks"] * STEP_TICKS,
            "validation_full": timer.total["validation"] / max(count["validation_ticks"], 1)
            * STEP_TICKS,
            "episodes": cfg.eval_episodes, "wall": wall}


def warm_up():
    """The first optimizer of a process imports torch._dynamo, about 2 s once. Done before
    any timing, or the first run measured in a process counts it as 3-4 ms of "rest" per
    step."""
    torch.optim.Adam([torch.zeros(1, requires_grad=True)])


def _measure_in_child(args):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    warm_up()
    return measure(*args)


def kept_validation_steps(runs, algo):
    """Mean env steps of all the validations of one kept Fig. 5a run of algo: the sum of
    its progress.csv's eval_length (a mean per validation) times its episodes."""
    folders = sorted(Path(runs).glob(f"{algo}-*"))
    episodes = ALGOS[algo].config().eval_episodes
    return sum(sum(row["eval_length"] for row in read_progress(folder)) * episodes
               for folder in folders) / len(folders)


def run_time(cost, algo, validation):
    """Seconds of one Fig. 5a run of `algo` from per-step costs (whole steps) and a
    validation's cost."""
    steps = FIG5A[algo]
    cfg = ALGOS[algo].config()
    return (steps * (cost["sim_full"] + cost["update"] + cost["rest"])
            + steps // cfg.eval_every * validation)


def makespan(durations, workers):
    """Wall time of jobs on `workers` processes, the longest first to whichever is free."""
    free = [0.0] * workers
    for d in sorted(durations, reverse=True):
        heapq.heappush(free, heapq.heappop(free) + d)
    return max(free)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600,
                        help="env steps of each measured run (PPO: rounded to whole rollouts)")
    parser.add_argument("--pair", action="store_true",
                        help="also measure two runs side by side, for the 2-worker prediction")
    parser.add_argument("--runs", type=Path, default=Path("docs/results/runs/fig5a"),
                        help="kept Fig. 5a runs whose validation episode lengths to count")
    args = parser.parse_args()
    first_update = max(getattr(ALGOS[algo].config(), "update_after", 0) for algo in FIG5A)
    if args.steps <= first_update:
        parser.error(f"--steps must be more than {first_update}, the steps before the first "
                     f"update, got {args.steps}")
    missing = [algo for algo in FIG5A if not any(args.runs.glob(f"{algo}-*"))]
    if missing:
        parser.error(f"--runs {args.runs}: no {missing[0]}-* run folder in it")
    kept = {algo: kept_validation_steps(args.runs, algo) for algo in FIG5A}
    warm_up()
    costs = {}
    print(f"per env step, one process, 1 torch thread, {args.steps} steps of each train():")
    print(f"{'algo':5s} {'sim':>8s} {'update':>8s} {'rest':>7s} {'total':>8s}  "
          f"{'update/physics':>14s}  validation (episodes' steps)  ticks/step  sim, whole step")
    for algo in FIG5A:
        steps = args.steps if algo != "ppo" else max(256, args.steps // 256 * 256)
        c = measure(algo, steps)
        costs[algo] = c
        total = c["sim"] + c["update"] + c["rest"]
        print(f"{algo:5s} {c['sim'] * 1e3:6.1f}ms {c['update'] * 1e3:6.1f}ms {c['rest'] * 1e3:5.1f}ms "
              f"{total * 1e3:6.1f}ms  {c['update'] / c['floor']:14.2f}  {c['validation']:.2f} s "
              f"({c['validation_steps']:.0f}) {c['ticks']:11.0f}  {c['sim_full'] * 1e3:8.1f}ms")

    slowdown = 1.0
    if args.pair:
        with multiprocessing.get_context("spawn").Pool(2) as pool:
            pair = pool.map(_measure_in_child, [("sac", args.steps), ("ddpg", args.steps)])
        alone = costs["sac"]["wall"] + costs["ddpg"]["wall"]
        slowdown = (pair[0]["wall"] + pair[1]["wall"]) / alone
        print(f"two runs side by side (SAC and DDPG): {slowdown:.2f}x the wall time of each alone")

    print("\npredicted Fig. 5a set (3 seeds of DDPG 20K, SAC 20K, PPO 25K steps):")
    for label, validation in (("validations as in the kept runs", "kept"),
                              ("validations at their upper bound", "bound")):
        runs, per_algo = [], {}
        for algo, c in costs.items():
            n_val = FIG5A[algo] // ALGOS[algo].config().eval_every
            v = c["validation_full"] * (kept[algo] / n_val if validation == "kept"
                                        else c["episodes"] * EPISODE_LIMIT)
            per_algo[algo] = (run_time(c, algo, v), n_val * v)
            runs += [per_algo[algo][0]] * SEEDS
        one, two = makespan(runs, 1), makespan(runs, 2) * slowdown
        print(f"  {label:33s} 1 worker {one / 60:5.1f} min   2 workers {two / 60:5.1f} min"
              + ("" if args.pair else " (no --pair: slowdown 1 assumed)"))
        if validation == "kept":
            one_run = per_algo
    print("  one run, validations as in the kept runs: "
          + ", ".join(f"{a} {t / 60:.1f} min ({v / t:.0%} validating)"
                      for a, (t, v) in one_run.items()))
    print("  validation env steps of one kept run: "
          + ", ".join(f"{a} {kept[a]:.0f}" for a in FIG5A))


if __name__ == "__main__":
    main()
