"""What a run folder promises (docs/run-folders.md), checked with real processes.

First, a run folder is untrusted input: nothing read from it ever runs code.
gym.make("module:Env-v0") imports `module` first. A shared run folder whose config.json
names such an id, with the module beside it, must be refused by every command that reads
it, and the module must never be imported (its marker file never appears).

Then, a run is never corrupted and can always be resumed: after a kill at any moment, a
second process, a signal, a full disk or a diverging training.
"""
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from algos.faults import INTERRUPT_AT_SAVE, KILL_AT_SAVE
from algos.disk import (CHECKPOINT, LAST_TO_RESUME_OLD, PROGRESS, ProgressLog,
                        read_progress_csv, umask)
from services.cli import UsageError
from services.folder_contract import check_unlocked, make_folders, remove_orphans
from tests import forked

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def booby_trapped_run(tmp_path):
    """A run folder whose env id imports hook.py, which would write a marker file."""
    run = tmp_path / "run"
    run.mkdir()
    marker = tmp_path / "marker"
    (run / "hook.py").write_text(f"open({str(marker)!r}, 'w').write('imported')\n")
    (run / "config.json").write_text(json.dumps(
        {"algo": "sac", "env": "hook:Laelaps-Ramp10-v0", "config": {"hidden": [16, 16]}}))
    (run / "progress.csv").write_text("step,eval_return\n10,0.5\n")
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{run}"}     # `import hook` would work
    return run, marker, env


def test_the_trap_is_real_when_the_module_is_imported(booby_trapped_run):
    run, marker, env = booby_trapped_run
    subprocess.run([sys.executable, "-c", "import hook"], env=env, check=True, cwd=ROOT)
    assert marker.exists()


def test_a_fork_will_not_stand_in_for_an_interpreter_with_another_pythonpath(booby_trapped_run):
    # tests/forked.py runs train.py without starting an interpreter, so a PYTHONPATH would
    # not act: the test below needs real ones, and a fork refuses to stand in for them.
    run, marker, env = booby_trapped_run
    with pytest.raises(ValueError, match="PYTHON"):
        forked.run("train.py", "--resume", run, env=env)
    assert not marker.exists()


@pytest.mark.parametrize("command", [
    ["evaluate.py", "{run}"],
    ["figures.py", "{run}", "--fig5b", "{tmp}/fig.png"],
    ["figures.py", "{run}", "--summary"],
    ["train.py", "--resume", "{run}"],
])
def test_a_run_folder_naming_a_module_import_is_refused_and_runs_nothing(booby_trapped_run,
                                                                        command):
    run, marker, env = booby_trapped_run
    args = [a.format(run=run, tmp=run.parent) for a in command]
    result = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "not a registered env id" in result.stderr
    assert "Traceback" not in result.stderr
    assert not marker.exists()


# --- A run is never corrupted, and can always be resumed ------------------------------------
# Real processes, killed or signalled at deterministic moments: the KILL_AT_SAVE hook, or a
# signal sent once the run folder shows the state the test needs.
TINY_SAC = ["--algo", "sac", "--set", "eval_every=10", "--set", "eval_episodes=1",
            "--set", "update_after=5", "--set", "hidden=16,16", "--set", "batch_size=4"]
LONG_PENDULUM = ["--env", "Pendulum-v1", "--steps", "100000", "--set", "eval_every=50",
                 "--set", "eval_episodes=1", "--set", "hidden=16,16", "--set", "update_after=10"]


def train(*args, env=None):
    return forked.run("train.py", *args, env=env)


def start_training(*args):
    return forked.Command("train.py", *args)


def wait_for(path, proc, timeout=forked.HUNG_AFTER_S):
    deadline = time.time() + timeout
    while not path.exists():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.time() < deadline, f"{path} never appeared"
        time.sleep(0.1)


def steps_logged(run):
    return [int(row["step"]) for row in read_progress_csv(run / PROGRESS)[1]]


