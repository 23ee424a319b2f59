"""The command-line side of a run folder: what the commands check, lock and plan before
any work, as train.py writes a folder and train.py and evaluate.py read it back.

    RUN/config.json      every setting (the one file a resume reads its settings from)
    RUN/progress.csv     one row per validation, steps strictly increasing
    RUN/checkpoint.pt    the latest checkpoint, replaced atomically (algos/disk.py)
    RUN/learning_curve.png  drawn at the run's end, replaced atomically
    RUN/.lock            held by the process that trains RUN

What each promises (docs/run-folders.md): a folder is never overwritten; one process at a
time trains it; a kill at any moment leaves it resumable; and everything read from it is
untrusted input, checked against what train.py can have written: a shared folder can
never run code or crash a command with a traceback.
"""
import dataclasses
import errno
import json
import os
import socket
import stat
import subprocess
import sys
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

try:                                  # POSIX: Linux, macOS
    import fcntl
except ImportError:                   # Windows: msvcrt's byte-range lock instead
    fcntl = None
    import msvcrt

import envs
from services import numerics
from services.cli import UsageError
from algos import ALGOS
from algos.config import config_from_dict
from algos.disk import (CHECKPOINT, PROGRESS, MiB, check_resumable, load_checkpoint,
                        read_data, read_progress_csv, write_by_rename)

# The files of a run folder that the commands write, beside the training's own two
# (algos/disk.py: PROGRESS, CHECKPOINT).
CONFIG = "config.json"              # every setting; a resume reads its settings from it alone
LEARNING_CURVE = "learning_curve.png"
LOCK = ".lock"                      # held by the process that trains the run
CONFIG_LIMIT = MiB                # train.py writes about 3 kB
NAME_MAX = 255                    # bytes in one file name, on Linux and macOS file systems


PACKAGES = ("torch", "pybullet", "gymnasium", "numpy")   # whose versions config.json records


def provenance(packages=PACKAGES):
    """What config.json records of where a run's numbers come from: the packages'
    versions, the numerics (services/numerics.py), Python, the commit and the command."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parents[1], check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    versions = {}
    for name in packages:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return {"versions": versions, "numerics": numerics.record(),
            "python": sys.version.split()[0], "git_commit": commit,
            "command": " ".join(sys.argv)}


# --- Reading: untrusted input -------------------------------------------------------------
def read_settings(run_dir, device=None):
    """The run's config.json, checked: a known algorithm, a registered env id (never
    imported: envs.registered_env_id), and a config whose fields and types are the
    algorithm's. Returns the settings with "config" as the algorithm's config object;
    `device` replaces the recorded one (a run trained on a GPU, evaluated on a CPU)."""
    path = Path(run_dir) / CONFIG
    try:
        return checked_settings(json.loads(read_data(path, CONFIG_LIMIT)), device)
    except (OSError, ValueError) as err:       # json's errors are ValueErrors too
        raise UsageError(f"cannot read {path}: {err}") from None
    except RecursionError:                     # [[[[...]]]]: JSON nested past Python's stack
        raise UsageError(f"cannot read {path}: it is nested deeper than a config.json can "
                         "be") from None


def checked_settings(settings, device=None):
    """A run's settings (config.json's, or a policy file's) with "config" as the
    algorithm's config object; ValueError naming what is wrong."""
    if not isinstance(settings, dict):
        raise ValueError(f"it holds a {type(settings).__name__}, not the settings of a run")
    if settings.get("algo") not in ALGOS:
        raise ValueError(f"'algo' is {settings.get('algo')!r}, not one of {', '.join(ALGOS)}")
    envs.registered_env_id(settings.get("env"))
    config = settings.get("config")
    if device is not None and isinstance(config, dict):
        config = {**config, "device": device}
    return {**settings, "config": config_from_dict(ALGOS[settings["algo"]].config, config)}


def same_run(config, other):
    """Whether two configs (dicts: config.json's, a checkpoint's) are of one run: equal but
    for total_steps, which a resume may raise."""
    def as_text(c):                     # JSON: a tuple and the list it was saved as agree
        return json.dumps({**c, "total_steps": None}, sort_keys=True)
    return isinstance(other, dict) and as_text(config) == as_text(other)


def read_progress(run_dir):
    """The rows of run_dir/progress.csv as dicts of floats; UsageError if there are none
    (a run that never reached its first validation) or the file is broken."""
    path = Path(run_dir) / PROGRESS
    if not os.path.lexists(path):            # what else it may be: read_progress_csv says
        raise UsageError(f"{run_dir} has no validation yet (no {PROGRESS})")
    try:
        _, rows = read_progress_csv(path)
    except OSError as err:
        raise UsageError(f"cannot read {path}: {err.strerror or err}") from None
    except ValueError as err:                # it names the file and the line
        raise UsageError(f"cannot read {err}") from None
    if not rows:
        raise UsageError(f"{run_dir} has no validation yet ({PROGRESS} has no rows)")
    return rows


