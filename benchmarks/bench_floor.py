"""The per-tick control loop against PyBullet's floor, in one process.

The floor is the time spent inside pybullet.stepSimulation: nothing the controller does
can go below it. Printed for Laelaps.run (the fast loop the env uses) and for its
readable twin (one tick() per row, the numpy control()), interleaved in rounds so that
the machine's noise hits both alike:
  - the wall time of one env.step (1 s simulated, 400 ticks) and the part of it spent
    inside stepSimulation, and their ratio (the target: at most 1.35). The env is
    deterministic, so each round runs the same episodes twice, in turn first: with no
    timer at all, for the step's wall time, and with stepSimulation timed, for the time
    inside it. The timer's own cost (a Python call and two clock reads a tick) would
    otherwise count on the controller's side; its wall time is printed too;
  - the wall time of env.reset;
  - for the fast loop, where a tick's time goes: each PyBullet call of the loop, the
    env's termination check and the step's once-per-step work (the planner and IK for all
    its ticks before the first, the CoM, observation, reward and info after the last, the
    last termination check with them) timed alone, in rounds of their own since every
    timer adds its own two clock reads; and the rest, which is the controller's
    arithmetic and the loop itself;
  - the fast loop's calls and arithmetic alone, with stepSimulation replaced by nothing
    (the robot stands still, so every tick reads the same state): what the same Python
    costs when no physics step runs between two ticks.
In the breakdown, the time outside stepSimulation is the untimed step's, less the time
inside it.

Usage, from the repository root: python -m benchmarks.bench_floor [--rounds 5] [--steps 20]
"""
import argparse
import time

import numpy as np
import pybullet

from envs.gait import trot_targets
from envs.laelaps_env import LaelapsEnv

TIMED_CALLS = ("stepSimulation", "getJointStates", "setJointMotorControlArray")
ORIGINALS = {name: getattr(pybullet, name) for name in TIMED_CALLS}
SPENT = {name: 0.0 for name in (*TIMED_CALLS, "termination check", "once-per-step work")}


def timed(name, function):
    """function, with the time spent inside it added to SPENT[name]."""
    def call(*args, **kwargs):
        start = time.perf_counter()
        result = function(*args, **kwargs)
        SPENT[name] += time.perf_counter() - start
        return result
    return call


def time_only(names, step_timer=True):
    """Timers on the PyBullet calls in names and (unless step_timer is False) on
    stepSimulation, the plain calls elsewhere."""
    for name in TIMED_CALLS:
        timer = (name == "stepSimulation" and step_timer) or name in names
        setattr(pybullet, name, timed(name, ORIGINALS[name]) if timer else ORIGINALS[name])


def readable_env():
    env = LaelapsEnv("ramp10")
    env.robot.run = env.robot.run_by_ticks
    return env


def timed_termination(env):
    """env, with the time of its termination checks added to SPENT."""
    env._check_termination = timed("termination check", env._check_termination)
    return env


def timed_step_ends(env):
    """env, with the time of each step before its first getJointStates and after its last
    stepSimulation (the once-per-step work) added to SPENT."""
    step, marks = env.step, {}

    def first_states(*args, **kwargs):
        marks.setdefault("first", time.perf_counter())
        return ORIGINALS["getJointStates"](*args, **kwargs)

    def last_step(*args, **kwargs):
        ORIGINALS["stepSimulation"](*args, **kwargs)
        marks["last"] = time.perf_counter()

    def call(action):
        pybullet.getJointStates, pybullet.stepSimulation = first_states, last_step
        marks.clear()
        start = time.perf_counter()
        try:
            return step(action)
        finally:
            end = time.perf_counter()
            time_only(())
            SPENT["once-per-step work"] += marks["first"] - start + end - marks["last"]
    env.step = call
    return env


