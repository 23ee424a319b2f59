"""Laelaps II: parameters, leg kinematics, and (in robot.sim) the PyBullet model.

PyBullet is loaded here, before any module of the project imports it, with the process's
standard error shut while it loads: its C code writes "pybullet build time: ..." there at
import, a line every command would otherwise print before its own.
"""
import os
import sys


def _load_pybullet_quietly():
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):   # no standard error to shut
        import pybullet  # noqa: F401
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            import pybullet  # noqa: F401      (an ImportError is raised, not written)
    finally:
        os.dup2(saved, 2)
        os.close(saved)


_load_pybullet_quietly()
