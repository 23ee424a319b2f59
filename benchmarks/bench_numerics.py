"""What portable numerics cost against native ones (services/numerics.py), per algorithm.

Each mode runs in a fresh interpreter (the settings act only as torch and numpy load),
the modes alternating round after round on the same machine. Each measures, with
benchmarks/bench_budget.py's timers inside each algorithm's own train() on
Laelaps-Ramp10-v0 (the paper's sizes, one torch thread), per env step: the update (DDPG
and SAC: one per step; PPO: its rollout's epochs, counted per step), the simulation, and
the whole training step (simulation, update and the rest), and each validation. The
figures are the medians over the rounds; the ratio is portable / native.

Usage, from the repository root:
    python -m benchmarks.bench_numerics [--steps 600] [--rounds 2]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

from services import numerics

ALGOS = ("ddpg", "sac", "ppo")
PARTS = ("update", "sim", "step", "validation")


def child(steps):
    """In the child: the costs of each algorithm in this process's mode, as JSON."""
    import torch

    from benchmarks import bench_budget
    bench_budget.warm_up()
    costs = {}
    for algo in ALGOS:
        c = bench_budget.measure(algo, steps)
        costs[algo] = {"update": c["update"], "sim": c["sim"],
                       "step": c["sim"] + c["update"] + c["rest"], "validation": c["validation"]}
    print(json.dumps({"record": numerics.record(), "torch": torch.__version__, "costs": costs,
                      "mkl_cbwr": os.environ.get("MKL_CBWR")}))


def run_mode(mode, steps):
    done = subprocess.run([sys.executable, "-m", "benchmarks.bench_numerics", "--child",
                           "--steps", str(steps)], env=numerics.environ(mode),
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600, help="env steps of each train()")
    parser.add_argument("--rounds", type=int, default=2, help="runs of each mode, alternating")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return child(args.steps)
    results = {"native": [], "portable": []}
    for _ in range(args.rounds):
        for mode in results:
            results[mode].append(run_mode(mode, args.steps))
    for mode, runs in results.items():
        r = runs[0]["record"]
        print(f"{mode:8s}: torch {runs[0]['torch']}, CPU {r['cpu']}, torch capability "
              f"{r['torch_cpu_capability']}, {r['torch_threads']} thread(s), MKL_CBWR "
              f"{runs[0]['mkl_cbwr']}")
    print(f"per env step, median of {args.rounds} round(s) of {args.steps} steps; "
          "ratio = portable / native")
    print(f"{'algo':5s} " + "  ".join(f"{part:>26s}" for part in PARTS))
    for algo in ALGOS:
        cells = []
        for part in PARTS:
            native, portable = (statistics.median(run["costs"][algo][part] for run in runs)
                                for runs in results.values())
            cells.append(f"{native * 1e3:7.1f} / {portable * 1e3:7.1f} ms {portable / native:4.2f}x")
        print(f"{algo:5s} " + "  ".join(f"{cell:>26s}" for cell in cells))


if __name__ == "__main__":
    main()