# --- One process at a time -------------------------------------------------------------------
@contextmanager
def locked(run_dir):
    """Hold run_dir's lock while training it; UsageError naming the holder if another
    process holds it.

    An flock: the kernel releases it when its process ends, however it ends (a SIGKILL
    too), so a lock is never left stale. The file keeps the holder's name for the message.
    """
    fd = _lock(run_dir)
    try:
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"process {os.getpid()} on {socket.gethostname()}".encode())
        except OSError as err:              # a full disk: nothing is trained
            raise UsageError(f"cannot write {Path(run_dir) / LOCK}: {err.strerror}") from None
        yield
    finally:
        os.close(fd)


def check_unlocked(run_dir):
    """UsageError if a process trains run_dir now (the lock is taken and given back)."""
    os.close(_lock(run_dir))


def _lock(run_dir):
    # Trap: a shared folder's .lock may be a link to any file of the reader's, which
    # writing the holder's name would truncate; or a FIFO. Never followed, only a file.
    # Where the system has no O_NOFOLLOW (Windows), the link is refused before opening.
    path = Path(run_dir) / LOCK
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        if not hasattr(os, "O_NOFOLLOW") and path.is_symlink():
            raise OSError(errno.ELOOP, os.strerror(errno.ELOOP))
        fd = os.open(path, flags | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError as err:
        what = "is a link" if err.errno == errno.ELOOP else f"cannot be opened ({err.strerror})"
        raise UsageError(f"{path} {what}: a run folder's lock is a plain file; remove it "
                         "if no process trains the run") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UsageError(f"{path} is not a plain file: remove it if no process trains the run")
    try:
        take_lock(fd)
    except BlockingIOError:
        try:
            holder = os.read(fd, 200).decode(errors="replace").strip()
        except OSError:                   # Windows: a locked byte cannot be read
            holder = ""
        os.close(fd)
        raise UsageError(f"{run_dir} is being trained by {holder or 'another process'}: one "
                         "process at a time trains a run folder") from None
    return fd


def take_lock(fd):
    """Lock the open file fd for this process, or BlockingIOError at once if another holds
    it. On POSIX an flock of the whole file; on Windows a lock of its first byte (msvcrt,
    whose refusal is a plain OSError). Either is released by the system when the file is
    closed or its process ends, a kill too."""
    if fcntl is not None:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return
    os.lseek(fd, 0, os.SEEK_SET)
    try:
        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    except OSError as err:
        raise BlockingIOError(err.errno, err.strerror) from None


def remove_orphans(run_dir):
    """Delete the temporary files of writes that a kill cut short (call under the lock):
    every file of the run is written through a temporary NAME...tmp beside it."""
    for name in (CONFIG, PROGRESS, CHECKPOINT, LEARNING_CURVE):
        for tmp in Path(run_dir).glob(f"{name}*.tmp"):
            tmp.unlink()


# --- Writing: check first, then make, and leave nothing half-made ------------------------------
def check_new_folder(run_dir, option="--out"):
    """UsageError unless run_dir can be made: it does not exist, every name in it is short
    enough, and its nearest existing parent is a folder this process may write in."""
    run_dir = Path(run_dir)
    for part in run_dir.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise UsageError(f"{option} {run_dir}: the name {part[:40]}... is longer than "
                             f"{NAME_MAX} bytes")
    try:
        exists = run_dir.exists()
    except OSError as err:              # a path longer than the system's limit
        raise UsageError(f"{option} {run_dir}: {err.strerror}") from None
    if exists:
        raise UsageError(f"{run_dir} exists: a run is never overwritten. Choose another "
                         f"{option}, or continue it with --resume {run_dir}")
    parent = next(p for p in (run_dir.absolute(), *run_dir.absolute().parents) if p.exists())
    if not parent.is_dir():
        raise UsageError(f"{option} {run_dir}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {run_dir}: cannot create folders in {parent} "
                         "(permission denied)")


def make_folders(files):
    """Write {path: text} into new folders; on any failure remove every folder made here
    and raise UsageError, so that a failed command leaves nothing behind."""
    made = []
    try:
        for path, text in files.items():
            missing = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
            for folder in reversed(missing):
                folder.mkdir()
                made.append(folder)
            path.write_text(text)
    except OSError as err:
        for folder in reversed(made):
            for child in folder.iterdir():
                child.unlink()
            folder.rmdir()
        raise UsageError(f"cannot write {err.filename}: {err.strerror}") from None


def write_atomically(path, data):
    """Replace a file by a rename, so that a reader (or a kill) never sees half of it.
    data: text, or bytes (a figure, a video, a policy file). UsageError if it cannot be
    written (a full disk), with nothing half-written (disk.write_by_rename)."""
    payload = data if isinstance(data, bytes) else data.encode()
    try:
        write_by_rename(path, lambda f: f.write(payload))
    except OSError as err:
        raise UsageError(f"cannot write {path}: {err.strerror or err}") from None


RUNS_OWN = (CONFIG, PROGRESS, CHECKPOINT, LOCK)


def check_writable(path, option):
    """UsageError unless a new file can be written at `path`, checked before a rollout or a
    figure's work, not after it: never a run folder's own file (a typo must not replace a
    run's checkpoint), never through a link, never over a file that is not a plain,
    writable one."""
    path = Path(path)
    if len(os.fsencode(path.name)) > NAME_MAX:
        raise UsageError(f"{option} {path}: the name is longer than {NAME_MAX} bytes")
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        info = None
    except OSError as err:                   # a path too long, a folder one may not enter
        raise UsageError(f"{option} {path}: {err.strerror}") from None
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise UsageError(f"{option} {path}: is a folder, not a file name")
    if not path.parent.is_dir():
        raise UsageError(f"{option} {path}: the folder {path.parent} does not exist")
    if path.name in RUNS_OWN and (path.parent / CONFIG).exists():
        raise UsageError(f"{option} {path}: that is a file of the run folder {path.parent}, "
                         "which this command never replaces; name another file")
    if info is not None and stat.S_ISLNK(info.st_mode):
        raise UsageError(f"{option} {path}: is a link; name a plain file")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise UsageError(f"{option} {path}: is not a plain file")
    if info is not None and not os.access(path, os.W_OK):
        raise UsageError(f"{option} {path}: exists and may not be written (permission denied)")
    if not os.access(path.parent, os.W_OK):
        raise UsageError(f"{option} {path}: cannot write in {path.parent} (permission denied)")


# --- Resuming a run ------------------------------------------------------------------------
def resume_job(run_dir, algo, steps):
    """(job, settings to record) that continue run_dir, or None when it is already complete.

    A folder with config.json and no checkpoint.pt is a run that never saved one: planned
    by a stopped multi-run command, or killed in its first save (its progress.csv then has
    at most the one row written before that save). It starts again from step 0. More rows
    and no checkpoint mean the checkpoint was lost: refused, so the rows are never lost.
    """
    try:
        settings = read_settings(run_dir)
    except UsageError as err:
        raise UsageError(f"cannot resume {run_dir}: {err}") from None
    if algo and algo != [settings["algo"]]:
        raise UsageError(f"--algo {' '.join(algo)} but {run_dir} is a {settings['algo']} run")
    check_same_numerics(run_dir, settings)
    check_unlocked(run_dir)
    started = (run_dir / CHECKPOINT).exists()
    try:
        rows = read_progress(run_dir) if (run_dir / PROGRESS).exists() else []
        state = (load_checkpoint(run_dir / CHECKPOINT, settings["algo"], peek=True) if started
                 else {"step": 0})
        if started:
            check_resumable(state, run_dir / CHECKPOINT)
        if started and not (isinstance(state.get("step"), int)
                            and same_run(dataclasses.asdict(settings["config"]),
                                                     state.get("config"))):
            raise ValueError(f"the checkpoint {run_dir / CHECKPOINT} is not of the run that "
                             f"{run_dir / CONFIG} describes")
    except (OSError, ValueError) as err:
        raise UsageError(f"cannot resume {run_dir}: {err}") from None
    if not started and len(rows) > 1:
        raise UsageError(f"cannot resume {run_dir}: {PROGRESS} has {len(rows)} rows but there "
                         f"is no {CHECKPOINT}; to train it again from step 0, move {PROGRESS} away")
    step, cfg = state["step"], settings["config"]
    if steps is not None:
        if steps < step:
            raise UsageError(f"--steps {steps}: {run_dir} is already at step {step}; a resume "
                             "can only train longer")
        cfg = dataclasses.replace(cfg, total_steps=steps)
    if step >= cfg.total_steps:
        print(f"{run_dir}: complete at {step} steps, nothing to do", file=sys.stderr)
        return None
    settings["config"] = dataclasses.asdict(cfg)         # a longer --steps is recorded
    return (settings["algo"], settings["env"], cfg, run_dir, started), settings


def check_same_numerics(run_dir, settings):
    """A resumed run goes on computing as it began (services/numerics.py); a run made before
    config.json recorded it was made natively."""
    record = settings.get("numerics")
    made = record.get("mode") if isinstance(record, dict) else "native"
    if made not in numerics.MODES:
        raise UsageError(f"cannot resume {run_dir}: {CONFIG} gives numerics mode {made!r}, "
                         "not portable or native")
    if made != numerics.mode():
        when = "" if isinstance(record, dict) else " (it was made before runs recorded it)"
        how = ("with --native" if made == "native"
               else "in portable numerics (no --native, no LAELAPS_NUMERICS=native)")
        raise UsageError(f"{run_dir} was trained with {made} numerics{when}: resume it {how}, "
                         "so that it goes on computing as it began")
