"""Run a command as it runs where the system lacks POSIX's parts, as Windows does:

    python -m tests.as_windows train.py --algo sac ...

Before the script is imported, `fcntl` cannot be imported, `os` has no O_NOFOLLOW,
O_NONBLOCK or fchmod (Windows' Python before 3.13), and `msvcrt` is a stand-in whose
locking() takes a byte-range lock as Windows' does (here by POSIX's lockf, which like it
locks bytes from the file's position and fails at once when another process holds them).
So the code path a Windows user takes runs on every CI run. What it cannot show: Windows'
own file system and signals.
"""
import getpass  # noqa: F401   imported before the stand-in: each asks "import msvcrt"
import multiprocessing.spawn  # noqa: F401   to learn whether it runs on Windows
import os
import runpy
import subprocess  # noqa: F401
import sys
import types

import fcntl as posix_fcntl


def locking(fd, mode, nbytes):
    """msvcrt.locking: LK_NBLCK locks nbytes from the position or raises OSError; LK_UNLCK frees them."""
    if mode == LK_UNLCK:
        posix_fcntl.lockf(fd, posix_fcntl.LOCK_UN, nbytes, 0, os.SEEK_CUR)
    else:
        posix_fcntl.lockf(fd, posix_fcntl.LOCK_EX | posix_fcntl.LOCK_NB, nbytes, 0, os.SEEK_CUR)


LK_UNLCK, LK_NBLCK = 0, 2                      # msvcrt's values


def hide_posix():
    sys.modules["fcntl"] = None                # import fcntl: ImportError
    sys.modules["msvcrt"] = types.SimpleNamespace(locking=locking, LK_NBLCK=LK_NBLCK,
                                                  LK_UNLCK=LK_UNLCK)
    for name in ("O_NOFOLLOW", "O_NONBLOCK", "fchmod"):
        if hasattr(os, name):
            delattr(os, name)


if __name__ == "__main__":
    hide_posix()
    script, sys.argv = sys.argv[1], sys.argv[1:]
    if script == "-c":                         # python -m tests.as_windows -c "import train"
        exec(sys.argv[1])
    else:
        runpy.run_path(script, run_name="__main__")