@pytest.mark.posix
def test_a_kill_in_the_first_save_leaves_a_run_that_resumes_from_step_0(tmp_path):
    run = tmp_path / "run"
    killed = train(*TINY_SAC, "--steps", 20, "--out", run, env={**os.environ, KILL_AT_SAVE: "1"})
    assert killed.returncode == -signal.SIGKILL
    assert steps_logged(run) == [10] and not (run / CHECKPOINT).exists()
    (run / f"{CHECKPOINT}.orphan.tmp").write_bytes(b"half a checkpoint")   # a cut-short save

    resumed = train("--resume", run)
    assert resumed.returncode == 0, resumed.stderr
    assert steps_logged(run) == [10, 20]
    assert torch.load(run / CHECKPOINT, weights_only=True)["step"] == 20
    assert not list(run.glob("*.tmp"))                                   # orphans removed


def test_a_half_written_last_row_is_cut_and_a_broken_row_refused(tmp_path):
    run = tmp_path / "run"
    assert train(*TINY_SAC, "--steps", 20, "--out", run).returncode == 0
    rows = (run / PROGRESS).read_text()
    (run / PROGRESS).write_text(rows + "30,1.2,")                        # killed mid-row
    assert train("--resume", run, "--steps", 30).returncode == 0
    assert steps_logged(run) == [10, 20, 30]

    lines = (run / PROGRESS).read_text().splitlines(keepends=True)
    (run / PROGRESS).write_text("".join(lines[:2]) + "20,3.1,nan-ish\n" + "".join(lines[2:]))
    refused = train("--resume", run, "--steps", 40)
    assert refused.returncode == 2 and "progress.csv: line 3 is broken" in refused.stderr
    assert "Traceback" not in refused.stderr


@pytest.mark.posix
def test_a_second_process_is_refused_and_sigterm_saves_like_ctrl_c(tmp_path):
    run = tmp_path / "run"
    first = start_training("--algo", "sac", *LONG_PENDULUM, "--out", run)
    wait_for(run / CHECKPOINT, first)
    second = train("--resume", run)
    assert second.returncode == 2
    assert f"is being trained by process {first.pid}" in second.stderr

    first.send_signal(signal.SIGTERM)
    _, err = first.communicate(timeout=60)
    assert first.returncode == 128 + signal.SIGTERM
    assert "interrupted (SIGTERM)" in err and f"python train.py --resume {run}" in err
    saved = torch.load(run / CHECKPOINT, weights_only=True)["step"]
    assert saved > 0 and steps_logged(run)[-1] <= saved

    again = train("--resume", run, "--steps", saved + 50)                 # the lock is free
    assert again.returncode == 0, again.stderr
    assert steps_logged(run) == sorted(set(steps_logged(run)))


@pytest.mark.posix
def test_ctrl_c_to_the_parent_alone_stops_every_worker_with_a_checkpoint(tmp_path):
    parent = start_training("--algo", "sac", *LONG_PENDULUM, "--seeds", 0, 1, "--workers", 2,
                            "--out", tmp_path)
    runs = [tmp_path / f"sac-Pendulum-v1-s{seed}" for seed in (0, 1)]
    for run in runs:
        wait_for(run / CHECKPOINT, parent)
    os.kill(parent.pid, signal.SIGINT)              # not to the process group: the parent only
    _, err = parent.communicate(timeout=60)
    assert parent.returncode == 128 + signal.SIGINT
    assert f"--resume {runs[0]} {runs[1]} --workers 2" in err
    for run in runs:
        check_unlocked(run)                         # no worker still trains it
        assert torch.load(run / CHECKPOINT, weights_only=True)["step"] > 0


@pytest.mark.posix
def test_a_full_disk_stops_with_one_line_and_keeps_no_half_checkpoint(tmp_path):
    # RLIMIT_FSIZE makes every write beyond 200 kB fail as a full disk would (with
    # SIGXFSZ ignored, the write returns an error instead of killing the process).
    def small_disk():
        import resource                           # POSIX's, as SIGXFSZ
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    run = tmp_path / "run"
    result = subprocess.run([sys.executable, "train.py", *map(str, TINY_SAC), "--steps", "20",
                             "--out", str(run)], cwd=ROOT, capture_output=True, text=True,
                            timeout=300, preexec_fn=small_disk)     # a real interpreter, limited
    assert result.returncode == 1
    assert "stopped: cannot write" in result.stderr and "Traceback" not in result.stderr
    assert not (run / CHECKPOINT).exists() and not list(run.glob("*.tmp"))