def measure(env, steps, seed):
    """Wall time of `steps` env.steps, the time in each timer and the ticks run during them
    (resets left out); the mean wall time of env.reset."""
    rng = np.random.default_rng(seed)
    wall = resets = 0.0
    spent, ticks = dict.fromkeys(SPENT, 0.0), 0
    start = time.perf_counter()
    env.reset(seed=seed)
    resets, n_resets = time.perf_counter() - start, 1
    for k in range(steps):
        action = rng.uniform(-1, 1, 8).astype(np.float32)
        before, t_before, start = dict(SPENT), env.robot.t, time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        wall += time.perf_counter() - start
        ticks += round((env.robot.t - t_before) / env.robot.physics_dt)
        for name in SPENT:
            spent[name] += SPENT[name] - before[name]
        if terminated or truncated:
            start = time.perf_counter()
            env.reset(seed=seed + k + 1)
            resets += time.perf_counter() - start
            n_resets += 1
    return wall, spent, ticks, resets / n_resets


def without_physics(env, rounds=20):
    """Seconds per tick of robot.run over one step's targets, stepSimulation a no-op."""
    env.reset(seed=0)
    robot = env.robot
    targets = trot_targets(0.0, env.n_ticks, robot.physics_dt, np.zeros(4), np.full(4, -0.535))
    pybullet.stepSimulation = lambda **kwargs: None
    try:
        start = time.perf_counter()
        for _ in range(rounds):
            robot.run(targets)
        return (time.perf_counter() - start) / (rounds * len(targets))
    finally:
        time_only(())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20, help="env steps per round and loop")
    args = parser.parse_args()
    if args.rounds < 1 or args.steps < 1:
        parser.error("--rounds and --steps must be at least 1")
    envs = {"fast (Laelaps.run)": LaelapsEnv("ramp10"), "readable (tick + control)": readable_env()}
    breakdown_env = timed_termination(LaelapsEnv("ramp10"))
    step_ends_env = timed_step_ends(LaelapsEnv("ramp10"))
    results = {name: [] for name in envs}
    parts = {name: [] for name in list(SPENT)[1:]}
    for r in range(args.rounds):
        for name, env in envs.items():
            passes = {}
            for step_timer in (False, True) if r % 2 == 0 else (True, False):  # each first in turn
                time_only((), step_timer)
                passes[step_timer] = measure(env, args.steps, seed=1000 * r)
            (wall, _, plain_ticks, reset), (timed_wall, spent, ticks, _) = passes[False], passes[True]
            if plain_ticks != ticks:
                raise RuntimeError("the passes with and without the timer ran different episodes")
            inside = spent["stepSimulation"]
            results[name].append((wall / args.steps, timed_wall / args.steps, inside / args.steps,
                                  reset, (wall - inside) / ticks, ticks / args.steps))
        for name in parts:                          # one timer at a time, the same episodes
            time_only((name,))
            env = step_ends_env if name == "once-per-step work" else breakdown_env
            _, spent, ticks, _ = measure(env, args.steps, seed=1000 * r)
            parts[name].append(spent[name] / ticks)
    time_only(())
    print(f"training ramp, random actions, {args.rounds} rounds x {args.steps} steps each; medians")
    print("loop                        step [ms]  with the timer [ms]  inside stepSimulation [ms]"
          "  step / inside  reset [ms]")
    for name, rows in results.items():
        wall, timed_wall, inside, reset, _, _ = np.median(np.array(rows), axis=0)
        print(f"{name:26s}  {wall * 1e3:9.2f}  {timed_wall * 1e3:19.2f}  {inside * 1e3:26.2f}"
              f"  {wall / inside:13.3f}  {reset * 1e3:10.2f}")
    fast = np.median(np.array(results["fast (Laelaps.run)"]), axis=0)
    outside, ticks = fast[4], fast[5]
    print(f"\nthe fast loop's time outside stepSimulation, per tick ({ticks:.0f} ticks a step):")
    for name, values in parts.items():
        print(f"  {name:26s} {np.median(values) * 1e6:6.2f} us")
    rest = outside - sum(np.median(values) for values in parts.values())
    print(f"  {'the rest':26s} {rest * 1e6:6.2f} us  (the controller's arithmetic, the loop)")
    print(f"  {'all':26s} {outside * 1e6:6.2f} us, against {fast[2] / ticks * 1e6:.2f} us inside")
    print(f"the same loop with stepSimulation doing nothing: "
          f"{without_physics(breakdown_env) * 1e6:.2f} us a tick")
    for env in (*envs.values(), breakdown_env, step_ends_env):
        env.close()


if __name__ == "__main__":
    main()
