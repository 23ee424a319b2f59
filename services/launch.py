"""Launching training runs into run folders, for the command lines and the Ray backend
alike: `run` trains one run into its locked folder and returns an exit status, `run_many`
runs several in worker processes on this machine, `Progress` is the line each prints.
train.py (the command line) and services/cluster.py (Ray tasks) both call these; neither
imports the other.
"""
import multiprocessing
import os
import signal
import sys
import time
from pathlib import Path

from services import numerics

numerics.configure()           # before torch loads: a spawned worker starts here

import gymnasium as gym
import torch

import envs  # noqa: F401  (registers the Laelaps env ids)
from envs import baselines
from services import plots
from services import folder_contract
from algos import ALGOS
from algos.core import Diverged
from algos.disk import CHECKPOINT, PROGRESS, CheckpointError, ProgressLog, load_checkpoint
from algos.training_run import STOP_SIGNALS
from services.cli import UsageError
from services.folder_contract import LEARNING_CURVE


# --- Progress on the terminal ---------------------------------------------------------------------
class Progress:
    """A progress line: steps, steps per second, the latest validation, time left.

    On a terminal it redraws one line; elsewhere (a log file, a worker) it prints one line
    per validation. With a TensorBoard writer, each validation row goes there too.
    """

    def __init__(self, name, total, interactive, writer=None, hook=None):
        self.name, self.total, self.interactive, self.writer = name, total, interactive, writer
        self.hook = hook
        self.start_step, self.t0, self.last_draw, self.latest = None, time.time(), 0.0, None

    def __call__(self, step, row):
        """Draw; then the hook's answer (a Ray task's: the driver's stop, if any)."""
        self.draw(step, row)
        return self.hook(step, row) if self.hook is not None else None

    def draw(self, step, row):
        if self.start_step is None:             # the first call comes after the first step
            self.start_step = step - 1
        if row is not None:
            self.latest = row
            if self.writer is not None:         # the same row; progress.csv stays the record
                for key, value in row.items():
                    if key != "step":
                        self.writer.add_scalar(key, value, step)
                self.writer.flush()
        now = time.time()
        if not (row is not None or (self.interactive and now - self.last_draw > 0.25)):
            return
        self.last_draw = now
        rate = (step - self.start_step) / max(now - self.t0, 1e-9)
        left = (self.total - step) / rate if rate > 0 else float("nan")
        latest = (f"eval {self.latest['eval_return']:8.3f} @ {int(self.latest['step'])}"
                  if self.latest else "eval -")
        line = (f"{self.name} | {step}/{self.total} steps | {rate:6.1f} steps/s | {latest} | "
                f"left {int(left // 60)}m{int(left % 60):02d}s")
        if self.interactive:
            print("\r" + line, end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)


# --- One run ------------------------------------------------------------------------------------
def run(algo, env_id, cfg, run_dir, resume, interactive, tensorboard=False, hook=None,
        shown_as=None):
    """Train one run into run_dir, holding its lock. Returns 0; 128 + the signal's number
    after Ctrl-C or SIGTERM (a checkpoint is saved); 1 if the training diverged or a write
    failed (the last checkpoint is kept); 2 if another process trains run_dir. With
    tensorboard, the validation rows also go to run_dir/tensorboard/. hook(step, row) is
    called after every step (as Progress says). Messages name the folder shown_as (a Ray
    task trains a copy of it), or run_dir."""
    train_fn = ALGOS[algo].train
    run_dir = Path(run_dir)
    try:
        with folder_contract.locked(run_dir):
            folder_contract.remove_orphans(run_dir)
            if not resume:
                # A run whose first checkpoint was never written (killed in its first save)
                # starts again: the row it may have written is written again.
                ProgressLog(run_dir).resume_at(0)
            return _train(train_fn, algo, env_id, cfg, run_dir, resume, interactive, tensorboard,
                          hook, shown_as or run_dir)
    except UsageError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


