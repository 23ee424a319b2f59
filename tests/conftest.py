"""The tests compute in portable numerics, the commands' default (services/numerics.py), so that a
number they assert is the same on every CPU; and on one torch thread: the networks here are
small, where a second thread costs more than it gains, and the suite must leave the
machine's other core alone.

And the longest test files first. With -n, xdist hands whole files (--dist loadfile) to
whichever worker is free, in the order of the collection (--no-loadscope-reorder, in
pyproject.toml). Started last, a file of two minutes leaves one worker running it alone
at the end; started first, the short files fill in around it.
"""
from services import numerics

numerics.configure()      # before numpy and torch load: LAELAPS_NUMERICS=native to compare

import os

import pytest
import torch

from tests.system import AS_SYSTEM, POSIX

torch.set_num_threads(1)
AS_MACHINE = "LAELAPS_TESTS_AS_MACHINE"

# Seconds per file in one run of the suite on 2 cores (python -m pytest -n auto
# --durations=0, summed per file; a 2-core AMD EPYC); every file not named here takes
# under 40 s.
LONGEST_FIRST = ("test_train.py",          # 156 s
                 "test_lab_exercises.py",  # 154 s
                 "test_cluster.py",        # 121 s
                 "test_labs.py",           # 115 s
                 "test_run_folder.py",     # 78 s
                 "test_results.py")        # 70 s


def pytest_collection_modifyitems(items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file's order stays
    # The recorded bits hold on Linux x86-64 CPUs with AVX2 and FMA (services/numerics.py);
    # elsewhere the tests that compare with them skip, saying why, and the rest still run.
    # LAELAPS_TESTS_AS_MACHINE=aarch64 makes the check believe it runs on such a machine.
    why = numerics.why_bits_differ(machine=os.environ.get(AS_MACHINE))
    if why:
        skip = pytest.mark.skip(reason=f"recorded bits not expected here: {why}")
        for item in items:
            if item.get_closest_marker("recorded_bits"):
                item.add_marker(skip)
    # Killing a process or signalling another one as POSIX does, a file-size limit, fcntl's
    # locks: on Windows os.kill ends a process at once whatever the signal, and SIGKILL,
    # SIGXFSZ, setrlimit and fcntl do not exist.
    if not POSIX:
        skip = pytest.mark.skip(reason=f"needs POSIX, which this system is not (os.name "
                                       f"{os.name!r}, {AS_SYSTEM}="
                                       f"{os.environ.get(AS_SYSTEM, '')!r})")
        for item in items:
            if item.get_closest_marker("posix"):
                item.add_marker(skip)
