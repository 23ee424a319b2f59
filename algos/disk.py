"""A training run's files, written so that a kill at any moment leaves them whole and read
back as untrusted data: progress.csv (one row per validation) and checkpoint.pt (atomic,
with every random generator's state). algos/training_run.py writes them; the commands read
them back through services/folder_contract.py.
"""
import csv
import io
import math
import os
import random
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

from algos import faults

# The two files a training run writes (services/folder_contract.py names the folder's others).
PROGRESS = "progress.csv"           # one row per validation
CHECKPOINT = "checkpoint.pt"        # the latest checkpoint

# --- Reading a run's files back: untrusted data ------------------------------------------------
MiB = 2 ** 20
KINDS = {stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a device", stat.S_IFBLK: "a device",
         stat.S_IFDIR: "a folder", stat.S_IFSOCK: "a socket"}


def read_data(path, limit):
    """The bytes of a file that a run folder or a policy file holds, read as untrusted data:
    a regular file (a link to one is followed) of at most `limit` bytes. Trap: a FIFO would
    block its reader for ever and a device like /dev/zero never ends, so the kind and the
    size are checked on the opened file, before anything is read. ValueError naming what
    the path holds instead; OSError if it cannot be opened."""
    with open_checked(path, limit) as f:
        data = f.read(limit + 1)
    if len(data) > limit:                               # it grew while being read
        raise ValueError(f"{path} holds more than {limit:,} bytes")
    return data


def open_checked(path, limit):
    """`path` opened for reading, once read_data's checks of its kind and size have passed."""
    # A FIFO opens at once, unread; O_BINARY: Windows would otherwise translate line ends.
    f = os.fdopen(os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)
                          | getattr(os, "O_BINARY", 0)), "rb")
    try:
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode):
            kind = KINDS.get(stat.S_IFMT(info.st_mode), "not a file")
            raise ValueError(f"{path} is {kind}, not a regular file")
        if info.st_size > limit:
            raise ValueError(f"{path} holds {info.st_size:,} bytes, more than such a file "
                             f"can ({limit:,})")
    except BaseException:
        f.close()
        raise
    return f


def umask():
    """The process's umask (os.umask sets it; this gives it back at once)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --- Writing: whole or not at all --------------------------------------------------------------
def write_by_rename(path, write):
    """Replace `path` by a rename, so that a reader (or a kill) never sees half of it:
    write(f) fills a temporary file beside it, NAME<random>.tmp (the run's next start
    deletes one that a kill left), which then takes the name. If anything fails, the
    temporary file goes and the old file stays whole. The one atomic write of the project:
    checkpoints, progress.csv cut back, config.json, figures, videos, policy files."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        if hasattr(os, "fchmod"):             # not on Windows before Python 3.13
            os.fchmod(fd, 0o666 & ~umask())   # mkstemp makes it 0600: a run folder is shared
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


# --- Logging -----------------------------------------------------------------------------------
PROGRESS_LIMIT = 64 * MiB       # 300 bytes a row: 200,000 validations


def read_progress_csv(path):
    """(header, rows as dicts of floats) of a progress.csv; ValueError naming a broken line.

    An unfinished last line (no newline: a process stopped while writing it) is left
    out. Anything else that this module cannot have written is refused: a header without
    step and eval_return, a line with the wrong number of fields, a value that is not a
    number, a step that is not a whole number, steps that do not increase from 1.
    """
    text = read_data(path, PROGRESS_LIMIT).decode()
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]          # drop the unfinished line
    lines = list(csv.reader(text.splitlines()))
    if not lines:
        return [], []
    header, rows, last_step = lines[0], [], 0
    if not header or header[0] != "step" or "eval_return" not in header \
            or len(set(header)) < len(header):
        raise ValueError(f"{path}: line 1 is not a progress.csv header (step first, "
                         f"eval_return, no column twice): {','.join(header)[:80]!r}")
    for number, values in enumerate(lines[1:], start=2):
        try:
            if len(values) != len(header):
                raise ValueError(f"{len(values)} fields, the header has {len(header)}")
            row = {k: float(v) for k, v in zip(header, values)}
            if not (math.isfinite(row["step"]) and row["step"] == int(row["step"])):
                raise ValueError(f"step {row['step']:g} is not a whole number of env steps")
            if not row["step"] > last_step:
                raise ValueError(f"step {row['step']:g} does not follow step {last_step:g}")
        except ValueError as err:
            raise ValueError(f"{path}: line {number} is broken ({err})") from None
        rows.append(row)
        last_step = row["step"]
    return header, rows


class ProgressLog:
    """Appends one row per validation to run_dir/progress.csv (kept across resumes)."""

    def __init__(self, run_dir):
        self.path = Path(run_dir) / PROGRESS if run_dir is not None else None
        self.rows = []

    def resume_at(self, step):
        """Cut progress.csv back to the rows up to `step`, the step of the checkpoint a run
        resumes from (0 for a run that starts again).

        A row is written just before the checkpoint that includes it: a process killed in
        between leaves that row behind (or half of it), and the resumed run writes its step
        again. The file is rewritten atomically, and only when something is cut; a broken
        line before `step` is refused (ValueError), never appended to.
        """
        if self.path is None or not self.path.exists():
            return
        _, rows = read_progress_csv(self.path)
        kept = sum(r["step"] <= step for r in rows)       # steps increase: a prefix
        if kept == 0:                 # a header alone, or nothing: the next row starts afresh
            self.path.unlink()
            return
        text = read_data(self.path, PROGRESS_LIMIT).decode()
        if kept == len(rows) and text.endswith("\n"):
            return
        kept_text = "".join(text.splitlines(keepends=True)[:1 + kept])
        write_by_rename(self.path, lambda f: f.write(kept_text.encode()))

    def write(self, row: dict):
        """Append the row (and the header, to a new file). A failed write (a full disk)
        raises OSError and cuts the file back to what it held: never half a row."""
        self.rows.append(row)
        if self.path is None:
            return
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=list(row))
        if not self.path.exists():
            writer.writeheader()
        writer.writerow(row)
        data = text.getvalue().encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_BINARY", 0),
                     0o666)
        try:
            size = os.lseek(fd, 0, os.SEEK_END)
            try:
                while data:
                    data = data[os.write(fd, data):]
            except OSError:
                os.ftruncate(fd, size)
                raise
        finally:
            os.close(fd)