def test_a_progress_row_that_cannot_be_written_whole_is_cut_back(tmp_path, monkeypatch):
    # A full disk in the middle of a row: the first half is written, then ENOSPC. The
    # file must hold what it held before, never half a row.
    log = ProgressLog(tmp_path)
    log.write({"step": 10, "eval_return": 1.5})
    before = (tmp_path / PROGRESS).read_bytes()
    real_write = os.write

    def half_then_full(fd, data):
        real_write(fd, data[:len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "write", half_then_full)
    with pytest.raises(OSError, match="No space left"):
        log.write({"step": 20, "eval_return": 2.5})
    monkeypatch.undo()
    assert (tmp_path / PROGRESS).read_bytes() == before


def test_every_temporary_file_a_kill_can_leave_is_removed(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("config.json.tmp", "progress.csvab12.tmp", "checkpoint.ptxy.tmp",
                 "learning_curve.png.tmp"):
        (run / name).write_text("half")
    (run / "notes.tmp").write_text("a file of the user's")
    remove_orphans(run)
    assert [p.name for p in run.iterdir()] == ["notes.tmp"]


def test_a_diverging_run_stops_with_one_line(tmp_path):
    # Plain SGD at learning rate 1 on Pendulum's returns of about -1000 overflows within a
    # few updates on any CPU. (Adam at 1 diverged with some kernels and not with others.)
    result = train("--algo", "ppo", "--env", "Pendulum-v1", "--steps", 4000, "--out", tmp_path / "r",
                   "--set", "hidden=16,16", "--set", "rollout_steps=16", "--set", "minibatch_size=8",
                   "--set", "lr_pi=1", "--set", "lr_v=1", "--set", "optimizer=sgd",
                   "--set", "eval_every=1000")
    assert result.returncode == 1, result.stderr
    assert "the networks diverged" in result.stderr and "Traceback" not in result.stderr


def test_a_command_that_fails_halfway_through_making_folders_leaves_none(tmp_path):
    # The first run's folders (and the parent made for them) are made; the second cannot
    # be: everything made is removed again.
    files = {tmp_path / "study" / "run-a" / "config.json": "{}",
             Path("/proc/laelaps-never/config.json"): "{}"}
    with pytest.raises(UsageError, match="cannot write /proc/laelaps-never"):
        make_folders(files)
    assert list(tmp_path.iterdir()) == []


# --- A run folder that someone else made: data, never a trap ------------------------------------
@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A tiny finished SAC run, shared by the tests below, which must leave it as it is."""
    run = tmp_path_factory.mktemp("shared") / "run"
    assert train(*TINY_SAC, "--steps", 10, "--out", run).returncode == 0
    return run


def test_an_output_named_as_a_runs_own_file_is_refused_and_the_run_kept(finished):
    before = {p.name: p.read_bytes() for p in finished.iterdir()}
    for script, args in (("evaluate.py", ["--export-policy", finished / CHECKPOINT]),
                         ("figures.py", ["--fig5a", finished / PROGRESS]),
                         ("figures.py", ["--fig4", finished / "config.json"])):
        result = forked.run(script, finished, *args)
        assert result.returncode == 2 and "a file of the run folder" in result.stderr, args
    assert {p.name: p.read_bytes() for p in finished.iterdir()} == before


def test_an_output_that_is_a_link_or_no_plain_file_is_refused_before_any_rollout(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_text("the user's own file")
    (tmp_path / "link.gif").symlink_to(target)
    os.mkfifo(tmp_path / "fifo.gif")
    for path, message in ((tmp_path / "link.gif", "is a link"),
                          (tmp_path / "fifo.gif", "not a plain file")):
        result = forked.run("evaluate.py", "--policy", "neutral", "--video", path)
        assert result.returncode == 2 and message in result.stderr, path
        assert "episode" not in result.stdout            # refused before the rollout
    assert target.read_text() == "the user's own file"


def test_a_lock_that_is_a_link_is_never_followed(finished, tmp_path):
    victim = tmp_path / "notes.txt"
    victim.write_text("a file of the reader's")
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("config.json", PROGRESS, CHECKPOINT):
        (copy / name).write_bytes((finished / name).read_bytes())
    (copy / ".lock").symlink_to(victim)
    result = train("--resume", copy, "--steps", 20)
    assert result.returncode == 2 and ".lock is a link" in result.stderr
    assert victim.read_text() == "a file of the reader's"


@pytest.mark.parametrize("kind", ["fifo", "device", "huge"])
def test_a_config_that_is_a_fifo_a_device_or_huge_is_refused_at_once(finished, tmp_path, kind):
    copy = tmp_path / "copy"
    copy.mkdir()
    if kind == "fifo":
        os.mkfifo(copy / "config.json")               # reading it would wait for ever
    elif kind == "device":
        (copy / "config.json").symlink_to("/dev/zero")     # reading it would never end
    else:
        (copy / "config.json").write_text(" " * 2_000_000 + "{}")
    for command in (("train.py", "--resume", copy), ("evaluate.py", copy)):
        result = forked.run(*command, timeout=60)
        assert result.returncode == 2, result.stderr
        assert {"fifo": "is a FIFO", "device": "is a device", "huge": "bytes, more than"}[kind] \
            in result.stderr


def test_every_file_of_a_run_folder_follows_the_umask_the_checkpoint_too(finished):
    modes = {p.name: p.stat().st_mode & 0o777 for p in finished.iterdir() if p.name != ".lock"}
    assert set(modes.values()) == {0o666 & ~umask()}, modes


@pytest.mark.posix
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_to_evaluate_ends_it_with_one_line(signum):
    proc = subprocess.Popen([sys.executable, "evaluate.py", "--policy", "neutral", "--episodes",
                             "1000"], cwd=ROOT, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    while "episode  seed" not in proc.stdout.readline():       # the rollout has begun
        assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (f"interrupted ({signal.Signals(signum).name}); "
                                            "every file written is whole")


def test_a_checkpoint_of_another_run_is_refused_by_rollouts_and_export(finished, tmp_path):
    other = tmp_path / "other"
    assert train(*TINY_SAC, "--steps", 10, "--set", "seed=1", "--out", other).returncode == 0
    (other / CHECKPOINT).write_bytes((finished / CHECKPOINT).read_bytes())   # seed 0's
    for args in ([other], [other, "--export-policy", tmp_path / "p.pt"]):
        result = forked.run("evaluate.py", *args)
        assert result.returncode == 2
        assert "its checkpoint.pt is not of the run that its config.json describes" in result.stderr
    assert not (tmp_path / "p.pt").exists()


def test_a_policy_file_that_asks_for_a_network_beyond_the_machine_is_refused(finished, tmp_path):
    policy = tmp_path / "p.pt"
    assert forked.run("evaluate.py", finished, "--export-policy", policy).returncode == 0
    data = torch.load(policy, weights_only=True)
    data["config"]["hidden"] = [10 ** 7, 10 ** 7]      # a few kB asking for terabytes
    torch.save(data, policy)
    result = forked.run("evaluate.py", policy)
    assert result.returncode == 2 and "more than this machine's" in result.stderr


@pytest.mark.parametrize("save, kept", [(1, "no checkpoint (a resume starts it at step 0)"),
                                        (2, "the checkpoint of step 10")])
def test_a_second_ctrl_c_inside_a_save_loses_nothing_and_says_what_is_kept(tmp_path, save, kept):
    run = tmp_path / "run"
    result = train(*TINY_SAC, "--steps", 30, "--out", run,
                   env={**os.environ, INTERRUPT_AT_SAVE: str(save)})
    assert result.returncode == 130 and "Traceback" not in result.stderr
    assert f"interrupted (SIGINT): {kept} is kept in {run}" in result.stderr
    assert not list(run.glob("*.tmp"))
    resumed = train("--resume", run)
    assert resumed.returncode == 0, resumed.stderr
    assert steps_logged(run) == [10, 20, 30]


def test_a_name_too_long_or_a_policy_that_is_a_fifo_is_one_line(tmp_path):
    os.mkfifo(tmp_path / "policy.pt")
    for source, message in (("a" * 300, "File name too long"), (tmp_path / "policy.pt",
                                                                 "is a FIFO, not a regular file")):
        result = forked.run("evaluate.py", source, timeout=60)
        assert result.returncode == 2 and message in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1


def test_two_outputs_of_one_command_naming_one_file_are_refused(finished, tmp_path):
    same = tmp_path / "same.png"
    result = forked.run("figures.py", finished, "--fig5a", same, "--fig4", same)
    assert result.returncode == 2 and "two outputs of this command name the same file" \
        in result.stderr
    assert not same.exists()


OLD_DDPG_RUN = ROOT / "tests" / "data" / "ddpg-before-rename"   # 40 steps of Pendulum-v1


def test_a_run_folder_from_before_renames_and_exact_resumes_evaluates_but_is_not_resumed(
        tmp_path):
    # Its checkpoint names DDPG's networks actor, critic, actor_targ and critic_targ, as the
    # code did before the three algorithms shared one vocabulary (pi, q, pi_targ, q_targ):
    # DDPG.RENAMED maps them, so it still rolls out. It keeps no record of the episode under
    # way, which an exact resume replays: a resume is refused before anything is trained,
    # naming the last version that resumes it (docs/run-folders.md).
    old = torch.load(OLD_DDPG_RUN / CHECKPOINT, weights_only=True)
    assert {"actor", "critic", "actor_targ", "critic_targ"} <= set(old["agent"])
    assert "episode" not in old
    run_dir = tmp_path / "ddpg-before-rename"
    shutil.copytree(OLD_DDPG_RUN, run_dir)
    played = forked.run("evaluate.py", run_dir, "--episodes", 1)
    assert played.returncode == 0 and "mean return" in played.stdout, played.stderr
    result = train("--resume", str(run_dir), "--steps", "60")
    assert result.returncode == 2
    assert (f"cannot resume {run_dir}: {run_dir / CHECKPOINT} was written before resumes were "
            "exact") in result.stderr and LAST_TO_RESUME_OLD in result.stderr
    assert "Traceback" not in result.stderr
    assert [int(row["step"]) for row in read_progress_csv(run_dir / PROGRESS)[1]] == [20, 40]


def without_read_permission():
    """The command prefix that runs a process as one that permissions stop: as root (which
    reads everything), with the capabilities that bypass them dropped."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv: permissions cannot stop a reader here")
    return ["setpriv", "--bounding-set", "-dac_override,-dac_read_search", "--"]


@pytest.mark.parametrize("unreadable, command, message", [
    ("", ["evaluate.py", "{run}", "--episodes", "1"], "cannot read {run}: Permission denied"),
    ("checkpoint.pt", ["train.py", "--resume", "{run}", "--steps", "60"],
     "cannot load checkpoint {run}/checkpoint.pt: [Errno 13] Permission denied"),
    ("progress.csv", ["figures.py", "{run}", "--summary"],
     "cannot read {run}/progress.csv: Permission denied"),
])
def test_a_folder_or_file_one_may_not_read_is_one_line(tmp_path, unreadable, command, message):
    # A classmate's run folder handed over without read permission: each command says so in
    # one line, exit status 2, and changes nothing.
    run = tmp_path / "run"
    shutil.copytree(OLD_DDPG_RUN, run)
    (run / unreadable).chmod(0)
    try:
        result = subprocess.run([*without_read_permission(), sys.executable,
                                 *[str(ROOT / w) if w.endswith(".py") else w.format(run=run)
                                   for w in command]],
                                cwd=tmp_path, capture_output=True, text=True, timeout=120)
    finally:
        (run / unreadable).chmod(0o755 if unreadable == "" else 0o644)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error")]
    assert result.returncode == 2, result.stderr
    assert len(errors) == 1 and message.format(run=run) in errors[0], result.stderr
