"""Runs as Ray tasks (train.py --ray): on this machine or on a cluster, same run folders.

Imported only when --ray is given: Ray is an optional dependency (requirements-ray.txt).

    driver (train.py, the machine where the command was given)        a Ray worker, any node
    ---------------------------------------------------------        -----------------------
    holds every run folder's lock under --out
    registers each folder's files with the Mailbox  -------------->  begin(): attempt k, the
    submits one task per run (--cpus-per-run, a GPU                  latest files; trains in
    with --device cuda)                                              a scratch folder
    every 0.5 s: takes the new snapshots from the   <--------------  after every validation
    Mailbox, writes them into the run folders                        row and checkpoint, and
    (progress.csv first, then checkpoint.pt)                         at the end: put(files)

The worker's run folder comes back at every checkpoint, whether or not the nodes share a
file system. A task whose worker or node dies is retried by Ray (max_retries); the retry
asks the Mailbox for the latest files that came back and resumes from that checkpoint,
so a death costs at most the steps since it. The Mailbox numbers the attempts of each run
and keeps only the newest attempt's snapshots, so a lost attempt that still writes can
never mix its rows into the folder. progress.csv and checkpoint.pt always travel
together, and a resume drops any row past its checkpoint: no step is lost or written twice.

Ctrl-C or SIGTERM of the driver: the Mailbox tells every task to stop, each saves a
checkpoint that comes back, a task not yet started never starts, and the driver prints
the one command that resumes them all.
"""
import logging
import os
import shutil
import signal
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import ray

from services import numerics
from services import folder_contract
from services import launch
from algos.faults import KILL_AT_SAVE
from algos.disk import CHECKPOINT, PROGRESS
from algos.training_run import STOP_SIGNALS
from services.cli import UsageError
from services.folder_contract import CONFIG, LEARNING_CURVE

ROOT = Path(__file__).resolve().parents[1]     # the repository, shipped to the workers
# What a run folder holds that comes back, in the order it is written on the driver:
# progress.csv before checkpoint.pt, as the training loop writes them (a row past the
# checkpoint is dropped by a resume; a checkpoint past the rows would lose them).
FILES = (CONFIG, PROGRESS, CHECKPOINT, LEARNING_CURVE)
RETRIES = 3              # a task whose worker or node dies is run again up to 3 times
POLL_S = 1.0             # how often a task asks whether the driver was stopped
# Not shipped to the workers (Ray itself leaves out .git and __pycache__).
NOT_SHIPPED = ["runs", ".pytest_cache", ".venv", "venv", "*.pt"]


def files_of(run_dir):
    """{name: bytes} of the run folder's files that travel."""
    return {name: (run_dir / name).read_bytes() for name in FILES if (run_dir / name).exists()}


@ray.remote(num_cpus=0)
class Mailbox:
    """The one place driver and tasks meet: each run's latest files, the attempt that may
    write them, the snapshots the driver has not taken yet, and the driver's stop. A run's
    key is its folder on the driver."""

    def __init__(self):
        self.latest, self.attempts, self.new, self.stop = {}, {}, {}, None

    def register(self, key, files):
        self.latest[key], self.attempts[key] = files, -1

    def begin(self, key):
        """(attempt number, the latest files) for a task that starts: a first run, or a
        retry after its worker died."""
        self.attempts[key] += 1
        return self.attempts[key], self.latest[key]

    def put(self, key, attempt, files):
        """Keep an attempt's snapshot for the driver; returns the stop request, if any."""
        if attempt == self.attempts[key]:
            self.latest[key] = self.new[key] = files
        return self.stop

    def take(self):
        new, self.new = self.new, {}
        return new

    def stop_all(self, signal_name):
        self.stop = self.stop or signal_name

    def stopped(self):
        return self.stop

    def retries(self):
        return {key: attempt for key, attempt in self.attempts.items() if attempt > 0}


