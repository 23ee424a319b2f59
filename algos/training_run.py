"""The machinery of a training run, which a student may skip: Ctrl-C and SIGTERM, the
episode under way (what an exact resume replays), and TrainingRun, which puts them together
with the run's files (algos/disk.py) so that each train() is its algorithm's loop, with
the lines that touch this machinery marked `# plumbing`.
"""
import signal
import sys
import time
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn

from algos import faults
from algos.core import to_env_action, validate
from algos.disk import (CHECKPOINT, ProgressLog, check_resumable, checkpoint_fields,
                        load_checkpoint, load_states, restore_rngs, rng_states,
                        save_checkpoint)


def mean_or_nan(values):
    return float(np.mean(values)) if len(values) else float("nan")


# --- Ctrl-C and SIGTERM -------------------------------------------------------------------------
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)     # Ctrl-C; timeout, schedulers, docker stop


class DeferredInterrupt:
    """Within `with DeferredInterrupt() as stop:`, a first Ctrl-C or SIGTERM only sets
    `stop.requested` (the signal's name), so the training loop can finish its step, save a
    consistent checkpoint and raise KeyboardInterrupt(name); a second one interrupts at once."""

    def __init__(self):
        self.requested = None

    def __enter__(self):
        self.requested = None
        self._previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
        for s in STOP_SIGNALS:
            signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt(self.requested)
        self.requested = signal.Signals(signum).name

    def __exit__(self, *exc):
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        return False


# --- The episode under way: what a resume replays ----------------------------------------
class EpisodeRecorder(gym.Wrapper):
    """The training env, remembering how its current episode began and what was done in it:
    the reset's seed, or the state of the env's generator before an unseeded reset; the
    actions since; the latest observation and the return so far. A checkpoint keeps that
    record (record()), and a resume replays it (replay()) to reach the state the stopped
    run was in, in the middle of an episode, without saving the simulator itself."""

    def __init__(self, env):
        super().__init__(env)
        self.began, self.actions, self.obs, self.ret = None, [], None, 0.0

    def reset(self, *, seed=None, options=None):
        rng = None if seed is not None else self.env.np_random.bit_generator.state  # a copy
        self.began, self.actions = {"seed": seed, "rng": rng}, []
        self.obs, info = self.env.reset(seed=seed, options=options)
        self.ret = 0.0
        return self.obs, info

    def step(self, action):
        self.obs, r, terminated, truncated, info = self.env.step(action)
        self.actions.append(np.array(action, copy=True))
        self.ret = self.ret + r                  # as the loop sums ep_ret: the same float
        return self.obs, r, terminated, truncated, info

    def record(self):
        """The episode under way, as plain checkpoint data."""
        shape = (0, *self.action_space.shape)
        actions = np.stack(self.actions) if self.actions else np.zeros(shape, self.action_space.dtype)
        return {**self.began, "actions": torch.as_tensor(actions),
                "obs": torch.as_tensor(np.asarray(self.obs)), "return": float(self.ret)}

    def replay(self, record):
        """Begin the recorded episode again and take its actions (no policy, no learning).
        Returns (observation, return so far, whether both are the recorded ones bit for bit:
        they are for an env whose reset and step are deterministic given the seed, the
        generator's state and the actions)."""
        if record["seed"] is None:
            self.env.np_random.bit_generator.state = record["rng"]
        self.reset(seed=record["seed"])
        for a in record["actions"].numpy():
            self.step(a)
        same = (np.array_equal(np.asarray(self.obs), record["obs"].numpy())
                and float(self.ret) == record["return"])
        return self.obs, self.ret, same


def plain(value):
    """A number as the Python number it equals (a numpy scalar cannot go into a checkpoint
    that loads with weights_only)."""
    return value.item() if isinstance(value, np.generic) else value


# --- The training run: what every train() shares ---------------------------------------------
# Validation episode k of every run, whatever its training seed, uses seed VALIDATION_SEED + k:
# one fixed set, so that runs of different seeds and algorithms are measured on the same
# episodes and differ by their policies only. (Seed-dependent sets, seed + 10,000 + k,
# overlapped between training seeds 0, 1, 2 and correlated their curves.)
VALIDATION_SEED = 10_000


# The columns of a validation row that come from the wall clock: the only ones two runs
# with the same seed may differ in.
WALL_CLOCK = ("steps_per_s", "updates_per_s", "time")
REDUCERS = {"mean": mean_or_nan,
            "min": lambda values: float(np.min(values)) if len(values) else float("nan"),
            "max": lambda values: float(np.max(values)) if len(values) else float("nan")}


