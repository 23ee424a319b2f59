"""Faults on demand, for the tests of crash consistency alone (tests/test_run_folder.py,
test_train.py, test_cluster.py): a process that kills itself as its Nth checkpoint save
begins, or that presses Ctrl-C after env step N or inside its Nth save. Each is set by an
environment variable that no user has reason to set; unset, each hook does nothing.
training_run.py and disk.py call the hooks at those moments.
"""
import os
import signal

KILL_AT_SAVE = "LAELAPS_KILL_AT_SAVE"              # a SIGKILL just before the Nth save
INTERRUPT_AT_STEP = "LAELAPS_INTERRUPT_AT_STEP"    # a Ctrl-C after env step N
INTERRUPT_AT_SAVE = "LAELAPS_INTERRUPT_AT_SAVE"    # two Ctrl-Cs, the second inside the Nth save
_saves = 0                                         # checkpoint saves begun by this process


def _is(variable, value):
    return os.environ.get(variable) == str(value)


def ctrl_c():
    signal.raise_signal(signal.SIGINT)             # as Ctrl-C does, on every system


def save_begins():
    """A checkpoint save begins: counted; the KILL_AT_SAVE'th is killed before it writes."""
    global _saves
    _saves += 1
    if _is(KILL_AT_SAVE, _saves):
        os.kill(os.getpid(), signal.SIGKILL)


def save_writing():
    """Inside the save's write: the INTERRUPT_AT_SAVE'th gets two Ctrl-Cs."""
    if _is(INTERRUPT_AT_SAVE, _saves):
        ctrl_c()
        ctrl_c()


def step_done(step):
    """After env step `step`: a Ctrl-C at INTERRUPT_AT_STEP."""
    if _is(INTERRUPT_AT_STEP, step):
        ctrl_c()