@ray.remote(max_retries=RETRIES)
def train_task(algo, env_id, cfg, key, mailbox, cpus):
    """One run in a scratch folder of this worker, its files shipped to the Mailbox under
    `key`, the driver's run folder, which its messages name."""
    import torch
    torch.set_num_threads(cpus)
    attempt, files = ray.get(mailbox.begin.remote(key))
    if attempt > 0:
        os.environ.pop(KILL_AT_SAVE, None)        # the tests' kill hook fires once per run
    if ray.get(mailbox.stopped.remote()):
        return None                               # stopped before it started: nothing to do
    scratch = Path(tempfile.mkdtemp(prefix="laelaps-"))
    run_dir = scratch / Path(key).name
    run_dir.mkdir()
    for file, data in files.items():
        (run_dir / file).write_bytes(data)
    last_poll = [time.time()]

    def ship(step, row):
        """Progress hook: the files after each checkpoint; the driver's stop, if any."""
        if row is not None:
            return ray.get(mailbox.put.remote(key, attempt, files_of(run_dir)))
        if time.time() - last_poll[0] > POLL_S:
            last_poll[0] = time.time()
            return ray.get(mailbox.stopped.remote())
        return None

    try:
        code = launch.run(algo, env_id, cfg, run_dir, resume=(run_dir / CHECKPOINT).exists(),
                         interactive=False, hook=ship, shown_as=key)
        ray.get(mailbox.put.remote(key, attempt, files_of(run_dir)))    # with the figure
        return code
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def connect(address, out_dirs, cpus_per_run):
    """ray.init on this machine (address "local") or on a cluster ("auto", "ray://..."),
    with this repository's code shipped to the workers; UsageError if it cannot."""
    excludes = NOT_SHIPPED + [str(Path(d).resolve().relative_to(ROOT)) for d in out_dirs
                              if Path(d).resolve().is_relative_to(ROOT)]
    # The workers compute in the driver's numerics (services/numerics.py): their processes start
    # with its settings, before they load numpy or torch.
    runtime_env = {"working_dir": str(ROOT), "excludes": excludes,
                   "env_vars": {**{var: str(cpus_per_run) for var in
                                   ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")},
                                **numerics.child_env()}}
    # Ray warns at every start that it leaves out .git and __pycache__, which is wanted.
    logging.getLogger("ray._private.runtime_env.working_dir").setLevel(logging.ERROR)
    try:
        ray.init(address=None if address == "local" else address, runtime_env=runtime_env,
                 include_dashboard=False if address == "local" else None,
                 logging_level="warning")
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise UsageError(f"--ray {address}: no Ray to run on ({str(err).splitlines()[0]})") \
            from None


def run_all(jobs, address, cpus_per_run, resume_command):
    """Run (algo, env_id, cfg, run_dir, resume) jobs as Ray tasks; the exit code as run_many's.
    A run folder that cannot be written, or no Ray to connect to: one line, exit 2; every
    run keeps its last checkpoint that came back."""
    try:
        with ExitStack() as held:
            for job in jobs:
                held.enter_context(folder_contract.locked(job[3]))
            connect(address, {job[3].parent for job in jobs}, cpus_per_run)
            try:
                return _drive(jobs, cpus_per_run, resume_command)
            finally:
                ray.shutdown()
    except UsageError as err:
        print(f"error: {err}\nresume with: {resume_command}", file=sys.stderr)
        return 2


def _drive(jobs, cpus_per_run, resume_command):
    mailbox = Mailbox.options(resources={"node:__internal_head__": 0.001}).remote()
    tasks = {}
    for algo, env_id, cfg, run_dir, _ in jobs:
        ray.get(mailbox.register.remote(str(run_dir), files_of(run_dir)))
        gpus = 1 if cfg.device.startswith("cuda") else 0
        ref = train_task.options(num_cpus=cpus_per_run, num_gpus=gpus).remote(
            algo, env_id, cfg, str(run_dir), mailbox, cpus_per_run)
        tasks[ref] = run_dir
    stopped = []
    previous = {s: signal.signal(s, lambda signum, frame: stopped.append(signum))
                for s in STOP_SIGNALS}
    codes = []
    try:
        while tasks:
            if stopped:
                ray.get(mailbox.stop_all.remote(signal.Signals(stopped[0]).name))
            if len(stopped) > 1:        # a second one: stop now, at the last checkpoints back
                for ref in tasks:
                    ray.cancel(ref, force=True)
                tasks = {}
            done, _ = ray.wait(list(tasks), num_returns=1, timeout=0.5) if tasks else ([], [])
            for key, files in ray.get(mailbox.take.remote()).items():
                for file in FILES:
                    if file in files:
                        folder_contract.write_atomically(Path(key) / file, files[file])
            for ref in done:
                codes.append(_result(ref, tasks.pop(ref)))
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    for key, n in ray.get(mailbox.retries.remote()).items():
        print(f"{key}: its worker died, retried {n} time{'s' if n > 1 else ''}, each "
              "time from the last checkpoint that came back", file=sys.stderr)
    if stopped:
        print(f"\ninterrupted ({signal.Signals(stopped[0]).name}): resume every run with: "
              f"{resume_command}", file=sys.stderr)
        return 128 + stopped[0]
    return 0 if all(code in (0, None) for code in codes) else 1


def _result(ref, run_dir):
    """A finished task's exit code; a task that failed for good says why, in one line."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:      # our code raised: not retried
        print(f"error: run {run_dir} failed: {err.cause!r}", file=sys.stderr)
    except ray.exceptions.RayError as err:          # its worker or node died, RETRIES + 1 times
        print(f"error: run {run_dir}: {type(err).__name__} after {RETRIES} retries; its last "
              f"checkpoint that came back is in {run_dir}", file=sys.stderr)
    return 1