def parameter_counts(parts):
    """{network: number of parameters} of the nn.Modules among the agent's checkpoint parts."""
    agent = parts.get("agent")
    return {name: sum(p.numel() for p in getattr(agent, name).parameters())
            for name in getattr(agent, "PARTS", ()) if isinstance(getattr(agent, name), nn.Module)}


class TrainingRun:
    """The plumbing of a training run, the same for the three algorithms: the training
    and validation envs, the first reset or the resume, the validation schedule,
    progress.csv, checkpoints, Ctrl-C and SIGTERM, the progress callback. What an algorithm
    *is* (act, store, update) stays in its own train(), a plain loop:

        seed_everything(cfg.seed)
        run = TrainingRun(ALGO, env_fn, cfg, run_dir, resume, progress)
        env, rng = run.env, run.rng
        agent, buf = ..., ...
        start, o, ep_ret = run.reset_or_resume(agent=agent, buffer=buf)  # what a checkpoint holds
        with run:                                              # Ctrl-C waits for a step's end
            for t in range(start, cfg.total_steps):
                a = agent.act(o)
                o2, r, terminated, truncated, _ = env.step(to_env_action(a, env.action_space))
                buf.store(o, a, r, o2, terminated)
                o, ep_ret = o2, ep_ret + r
                if terminated or truncated:
                    run.episode_done(ep_ret)
                    o, ep_ret = env.reset()[0], 0.0
                run.record(agent.update(buf.sample(...)))
                if run.validation_due(t + 1):
                    run.validate(t + 1, agent.policy, logged={"loss_q": "mean", ...})
                run.end_step(t + 1)
        return run.finish()

    run_dir: where progress.csv and checkpoint.pt go (None: keep nothing on disk).
    resume: continue from run_dir/checkpoint.pt, exactly: the checkpoint holds every
        part, every random generator (Python's, numpy's, torch's, the algorithm's, the
        env's and its action space's), the statistics gathered since the last row, and the
        episode under way, which start() replays (EpisodeRecorder). For an env whose reset
        and step are deterministic given their seed and actions, the resumed run's rows are
        those of the run that never stopped, bit for bit (docs/run-folders.md).
    progress: called after every env step with (step, row), row being the latest
        validation's log row or None. If it returns a signal's name ("SIGINT",
        "SIGTERM"), the run stops as that signal would stop it (a Ray task's way to pass
        on its driver's Ctrl-C: a Ray worker never sees the signal itself).
    """

    def __init__(self, algo, env_fn, cfg, run_dir=None, resume=False, progress=None):
        self.algo, self.cfg, self.run_dir, self.resumed, self.progress = \
            algo, cfg, run_dir, resume, progress
        self.rng = np.random.default_rng(cfg.seed)
        self.env, self.test_env = EpisodeRecorder(env_fn()), env_fn()
        self.action_space = self.env.action_space
        if not isinstance(self.action_space, gym.spaces.Box):
            raise ValueError(f"{algo.upper()} needs a Box action space, got {self.action_space}")
        self.log, self.step, self.episodes, self.elapsed = ProgressLog(run_dir), 0, 0, 0.0
        self.parts, self.stats, self.train_returns, self.row = {}, [], [], None
        self.signals = DeferredInterrupt()

    def reset_or_resume(self, **parts):
        """Register what a checkpoint holds (name=object with state_dict; None: not in this
        run). Then the first reset, env.reset(seed=cfg.seed); or, on a resume, every part
        loaded back from the checkpoint and the episode under way replayed. Returns the
        step to go on from (0, or the checkpoint's), the observation and the episode's
        return so far."""
        self.parts = {name: part for name, part in parts.items() if part is not None}
        if self.progress is not None:            # a command line run: say what is trained
            print(f"{self.algo}: " + ", ".join(f"{name} {count:,}" for name, count
                                               in parameter_counts(self.parts).items())
                  + " parameters", file=sys.stderr)
        o, ep_ret = self._resume() if self.resumed else self._begin()
        self.t0 = time.time()
        self.last_row_time, self.last_row_step = self.t0, self.step
        return self.step, o, ep_ret

    def _begin(self):
        self.action_space.seed(self.cfg.seed)                # for a wrapper that samples it
        o, _ = self.env.reset(seed=self.cfg.seed)
        return o, 0.0

    def _resume(self):
        path = Path(self.run_dir) / CHECKPOINT
        state = load_checkpoint(path, self.algo)
        check_resumable(state, path)
        with checkpoint_fields():
            self.step, self.episodes = int(state["step"]), int(state["episodes"])
            self.elapsed = float(state["elapsed"])
        load_states(state, self.parts)
        self.log.resume_at(self.step)            # rows after the checkpoint are written again
        with checkpoint_fields():
            # The replay first, the generators after it: an env that drew from numpy's or
            # Python's global generator in the replay has drawn the same numbers before.
            o, ep_ret, same = self.env.replay(state["episode"])
            restore_rngs(state["rngs"], self.rng)
            self.action_space.np_random.bit_generator.state = state["action_space"]
            self.train_returns = list(state["window"]["train_returns"])
            self.stats = list(state["window"]["stats"])
            steps = len(state["episode"]["actions"])
        print(f"resumed at step {self.step}: the episode under way was replayed ({steps} env "
              "steps, no learning) and the run continues exactly as if it had never stopped"
              if same else
              f"warning: resumed at step {self.step}, but replaying the episode under way did "
              "not give back its observation and return: this env's reset or step is not "
              "deterministic given its seed and actions, so the rows from here on may differ "
              "from a run that never stopped", file=sys.stderr)
        return o, ep_ret

    def __enter__(self):
        """From here a first Ctrl-C or SIGTERM only asks to stop: end_step honours it."""
        self.signals.__enter__()
        return self

    def __exit__(self, *exc):
        return self.signals.__exit__(*exc)

    def episode_done(self, ep_ret):
        """An episode ended with return ep_ret: counted, and logged in the next row."""
        self.train_returns.append(ep_ret)
        self.episodes += 1

    def record(self, stats: dict):
        """The statistics of one update, summed up in the next validation row."""
        self.stats.append(stats)

    def validation_due(self, step):
        """Whether env step `step` ends with a validation: every eval_every steps, and the last."""
        return step % self.cfg.eval_every == 0 or step == self.cfg.total_steps

    def validate(self, step, policy, logged):
        """Validate `policy` (obs -> action in [-1, 1]) on the validation episodes, write
        its row to progress.csv (a point of Fig. 5a) and a checkpoint. `logged` maps each
        column to how the updates since the last row are summed up in it: "mean", "min"
        or "max" of the statistic of record() of that name, or (statistic, "mean" | "min"
        | "max")."""
        self.step = step
        self.row = self._validation_row(policy, logged)
        self.log.write(self.row)
        self.train_returns, self.stats = [], []
        self.checkpoint()

    def end_step(self, step):
        """Env step `step` is done: call progress (with the row, if this step validated),
        and on a first Ctrl-C or SIGTERM save a checkpoint and stop (KeyboardInterrupt)."""
        faults.step_done(step)                   # the tests' hook (algos/faults.py)
        self.step, row, self.row = step, self.row, None
        stop = self.signals
        if self.progress is not None:
            stop.requested = stop.requested or self.progress(step, row)
        if stop.requested:
            self.checkpoint()
            raise KeyboardInterrupt(stop.requested)

    def _validation_row(self, policy, logged):
        now = time.time()
        seconds, steps = now - self.last_row_time, self.step - self.last_row_step
        self.last_row_time, self.last_row_step = now, self.step
        eval_return, eval_length = validate(
            self.test_env, lambda o: to_env_action(policy(o), self.action_space),
            self.cfg.eval_episodes, VALIDATION_SEED)
        returns = self.train_returns
        return {"step": self.step, "eval_return": eval_return, "eval_length": eval_length,
                "train_return": mean_or_nan(returns), "train_return_min": REDUCERS["min"](returns),
                "train_return_max": REDUCERS["max"](returns), "episodes": self.episodes,
                **self._summary(logged),
                # Since the last row, before this validation: training's own pace.
                "steps_per_s": steps / seconds, "updates_per_s": len(self.stats) / seconds,
                "time": self.elapsed + time.time() - self.t0}

    def _summary(self, logged):
        """The updates' statistics since the last row, summed up as `logged` says."""
        row = {}
        for column, how in logged.items():
            stat, how = (column, how) if isinstance(how, str) else how
            row[column] = REDUCERS[how]([s[stat] for s in self.stats])
        return row

    def checkpoint(self):
        if self.run_dir is None:
            return
        save_checkpoint(Path(self.run_dir) / CHECKPOINT, {
            "algo": self.algo, "config": asdict(self.cfg), "step": self.step,
            "episodes": self.episodes, "elapsed": self.elapsed + time.time() - self.t0,
            **{name: part.state_dict() for name, part in self.parts.items()},
            "rngs": rng_states(self.rng),
            "action_space": self.action_space.np_random.bit_generator.state,
            "episode": self.env.record(),
            # What the next row sums up: the episodes ended and the updates made since the last.
            "window": {"train_returns": [plain(r) for r in self.train_returns],
                       "stats": [{k: plain(v) for k, v in u.items()} for u in self.stats]}})

    def finish(self):
        """Close both envs; returns the rows logged."""
        self.env.close()
        self.test_env.close()
        return self.log.rows