def _train(train_fn, algo, env_id, cfg, run_dir, resume, interactive, tensorboard, hook, shown):
    writer = None
    if tensorboard:
        from torch.utils.tensorboard import SummaryWriter   # optional: checked by plan()
        writer = SummaryWriter(log_dir=str(run_dir / "tensorboard"))
    progress = Progress(f"{algo} {env_id} s{cfg.seed}", cfg.total_steps, interactive, writer,
                        hook)
    t0 = time.time()
    try:
        train_fn(lambda: gym.make(env_id), cfg, run_dir=run_dir, resume=resume, progress=progress)
    except KeyboardInterrupt as stop:
        # A second signal may have cut the save short: say what is on disk, not what was meant.
        name = stop.args[0] if stop.args else "SIGINT"
        print(f"\ninterrupted ({name}): {kept_checkpoint(run_dir, algo)} is kept in {shown}\n"
              f"resume with: python train.py --resume {shown}{native_flag()}", file=sys.stderr)
        return 128 + signal.Signals[name].value
    except CheckpointError as err:
        print(f"error: cannot resume {shown}: {err}", file=sys.stderr)
        return 2
    except (Diverged, OSError) as err:
        print(f"\nerror: {algo} run {shown} stopped: {err}; {kept_checkpoint(run_dir, algo)} "
              "is kept", file=sys.stderr)
        return 1
    finally:
        if writer is not None:
            writer.close()
        rows = folder_contract.read_progress(run_dir) if (run_dir / PROGRESS).exists() else []
        if rows:
            try:
                plots.learning_curves({algo: [run_dir]}, run_dir / LEARNING_CURVE,
                                      title=f"{algo} on {env_id}, seed {cfg.seed}",
                                      levels=baselines.validation_levels(env_id,
                                                                         cfg.eval_episodes))
            except KeyboardInterrupt:       # one more Ctrl-C: no figure, the run is whole
                pass
    best = max(rows, key=lambda r: r["eval_return"])
    if interactive:
        print(file=sys.stderr)
    print(f"done: {algo} on {env_id}, seed {cfg.seed}: last validation return "
          f"{rows[-1]['eval_return']:.3f}, best {best['eval_return']:.3f} at step {int(best['step'])}, "
          f"wall time {time.time() - t0:.0f} s\nfiles: {shown}/ (config.json, progress.csv, "
          f"{CHECKPOINT}, {LEARNING_CURVE})")
    return 0


def kept_checkpoint(run_dir, algo):
    """What a stopped run has on disk, for its last message."""
    try:
        step = load_checkpoint(run_dir / CHECKPOINT, algo, peek=True)["step"]
        return f"the checkpoint of step {step}"
    except (OSError, ValueError):
        return "no checkpoint (a resume starts it at step 0)"


def worker(algo, env_id, cfg, run_dir, resume, tensorboard):
    # Its own process group: a Ctrl-C at the terminal reaches the parent alone, which
    # passes it on to each worker once (run_many). Otherwise a worker would get the
    # terminal's and the parent's, and a second signal interrupts without a checkpoint.
    os.setpgrp()
    torch.set_num_threads(1)            # parallel runs: one core each
    sys.exit(run(algo, env_id, cfg, run_dir, resume, interactive=False, tensorboard=tensorboard))


def run_many(jobs, workers, tensorboard, resume_command):
    """Run (algo, env_id, cfg, run_dir, resume) jobs in up to `workers` processes.

    Ctrl-C or SIGTERM of this process is passed on to every running worker, each of which
    saves its checkpoint and stops; no new run starts; the command that resumes all of
    them is printed.
    """
    # One thread per worker for numpy's BLAS too (torch's is set in `worker`): a spawned
    # interpreter reads these at import. Workers with numpy's default BLAS threads trained
    # slower (docs/performance.md).
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    ctx = multiprocessing.get_context("spawn")
    pending, running, codes = list(jobs), [], []
    stopped, passed_on = [], {}           # signals received; how many each worker was sent
    previous = {s: signal.signal(s, lambda signum, frame: stopped.append(signum))
                for s in STOP_SIGNALS}
    try:
        while running or (pending and not stopped):
            while pending and not stopped and len(running) < workers:
                proc = ctx.Process(target=worker, args=(*pending.pop(0), tensorboard))
                proc.start()
                running.append(proc)
            for proc in running[:]:
                # Trap: on Windows os.kill ends a process at once, with no checkpoint; there
                # every worker of the console gets the Ctrl-C itself, so none is passed on.
                for signum in stopped[passed_on.setdefault(proc.pid, 0):] if os.name != "nt" else ():
                    os.kill(proc.pid, signum)
                passed_on[proc.pid] = len(stopped)
                if not proc.is_alive():
                    codes.append(proc.exitcode)
                    running.remove(proc)
            time.sleep(0.2)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if stopped:
        print(f"\ninterrupted ({signal.Signals(stopped[0]).name}): resume every run with: "
              f"{resume_command}", file=sys.stderr)
        return 128 + stopped[0]
    return 0 if all(code == 0 for code in codes) else 1


def native_flag():
    """What a printed command needs to compute as this one does."""
    return " --native" if numerics.mode() == "native" else ""