# --- Checkpoints --------------------------------------------------------------------------------
def save_checkpoint(path, state: dict):
    """Write atomically: a temporary file in the same folder, then a rename over the old one.

    A failed write (a full disk) raises OSError and leaves the previous checkpoint whole.
    """
    faults.save_begins()                       # the tests' hooks (algos/faults.py)

    def write(f):
        faults.save_writing()
        torch.save(state, f)

    try:
        write_by_rename(path, write)
    except (RuntimeError, OSError) as err:     # torch reports a failed write as either
        reason = err.strerror if isinstance(err, OSError) and err.strerror else \
            f"torch: {str(err).splitlines()[0]}"
        raise OSError(f"cannot write {path}, is the disk full? ({reason})") from None


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded: unreadable, of another algorithm, or with
    tensors that do not fit this config's agent."""


CHECKPOINT_LIMIT = 4096 * MiB      # a buffer of 10M transitions of Laelaps' sizes: 1 GB


def load_checkpoint(path, algo, peek=False):
    """Load a checkpoint of `algo`; refuses pickled objects (weights_only) and other algorithms.

    peek: map its tensors from the file instead of reading them (torch.load's mmap), for a
    look at its few plain fields (step, config) before a resume or after a stop, so that
    a command reads a long run's gigabytes once, in the resume itself.
    """
    path = Path(path)
    if not os.path.lexists(path):
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        if peek:
            open_checked(path, CHECKPOINT_LIMIT).close()
            state = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
        else:
            state = torch.load(io.BytesIO(read_data(path, CHECKPOINT_LIMIT)), map_location="cpu",
                               weights_only=True)
    except Exception as err:             # truncated, corrupt, or holding arbitrary objects
        raise CheckpointError(f"cannot load checkpoint {path}: "
                              + " ".join(str(err).split())[:300]) from err
    if not isinstance(state, dict) or state.get("algo") != algo:
        found = state.get("algo") if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(f"checkpoint {path} is from {found!r}, not {algo!r}")
    return state


# The last version of this code that resumes a checkpoint from before resumes were exact.
LAST_TO_RESUME_OLD = "d36b4d5"


def check_resumable(state, path):
    """CheckpointError unless the checkpoint keeps the episode under way, which an exact
    resume replays (docs/run-folders.md). One written before resumes were exact does not:
    it still loads for evaluate.py, but is not resumed."""
    if "episode" not in state:
        raise CheckpointError(f"{path} was written before resumes were exact (it holds no "
                              "record of the episode under way), and this version resumes "
                              "only checkpoints that do: evaluate it as it is, or resume it "
                              f"with a checkout of {LAST_TO_RESUME_OLD}")


def load_states(state, targets):
    """targets[key].load_state_dict(state[key]) for each key ("agent", "buffer", ...).

    A checkpoint whose tensors do not fit this config's networks (another algorithm's
    relabelled, an edited one) is a CheckpointError, in one line.
    """
    try:
        for key, target in targets.items():
            target.load_state_dict(state[key])
    except (RuntimeError, ValueError, KeyError, TypeError, AttributeError) as err:
        raise CheckpointError("the checkpoint does not fit this config's networks: "
                              + " ".join(str(err).split())[:300]) from None


@contextmanager
def checkpoint_fields():
    """Within it, a field of a loaded checkpoint that is missing or not what this code
    writes (an edited or foreign file) is a CheckpointError, in one line."""
    try:
        yield
    except CheckpointError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, RuntimeError) as err:
        raise CheckpointError(f"the checkpoint is not one this code writes ({type(err).__name__}: "
                              + " ".join(str(err).split())[:200] + ")") from None


def restore_rngs(state, rng: np.random.Generator):
    """Restore Python, numpy, torch and the algorithm's own generator from a checkpoint."""
    random.setstate(_to_tuple(state["python"]))
    np.random.set_state(_to_tuple(state["numpy"]))
    torch.set_rng_state(state["torch"])
    rng.bit_generator.state = state["generator"]


def rng_states(rng: np.random.Generator):
    """Python, numpy, torch and the algorithm's own generator, as plain checkpoint data."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    return {"python": random.getstate(),
            "numpy": (kind, torch.as_tensor(keys), pos, has_gauss, cached),
            "torch": torch.get_rng_state(), "generator": rng.bit_generator.state}


def _to_tuple(value):
    if isinstance(value, list):
        return tuple(_to_tuple(v) for v in value)
    if isinstance(value, tuple):
        return tuple(_to_tuple(v) for v in value)
    if isinstance(value, torch.Tensor):
        return value.numpy()
    return value
