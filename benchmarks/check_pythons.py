"""Do the README's two commands work on every Python it names? For each interpreter: a
fresh clone of this checkout, a fresh venv, the README's install command and its test
command, timed; then a short SAC run whose progress.csv is compared, every column but the
wall clock's, with the same run under the Python that runs this script.

It takes what a new user's machine takes: pip downloads what it lacks (torch's CUDA build
where no CPU build is provided: several GB) and builds pybullet where it has no wheel
(Python 3.12 and 3.13: a C++ compiler, 10-20 minutes on 2 cores). Keep WORK on a disk
with room: about 6 GB per interpreter.

Usage, from the repository root:
    python -m benchmarks.check_pythons [--python python3.10 python3.12 ...] [--steps 1000]
                                       [--no-tests] [--work DIR]
"""
import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from algos.disk import read_progress_csv
from algos.training_run import WALL_CLOCK

ROOT = Path(__file__).resolve().parents[1]
PYTHONS = ("python3.10", "python3.11", "python3.12", "python3.13")   # README, "Which systems"


def quickstart():
    """(install, test) of the README's Quickstart: the test command's two halves."""
    section = (ROOT / "README.md").read_text().split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    test = next(c for c in re.findall(r"```bash\n(.+?)\n```", section) if "pytest" in c)
    install, _, run = test.partition(" && ")
    return install, run


def timed(command, cwd, env_bin, log):
    """(exit status, seconds) of a shell command run with env_bin first on PATH."""
    t0 = time.time()
    with open(log, "w") as out:
        status = subprocess.run(command, shell=True, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                                env={"PATH": f"{env_bin}:/usr/bin:/bin", "HOME": str(Path.home()),
                                     "LANG": "C.UTF-8"}).returncode
    return status, time.time() - t0


def progress_rows(path):
    """The rows of a progress.csv, every column but the wall clock's."""
    return [{k: v for k, v in row.items() if k not in WALL_CLOCK}
            for row in read_progress_csv(path)[1]]


def short_run(cwd, env_bin, steps, out, log):
    command = f"python train.py --algo sac --steps {steps} --out {out}"
    status, seconds = timed(command, cwd, env_bin, log)
    return (progress_rows(Path(out) / "progress.csv") if status == 0 else None), seconds


def check(python, work, steps, tests, reference):
    """One line of the table for one interpreter."""
    found = shutil.which(python) and subprocess.run([python, "--version"], capture_output=True,
                                                    text=True)
    if not found or found.returncode:
        return f"{python}: not found (a path to the interpreter also works)"
    version = found.stdout.strip()
    here = Path(work) / Path(python).name
    subprocess.run(["git", "clone", "-q", str(ROOT), str(here / "repo")], check=True)
    subprocess.run([python, "-m", "venv", str(here / "venv")], check=True)
    env_bin, repo = here / "venv" / "bin", here / "repo"
    install, test = quickstart()
    status, t_install = timed(install, repo, env_bin, here / "install.log")
    if status:
        return f"{version}: install failed after {t_install:.0f} s ({here / 'install.log'})"
    line = f"{version}: install {t_install / 60:.1f} min"
    if tests:
        status, t_test = timed(test, repo, env_bin, here / "test.log")
        tail = (here / "test.log").read_text().strip().splitlines()[-1:]
        line += f", tests {t_test / 60:.1f} min (exit {status}: {' '.join(tail)})"
    rows, _ = short_run(repo, env_bin, steps, here / "run", here / "run.log")
    same = ("failed" if rows is None else "the same bit for bit" if rows == reference
            else "different")
    return line + f", SAC {steps} steps: {same}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--python", nargs="+", default=PYTHONS, help="interpreters to check")
    ap.add_argument("--steps", type=int, default=1000, help="env steps of the compared run")
    ap.add_argument("--no-tests", action="store_true", help="install and compare only")
    ap.add_argument("--work", help="where the clones and venvs go (default: a temporary folder)")
    args = ap.parse_args(argv)
    work = Path(args.work or tempfile.mkdtemp(prefix="check-pythons-"))
    with tempfile.TemporaryDirectory() as tmp:
        reference, seconds = short_run(ROOT, Path(sys.executable).parent, args.steps,
                                       Path(tmp) / "run", Path(tmp) / "run.log")
    if reference is None:
        sys.exit(f"the reference run under {sys.executable} failed")
    print(f"reference: {sys.version.split()[0]} ({sys.executable}), SAC {args.steps} steps "
          f"in {seconds:.0f} s; clones and venvs under {work}", flush=True)
    for python in args.python:
        print(check(python, work, args.steps, not args.no_tests, reference), flush=True)


if __name__ == "__main__":
    main()
