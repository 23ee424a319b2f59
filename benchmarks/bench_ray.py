"""What train.py --ray costs beyond --workers, and what a cluster would need for Fig. 5a.

1. Start-up: the wall time of one command that trains two tiny runs (Pendulum-v1, 40
   steps), with `--ray` (a local Ray: start, ship the code, start the workers) and with
   `--workers 2`, alternately, `--repeats` times each.
2. Per checkpoint: a Ray task sends snapshots of a run folder's size to the Mailbox (what
   a run does after every checkpoint, while its training waits), and the driver takes
   them and writes them into a folder (what the driver does every 0.5 s). Sizes: a real
   run folder (`--folder`), or a SAC run's at the paper's sizes (9.2 MB, mostly the
   replay buffer in the checkpoint).
3. A projection, not a measurement: the full Fig. 5a set (9 runs) on N machines of
   `--cores` cores, one run per core, from the per-run times that bench_budget measured
   on this machine (`--run-minutes`, `--slowdown`) plus the overheads measured above.
   Over a network a put takes longer than on one machine: at 1 Gbit/s, 9 MB is 75 ms.

Usage, from the repository root (needs requirements-ray.txt):
    python -m benchmarks.bench_ray [--repeats 2] [--snapshots 20] [--folder RUN]
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ray

from services import cluster
from services import folder_contract
from benchmarks.bench_budget import makespan

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--algo", "sac", "--env", "Pendulum-v1", "--seeds", "0", "1", "--steps", "40",
        "--set", "eval_every=10", "--set", "eval_episodes=1", "--set", "update_after=5",
        "--set", "hidden=16,16", "--set", "batch_size=4"]
SAC_FOLDER = {"config.json": 800, "progress.csv": 9_000, "checkpoint.pt": 9_212_854,
              "learning_curve.png": 28_000}              # bytes, a 3000-step SAC run
CHECKPOINTS_PER_RUN = {"ddpg": 40, "sac": 40, "ppo": 50}  # Fig. 5a: every 500 steps


def command_time(where, out):
    t0 = time.time()
    result = subprocess.run([sys.executable, "train.py", *TINY, *where, "--out", out],
                            cwd=ROOT, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"train.py {' '.join(where)} failed:\n{result.stderr[-2000:]}")
    return time.time() - t0


@ray.remote
def send(mailbox, files, n):
    """Seconds per put of `files` from a task, as a run pays after each checkpoint."""
    ray.get(mailbox.register.remote("bench", files))
    attempt, _ = ray.get(mailbox.begin.remote("bench"))
    t0 = time.time()
    for _ in range(n):
        ray.get(mailbox.put.remote("bench", attempt, files))
    return (time.time() - t0) / n


def transfer_time(files, n):
    """(seconds per put in a task, seconds per take and write on the driver)."""
    ray.init(include_dashboard=False, logging_level="error",
             runtime_env={"working_dir": str(ROOT), "excludes": cluster.NOT_SHIPPED})
    try:
        mailbox = cluster.Mailbox.remote()
        put = ray.get(send.remote(mailbox, files, n))
        with tempfile.TemporaryDirectory() as folder:
            t0 = time.time()
            for _ in range(n):
                ray.get(mailbox.put.remote("bench", 0, files))
                for name, data in ray.get(mailbox.take.remote())["bench"].items():
                    folder_contract.write_atomically(Path(folder) / name, data)
            take = (time.time() - t0) / n - put       # minus the put it needed
        return put, max(take, 0.0)
    finally:
        ray.shutdown()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=2, help="start-up timings of each kind")
    p.add_argument("--snapshots", type=int, default=20, help="snapshots sent and taken")
    p.add_argument("--folder", help="a run folder whose files set the snapshot size")
    p.add_argument("--cores", type=int, default=2, help="cores per machine of the projection")
    p.add_argument("--run-minutes", default="ddpg=11.6,sac=12.9,ppo=10.0",
                   help="minutes of one Fig. 5a run per algorithm (docs/performance.md, "
                        "bench_budget on a 2-core laptop)")
    p.add_argument("--slowdown", type=float, default=1.06,
                   help="wall time of runs side by side on one machine against alone "
                        "(docs/performance.md, bench_budget --pair)")
    args = p.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")

    with tempfile.TemporaryDirectory() as tmp:
        times = {"--ray": [], "--workers 2": []}
        for k in range(args.repeats):
            for where in times:
                times[where].append(command_time(where.split(), Path(tmp) / f"{k}{where[2]}"))
    ray_s, local_s = min(times["--ray"]), min(times["--workers 2"])
    print(f"two tiny runs, one command (best of {args.repeats}): --ray {ray_s:.1f} s, "
          f"--workers 2 {local_s:.1f} s: Ray's start-up {ray_s - local_s:+.1f} s per command")

    files = (cluster.files_of(Path(args.folder)) if args.folder
             else {name: os.urandom(size) for name, size in SAC_FOLDER.items()})
    mb = sum(map(len, files.values())) / 1e6
    put, take = transfer_time(files, args.snapshots)
    print(f"per checkpoint ({mb:.1f} MB, {args.snapshots} snapshots): the run waits "
          f"{put * 1e3:.0f} ms for its put; the driver takes and writes in {take * 1e3:.0f} ms")

    minutes = {a: float(m) for a, _, m in (i.partition("=") for i in args.run_minutes.split(","))}
    runs = [60 * minutes[a] * args.slowdown + CHECKPOINTS_PER_RUN[a] * put
            for a in minutes for _ in range(3)]
    print(f"\nprojection (not measured): Fig. 5a, 9 runs, one per core of {args.cores}-core "
          f"machines: {args.run_minutes} min per run, x{args.slowdown} side by side, plus "
          f"{put * 1e3:.0f} ms per checkpoint and {ray_s - local_s:.0f} s of start-up")
    for machines in (1, 2, 3, 4, 5):
        wall = makespan(runs, machines * args.cores) + (ray_s - local_s)
        print(f"  {machines} machine(s), {machines * args.cores:2d} cores: {wall / 60:5.1f} min")


if __name__ == "__main__":
    main()
