"""`python train.py ...` and `python evaluate.py ...` for the tests, as forks of a process
that has done their imports once.

Such a command spends 2-3 s importing torch, its compiler (torch.optim imports it at the
first optimizer), matplotlib, gymnasium and pybullet before it does anything, and the
tests run some sixty of them. Here multiprocessing's fork server imports all that once
per pytest worker, and each command is a fork of it running the script's main(argv), as
`if __name__ == "__main__"` does: a process of its own, with its pid, signals (Ctrl-C,
SIGTERM, the KILL_AT_SAVE SIGKILL), exit status, working folder, environment, stdout and
stderr. What it leaves out is the interpreter's start-up, and so anything that acts only
there: the environment a command gets must not change PYTHON* variables (PYTHONPATH
would change what can be imported); tests of that run real interpreters. Where the system
cannot fork (Windows), Interpreted runs each command in a new interpreter instead.
"""
import multiprocessing
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot   # noqa: F401 (imported for the forks)
import torch._dynamo       # noqa: F401 (imported for the forks)

import evaluate
import figures
from services import numerics
from tests.system import POSIX
import train

ROOT = Path(__file__).resolve().parents[1]
# How long a test waits on a command (or on a file it must write) before it calls it hung:
# a guard, never a measure of speed, so generous. Beside two trainings on a 2-core machine,
# test_cluster.py's Ray runs took 191 s to their first checkpoint (its Ctrl-C test) and
# 360-450 s to the end (its kill-and-retry test), and more than 600 s with a test suite
# running beside them as well.
HUNG_AFTER_S = 1200
SCRIPTS = {"train.py": train, "evaluate.py": evaluate, "figures.py": figures}
# Where the system has no fork server (Windows; tests/system.py), each command runs in an
# interpreter of its own instead (Interpreted): slower, the same results.
FORKS = POSIX and "forkserver" in multiprocessing.get_all_start_methods()
if FORKS:
    _SERVER = multiprocessing.get_context("forkserver")
    _SERVER.set_forkserver_preload([__name__])   # the server imports this module, so all the above
# What acts only as an interpreter starts or as a library loads: PYTHON* variables, and the
# numerics settings (services/numerics.py), which the fork server's torch and numpy were loaded with.
_AT_START = tuple(["PYTHON", numerics.VARIABLE, *numerics.PORTABLE])
_START_ENV = {k: v for k, v in os.environ.items() if k.startswith(_AT_START)}


def _main(script, argv, cwd, env, out, err):
    """In the fork: the script's main(argv) in cwd with env, stdout and stderr to files."""
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    for fd, path in ((1, out), (2, err)):
        file = os.open(path, os.O_WRONLY | os.O_TRUNC)
        os.dup2(file, fd)
        os.close(file)
    sys.argv = [script, *argv]
    sys.exit(SCRIPTS[script].main(argv))      # the exit status, as the script's last line


class Forked:
    """A running command, with the parts of subprocess.Popen the tests use."""

    def __init__(self, script, *args, cwd=ROOT, env=None):
        if script not in SCRIPTS:
            raise ValueError(f"forked runs {sorted(SCRIPTS)}, not {script!r}")
        env = dict(os.environ if env is None else env)
        if {k: v for k, v in env.items() if k.startswith(_AT_START)} != _START_ENV:
            raise ValueError("a fork keeps the interpreter's PYTHON* variables and its "
                             "numerics; run sys.executable for a command that changes them")
        self._files = [tempfile.mkstemp(prefix="forked-", suffix=f".{name}")
                       for name in ("out", "err")]
        for fd, _ in self._files:
            os.close(fd)
        self._process = _SERVER.Process(target=_main, args=(
            script, [str(a) for a in args], str(cwd), env, *(path for _, path in self._files)))
        self._process.start()
        self.pid = self._process.pid
        self.returncode = None

    def poll(self):
        if self.returncode is None and not self._process.is_alive():
            self._process.join()
            self.returncode = self._process.exitcode
        return self.returncode

    def send_signal(self, signum):
        os.kill(self.pid, signum)

    def communicate(self, timeout=None):
        """Wait for the end (subprocess.TimeoutExpired after timeout s, the command killed);
        return its (stdout, stderr)."""
        self._process.join(timeout)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
            raise subprocess.TimeoutExpired(self._process.name, timeout)
        self.poll()
        texts = []
        for _, path in self._files:
            texts.append(Path(path).read_text())
            os.remove(path)
        return tuple(texts)


class Interpreted:
    """Forked's stand-in where there is no fork server: the command in a new interpreter."""

    def __init__(self, script, *args, cwd=ROOT, env=None):
        if script not in SCRIPTS:
            raise ValueError(f"forked runs {sorted(SCRIPTS)}, not {script!r}")
        self._files = [tempfile.TemporaryFile("w+") for _ in ("out", "err")]  # never a full pipe
        self._process = subprocess.Popen([sys.executable, str(ROOT / script), *map(str, args)],
                                         cwd=cwd, env=env, stdout=self._files[0],
                                         stderr=self._files[1], text=True)
        self.pid = self._process.pid

    @property
    def returncode(self):
        return self._process.returncode

    def poll(self):
        return self._process.poll()

    def send_signal(self, signum):
        self._process.send_signal(signum)

    def communicate(self, timeout=None):
        """As Forked.communicate."""
        try:
            self._process.wait(timeout)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
            raise
        texts = []
        for file in self._files:
            file.seek(0)
            texts.append(file.read())
            file.close()
        return tuple(texts)


Command = Forked if FORKS else Interpreted


def run(script, *args, cwd=ROOT, env=None, timeout=HUNG_AFTER_S):
    """subprocess.run([sys.executable, script, *args], capture_output=True, text=True), forked
    (or, where the system cannot fork, in a new interpreter)."""
    command = Command(script, *args, cwd=cwd, env=env)
    out, err = command.communicate(timeout)
    return subprocess.CompletedProcess([script, *map(str, args)], command.returncode, out, err)
