"""train.py --ray (services/cluster.py): runs as Ray tasks, with the run folders' guarantees.

Real processes and a real local Ray (this machine's cores), as the run-folder tests do:
the same runs give the same folders as local workers; a task whose worker is killed
mid-run (the KILL_AT_SAVE hook) is retried and resumes from its last checkpoint that
came back; a Ctrl-C of the driver leaves every run resumable.
"""
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import torch

from algos.faults import KILL_AT_SAVE
from algos.disk import CHECKPOINT, PROGRESS, read_progress_csv
from algos.training_run import WALL_CLOCK
from services.folder_contract import CONFIG, check_unlocked
from tests.forked import HUNG_AFTER_S, ROOT
from tests.test_run_folder import LONG_PENDULUM, TINY_SAC, start_training, train, wait_for

TWO_SEEDS = [*TINY_SAC, "--env", "Pendulum-v1", "--seeds", 0, 1, "--steps", 40]
NAMES = [f"sac-Pendulum-v1-s{seed}" for seed in (0, 1)]


def rows(run):
    """progress.csv without the wall-clock columns, the only ones two equal runs differ in."""
    return [{k: v for k, v in row.items() if k not in WALL_CLOCK}
            for row in read_progress_csv(run / PROGRESS)[1]]


def settings(run):
    """config.json but the command that made it."""
    return {k: v for k, v in json.loads((run / CONFIG).read_text()).items() if k != "command"}


@pytest.fixture(scope="module")
def ray_and_local(tmp_path_factory):
    """The same two seeds as Ray tasks and as a local worker process."""
    out = tmp_path_factory.mktemp("runs")
    with_ray = train(*TWO_SEEDS, "--ray", "--out", out / "ray")
    local = train(*TWO_SEEDS, "--workers", 1, "--out", out / "local")
    assert with_ray.returncode == 0, with_ray.stderr[-3000:]
    assert local.returncode == 0, local.stderr[-3000:]
    return out / "ray", out / "local"


def test_ray_tasks_give_the_same_run_folders_as_local_workers(ray_and_local):
    with_ray, local = ray_and_local
    for name in NAMES:
        np.testing.assert_equal(rows(with_ray / name), rows(local / name))    # NaN == NaN
        assert [r["step"] for r in rows(with_ray / name)] == [10, 20, 30, 40]
        assert settings(with_ray / name) == settings(local / name)
        a = torch.load(with_ray / name / CHECKPOINT, weights_only=True)
        b = torch.load(local / name / CHECKPOINT, weights_only=True)
        for part in a["agent"]["pi"]:
            assert torch.equal(a["agent"]["pi"][part], b["agent"]["pi"][part])
        assert (with_ray / name / "learning_curve.png").exists()
        assert not list((with_ray / name).glob("*.tmp"))


@pytest.mark.posix
def test_a_task_killed_mid_run_is_retried_from_its_last_checkpoint(ray_and_local, tmp_path):
    # Each first attempt is SIGKILLed just before its third save (step 30): the checkpoints
    # of steps 10 and 20 came back. The retry resumes from step 20, replaying the episode
    # under way: every row is the uninterrupted run's, and no step is logged twice.
    killed = train(*TWO_SEEDS, "--ray", "--out", tmp_path, env={**os.environ, KILL_AT_SAVE: "3"})
    assert killed.returncode == 0, killed.stderr[-3000:]
    uninterrupted, _ = ray_and_local
    for name in NAMES:
        assert "retried 1 time" in killed.stderr and name in killed.stderr
        got, whole = rows(tmp_path / name), rows(uninterrupted / name)
        assert [r["step"] for r in got] == [10, 20, 30, 40]
        np.testing.assert_equal(got, whole)
        assert torch.load(tmp_path / name / CHECKPOINT, weights_only=True)["step"] == 40


@pytest.mark.posix
def test_ctrl_c_of_the_driver_stops_every_task_with_a_checkpoint_that_resumes(tmp_path):
    driver = start_training("--algo", "sac", *LONG_PENDULUM, "--seeds", 0, 1, "--ray",
                            "--out", tmp_path)
    runs = [tmp_path / name for name in NAMES]
    for run in runs:
        wait_for(run / CHECKPOINT, driver)           # a checkpoint came back from each task
    os.kill(driver.pid, signal.SIGINT)
    _, err = driver.communicate(timeout=HUNG_AFTER_S)
    assert driver.returncode == 128 + signal.SIGINT, err[-3000:]
    assert f"--resume {runs[0]} {runs[1]} --ray" in err
    for run in runs:
        check_unlocked(run)
        step = torch.load(run / CHECKPOINT, weights_only=True)["step"]
        assert step > 0 and [r["step"] for r in rows(run)][-1] <= step
        again = train("--resume", run, "--steps", step + 50)
        assert again.returncode == 0, again.stderr[-3000:]
        steps = [r["step"] for r in rows(run)]
        assert steps == sorted(set(steps)) and steps[-1] == step + 50


def test_a_ray_task_loads_the_runner_and_no_command_line():
    # services/cluster.py trains through services/launch.py, as train.py does: no import circle, and a Ray
    # worker never loads train.py or evaluate.py (their argument parsers, git, rollouts).
    code = ("import sys; from services import numerics; numerics.configure(); "
            "from services import cluster, launch; "
            "print(sorted(m for m in ('train', 'evaluate') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
