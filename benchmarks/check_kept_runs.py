"""Do the kept runs come back? Retrain the first steps of run folders from their config.json
and compare the rows, every column but the wall clock's, bit for bit.

A run made in portable numerics (config.json's "numerics") must come back on every x86-64
CPU with AVX2 and FMA; one made natively comes back only on a CPU like the one that made it,
and is reported as such without retraining. By default one run of each experiment folder
of the rerun (docs/results/rerun/, the verdicts' runs) and of the earlier runs
(docs/results/runs/), per algorithm the first by name, its first 1000 steps: two
validation rows. A peer's runs (peer-sb3/, benchmarks/peer_sb3.py) are Stable-Baselines3's,
not train.py's: they are not retrained here.

Usage, from the repository root:
    python -m benchmarks.check_kept_runs [--steps 1000] [RUN_DIR ...]
"""
import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from services import numerics

numerics.configure()                 # before torch loads: portable, as the README's commands

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402

import envs  # noqa: E402,F401  (registers the Laelaps env ids)
from services import folder_contract  # noqa: E402
from services.cli import UsageError  # noqa: E402
from algos import ALGOS  # noqa: E402
from algos.training_run import WALL_CLOCK

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
KEPT = (RESULTS / "rerun", RESULTS / "runs")


def is_peer_run(run_dir):
    """A peer's run (an experiment folder peer-*/, benchmarks/peer_sb3.py): not train.py's."""
    return Path(run_dir).resolve().parent.name.startswith("peer-")


def default_sample():
    """Of each experiment folder of KEPT, per algorithm the first run folder by name."""
    first = {}
    for kept in KEPT:
        for run in sorted(p.parent for p in kept.glob("*/*/config.json")):
            if is_peer_run(run):
                continue
            first.setdefault((run.parent, run.name.split("-")[0]), run)
    return list(first.values())


def check(run_dir, steps):
    """(verdict, seconds): "same", "differs at step N (column)" or why it was not retrained."""
    if is_peer_run(run_dir):
        return "a peer's run (benchmarks/peer_sb3.py), not train.py's: not retrained", 0.0
    settings = folder_contract.read_settings(run_dir)
    made = settings.get("numerics", {}).get("mode", "native")
    if made != "portable":
        cpu = settings.get("numerics", {}).get("cpu", "an unrecorded CPU")
        return f"made in {made} numerics on {cpu}: not retrained", 0.0
    kept = [r for r in folder_contract.read_progress(run_dir) if r["step"] <= steps]
    cfg = dataclasses.replace(settings["config"], total_steps=steps)
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        rows = ALGOS[settings["algo"]].train(lambda: gym.make(settings["env"]), cfg, run_dir=tmp)
    seconds = time.time() - t0
    if len(rows) != len(kept):
        return f"differs: {len(rows)} rows against {len(kept)}", seconds
    for new, old in zip(rows, kept):
        for column, value in old.items():
            if column not in WALL_CLOCK and not (value == new[column] or value != value
                                                 and new[column] != new[column]):
                return f"differs at step {int(old['step'])} ({column})", seconds
    return f"same ({len(rows)} rows)", seconds


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="*", type=Path, help="run folders (default: a sample of the "
                                                      "kept ones)")
    p.add_argument("--steps", type=int, default=1000, help="steps retrained per run")
    args = p.parse_args()
    torch.set_num_threads(1)            # as the runs were made: one thread, portable numerics
    failed = 0
    for run_dir in args.runs or default_sample():
        try:
            verdict, seconds = check(run_dir, args.steps)
        except UsageError as err:               # not a run folder, or a broken one
            print(f"error: {err}", file=sys.stderr)
            return 2
        failed += verdict.startswith("differs")
        print(f"{run_dir}: {verdict}" + (f" in {seconds:.0f} s" if seconds else ""), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
