"""train.py, run as a user runs it: in a process of its own (tests/forked.py), on small budgets."""
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from services import numerics
from algos import ddpg, ppo, sac
from algos.faults import INTERRUPT_AT_STEP, KILL_AT_SAVE
from algos.disk import MiB, read_progress_csv
from algos.training_run import WALL_CLOCK
from tests import forked
from tests.system import AS_SYSTEM
from tests.test_run_folder import start_training, train, wait_for
from train import main as train_main, parser, plan

ROOT = Path(__file__).resolve().parents[1]

ALGOS_LOGGED = {"ddpg": ddpg.LOGGED, "sac": sac.LOGGED, "ppo": ppo.LOGGED}   # the diagnostics
# Short runs on the training ramp: a few steps, validation every 10 of them.
TINY = {"ddpg": ["--set", "update_after=5"],
        "sac": ["--set", "update_after=5"],
        "ppo": ["--set", "rollout_steps=16", "--set", "minibatch_size=8", "--set", "epochs=2"]}


def tiny_run(algo, out, steps=20):
    return train("--algo", algo, "--steps", steps, "--out", out, "--set", "eval_every=10",
                 "--set", "eval_episodes=1", *TINY[algo])


@pytest.mark.parametrize("algo", ["ddpg", "sac", "ppo"])
def test_a_short_run_writes_every_file(uninterrupted, algo):
    out, result = uninterrupted[algo]              # 50 steps, a validation every 10
    assert "done:" in result.stdout and str(out) in result.stdout
    settings = json.loads((out / "config.json").read_text())
    assert settings["algo"] == algo and settings["env"] == "Laelaps-Ramp10-v0"
    assert settings["config"]["total_steps"] == 50 and settings["config"]["eval_every"] == 10
    assert set(settings["versions"]) == {"torch", "pybullet", "gymnasium", "numpy"}
    # What computed it: the numerics mode (the suite's), the CPU, torch's kernels and threads.
    assert set(settings["numerics"]) == {"mode", "cpu", "torch_cpu_capability", "torch_threads",
                                         "recorded_bits"}
    assert settings["numerics"]["mode"] == numerics.mode()
    # Whether its numbers are the kept runs' bit for bit: on Linux x86-64 with AVX2 and FMA
    # in portable numerics they are ("hold"); elsewhere the record and one line say why not.
    why = numerics.why_bits_differ() if numerics.mode() == "portable" else None
    expected = ("hold" if why is None else f"not expected: {why}") if numerics.mode() == "portable" \
        else "not expected: native numerics"
    assert settings["numerics"]["recorded_bits"] == expected
    assert ("note:" in result.stderr) == (why is not None)
    assert settings["git_commit"]
    lines = (out / "progress.csv").read_text().splitlines()
    assert lines[0].startswith("step,eval_return") and len(lines) == 6      # header + 5 rows
    every_algo = {"train_return_min", "train_return_max", "steps_per_s", "updates_per_s"}
    assert set(ALGOS_LOGGED[algo]) | every_algo <= set(lines[0].split(","))
    assert f"{algo}: " in result.stderr and " parameters" in result.stderr  # the count at start
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert state["algo"] == algo and state["step"] == 50
    assert (out / "learning_curve.png").stat().st_size > 1000


@pytest.mark.posix
def test_ctrl_c_saves_and_resume_continues_appending(tmp_path):
    out = tmp_path / "run"
    proc = start_training("--algo", "ddpg", "--env", "Pendulum-v1", "--steps", 100000, "--out", out,
                          "--set", "eval_every=100", "--set", "eval_episodes=1",
                          "--set", "hidden=16,16")
    wait_for(out / "checkpoint.pt", proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert f"python train.py --resume {out}" in err
    saved = torch.load(out / "checkpoint.pt", weights_only=True)["step"]
    assert saved > 0
    rows_before = (out / "progress.csv").read_text().splitlines()

    result = train("--resume", out, "--steps", saved + 100)
    assert result.returncode == 0, result.stderr
    rows_after = (out / "progress.csv").read_text().splitlines()
    assert rows_after[:len(rows_before)] == rows_before                   # appended, not rewritten
    assert int(rows_after[-1].split(",")[0]) == saved + 100
    assert json.loads((out / "config.json").read_text())["config"]["total_steps"] == saved + 100


def steps_logged(run_dir):
    lines = (run_dir / "progress.csv").read_text().splitlines()[1:]
    return [int(line.split(",")[0]) for line in lines]


def rows(run_dir):
    """progress.csv without the wall-clock columns, the only ones a resumed run may differ in."""
    return [{k: v for k, v in row.items() if k not in WALL_CLOCK}
            for row in read_progress_csv(run_dir / "progress.csv")[1]]


# --- A stopped run resumes to the run that never stopped ---------------------------------------
# 50 steps on the training ramp, validations every 10: each variant once without a stop.
VARIANTS = {"ddpg": ["--algo", "ddpg", *TINY["ddpg"]], "sac": ["--algo", "sac", *TINY["sac"]],
            "ppo": ["--algo", "ppo", *TINY["ppo"]],
            "sac-authors": ["--algo", "sac", "--preset", "authors", *TINY["sac"]]}
EVERY_10 = ["--set", "eval_every=10", "--set", "eval_episodes=1"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    def run(variant):
        out = tmp_path_factory.mktemp("whole") / variant
        result = train(*VARIANTS[variant], *EVERY_10, "--steps", 50, "--out", out)
        assert result.returncode == 0, result.stderr
        return out, result
    return {variant: run(variant) for variant in VARIANTS}


def replayed(stderr):
    """The env steps a resume replayed, from its line; None if it printed none."""
    match = re.search(r"was replayed \((\d+) env steps", stderr)
    return int(match.group(1)) if match else None


@pytest.mark.posix
@pytest.mark.parametrize("variant", VARIANTS)
def test_ctrl_c_and_a_kill_then_resume_give_the_run_that_never_stopped(tmp_path, variant,
                                                                       uninterrupted):
    run = tmp_path / "run"
    # Ctrl-C (a real SIGINT, sent by the process to itself after step 25): between two
    # validations, with the statistics of steps 21-25 gathered, in an episode or a rollout.
    stopped = train(*VARIANTS[variant], *EVERY_10, "--steps", 50, "--out", run,
                    env={**os.environ, INTERRUPT_AT_STEP: "25"})
    assert stopped.returncode == 130, stopped.stderr
    assert torch.load(run / "checkpoint.pt", weights_only=True)["step"] == 25
    # SIGKILL just before the resumed process's second save: the row of step 40 is written,
    # its checkpoint is not; the checkpoint of step 30 is kept.
    killed = train("--resume", run, env={**os.environ, KILL_AT_SAVE: "2"})
    assert killed.returncode == -signal.SIGKILL
    assert steps_logged(run) == [10, 20, 30, 40]
    resumed = train("--resume", run)
    assert resumed.returncode == 0, resumed.stderr
    assert "continues exactly" in killed.stderr and "continues exactly" in resumed.stderr
    assert replayed(killed.stderr) + replayed(resumed.stderr) > 0    # an episode was under way
    np.testing.assert_equal(rows(run), rows(uninterrupted[variant][0]))   # nan == nan too


@pytest.mark.posix
def test_a_full_disk_then_resume_gives_the_run_that_never_stopped(tmp_path, uninterrupted):
    # RLIMIT_FSIZE of 1 MB: the resumed process can write its row of step 30 but not the
    # checkpoint (about 9 MB), as on a full disk; freed, the next resume goes on from step 20.
    def small_disk():
        import resource                           # POSIX's, as SIGXFSZ
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (MiB, MiB))

    run = tmp_path / "run"
    assert train(*VARIANTS["sac"], *EVERY_10, "--steps", 20, "--out", run).returncode == 0
    full = subprocess.run([sys.executable, "train.py", "--resume", str(run), "--steps", "50"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          preexec_fn=small_disk)        # a real interpreter, limited
    assert full.returncode == 1, full.stderr
    assert "is the disk full?" in full.stderr and "the checkpoint of step 20 is kept" in full.stderr
    assert not list(run.glob("*.tmp"))
    resumed = train("--resume", run)
    assert resumed.returncode == 0, resumed.stderr
    np.testing.assert_equal(rows(run), rows(uninterrupted["sac"][0]))


def test_a_checkpoint_from_before_exact_resumes_is_refused_and_its_folder_left_as_it_was(
        tmp_path):
    # Its checkpoint holds no episode record, OU state or statistics since the last row:
    # no exact resume is possible, so none is tried (docs/run-folders.md says why).
    run = tmp_path / "run"
    assert train(*VARIANTS["ddpg"], *EVERY_10, "--steps", 20, "--out", run).returncode == 0
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    for key in ("episode", "window", "action_space", "noise"):
        del state[key]
    torch.save(state, run / "checkpoint.pt")
    before = {path.name: path.read_bytes() for path in run.iterdir()}
    resumed = train("--resume", run, "--steps", 30)
    assert resumed.returncode == 2
    assert resumed.stderr.strip().splitlines()[-1].startswith(f"error: cannot resume {run}: ")
    assert "was written before resumes were exact" in resumed.stderr
    assert {path.name: path.read_bytes() for path in run.iterdir()} == before


def test_several_seeds_run_in_parallel_each_in_its_own_folder(tmp_path):
    result = train("--algo", "sac", "--env", "Pendulum-v1", "--seeds", 0, 1, "--workers", 2,
                   "--steps", 40, "--out", tmp_path, "--set", "eval_every=20",
                   "--set", "eval_episodes=1", "--set", "hidden=16,16", "--set", "update_after=10")
    assert result.returncode == 0, result.stderr
    for seed in (0, 1):
        run = tmp_path / f"sac-Pendulum-v1-s{seed}"
        assert json.loads((run / "config.json").read_text())["config"]["seed"] == seed
        assert len((run / "progress.csv").read_text().splitlines()) == 3


PENDULUM = ["--env", "Pendulum-v1", "--set", "eval_every=20", "--set", "eval_episodes=1",
            "--set", "hidden=16,16", "--set", "update_after=10"]


def test_a_sweep_makes_one_run_per_value_named_after_it(tmp_path):
    result = train("--algo", "sac", "--sweep", "inv_alpha=10,100", "--workers", 2, "--steps", 20,
                   "--out", tmp_path, *PENDULUM)
    assert result.returncode == 0, result.stderr
    for value in (10, 100):
        run = tmp_path / f"sac-Pendulum-v1-s0-inv_alpha-{value}"
        assert json.loads((run / "config.json").read_text())["config"]["inv_alpha"] == value
        assert (run / "progress.csv").exists()


def test_resume_of_several_runs_skips_the_complete_and_starts_the_unstarted(tmp_path, capsys):
    done = tmp_path / "done"
    assert train("--algo", "sac", "--steps", 20, "--out", done, *PENDULUM).returncode == 0
    done_rows = (done / "progress.csv").read_text()
    # A run a stopped multi-run command planned but never began: config.json alone.
    planned = tmp_path / "planned"
    planned.mkdir()
    settings = json.loads((done / "config.json").read_text())
    settings["config"]["seed"] = 1
    (planned / "config.json").write_text(json.dumps(settings))

    result = train("--resume", done, planned, "--workers", 2)
    assert result.returncode == 0, result.stderr
    assert f"{done}: complete at 20 steps, nothing to do" in result.stderr
    assert (done / "progress.csv").read_text() == done_rows
    assert torch.load(planned / "checkpoint.pt", weights_only=True)["step"] == 20

    # A checkpoint lost beside a progress.csv of two rows (more than a kill in the first
    # save leaves) is refused, so the rows are never rewritten.
    assert train("--resume", planned, "--steps", 40).returncode == 0
    (planned / "checkpoint.pt").unlink()
    code, err = refused(["--resume", planned], capsys)
    assert code == 2
    assert "progress.csv has 2 rows but there is no checkpoint.pt" in err


def test_help_lists_every_config_field_with_its_default():
    result = train("--help")
    assert result.returncode == 0
    for text in ("inv_alpha = 150.0", "ou_theta = 0.15", "rollout_steps = 256", "clip_eps = 0.2"):
        assert text in result.stdout


def test_help_lists_what_the_authors_preset_sets():
    result = train("--help")
    assert "--preset authors sets" in result.stdout
    assert "sac: explore=ou, actor_loss=deterministic, fixed_std=True" in result.stdout


def test_the_authors_preset_sets_its_fields_and_set_overrides_them(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    jobs, settings = plan(parser().parse_args(["--algo", "sac", "ddpg", "ppo", "--preset",
                                               "authors"]))
    for algo, module in (("sac", sac), ("ddpg", ddpg), ("ppo", ppo)):
        cfg = next(job[2] for job in jobs if job[0] == algo)
        assert all(getattr(cfg, name) == value for name, value in module.AUTHORS.items())
        assert Path("runs", f"{algo}-authors-Laelaps-Ramp10-v0-s0") in settings
    jobs, settings = plan(parser().parse_args(["--algo", "sac", "--preset", "authors", "--set",
                                               "lr_q=0.001"]))
    recorded = next(iter(settings.values()))["config"]
    assert (recorded["lr_q"], recorded["explore"], recorded["two_q"]) == (0.001, "ou", True)
    assert not (tmp_path / "runs").exists()                  # plan() writes nothing


def refused(argv, capsys):
    """(exit status, stderr) of train.py's main in this process: a traceback would fail
    the test as an exception."""
    try:
        code = train_main([str(a) for a in argv])
    except SystemExit as exit:           # argparse's own errors
        code = exit.code
    return code, capsys.readouterr().err


# Bad input, by class: each is one line on stderr, exit status 2, before anything is written.
BAD_INPUT = {
    "options": [
        (["--algo", "a2c"], "invalid choice: 'a2c'"),
        ([], "--algo is required"),
        (["--algo", "sac", "sac"], "an algorithm is given twice"),
        (["--algo", "ddpg", "--steps", "0"], "--steps must be positive"),
        (["--algo", "ddpg", "--steps", "-5"], "--steps must be positive"),
        (["--algo", "sac", "--workers", "0"], "--workers must be positive"),
        (["--algo", "sac", "--steps", "ten"], "invalid int value: 'ten'"),
    ],
    "where": [
        (["--algo", "sac", "--seeds", "0", "1", "--ray", "--workers", "2"], "not both"),
        (["--algo", "sac", "--cpus-per-run", "2"], "--cpus-per-run is a setting of --ray"),
        (["--algo", "sac", "--ray", "--cpus-per-run", "0"], "--cpus-per-run must be positive"),
        (["--algo", "sac", "--ray", "--tensorboard"], "--tensorboard writes on the worker's disk"),
    ],
    "env": [
        (["--algo", "sac", "--env", "Nope-v9"], "unknown env id 'Nope-v9'"),
        (["--algo", "sac", "--env", "CartPole-v1"], "a Box is needed"),
    ],
    "seeds": [
        (["--algo", "sac", "--seed", "-1"], "SACConfig.seed must lie in [0, 4294967295], got -1"),
        (["--algo", "sac", "--seed", str(2**40)], "SACConfig.seed must lie in [0, 4294967295]"),
        (["--algo", "sac", "--seeds", "0", "0"], "a seed is given twice"),
        (["--algo", "sac", "--seed", "1", "--seeds", "2", "3"], "not both"),
        (["--algo", "sac", "--seed", "2", "--set", "seed=5"], "give the seed once"),
        (["--algo", "sac", "--sweep", "seed=1,2"], "use --seeds 1 2"),
    ],
    "config fields": [
        (["--algo", "sac", "--set", "learning_rate=1"],
         "sac has no field 'learning_rate'; fields: total_steps"),
        (["--algo", "ppo", "--set", "two_q=true"], "ppo has no field 'two_q'"),
        (["--algo", "sac", "--set", "lr_pi"], "--set lr_pi: expected field=value"),
        (["--algo", "sac", "--set", "lr_pi=fast"], "--set lr_pi=fast: expected a number"),
        (["--algo", "sac", "--set", "batch_size=2.5"], "--set batch_size=2.5: expected an integer"),
        (["--algo", "sac", "--set", "two_q=maybe"], "--set two_q=maybe: expected true or false"),
        (["--algo", "sac", "--set", "hidden=64,x"], "expected comma-separated integers"),
        (["--algo", "sac", "--set", "hidden=-5,4"], "SACConfig.hidden must be one or more positive integers"),
        (["--algo", "sac", "--set", "hidden=0"], "SACConfig.hidden must be one or more positive integers"),
        (["--algo", "sac", "--set", "device=tpu"], "SACConfig.device must be cpu, cuda or cuda:N"),
        (["--algo", "sac", "--set", "optimizer=nadam"], "SACConfig.optimizer must be one of"),
        (["--algo", "sac", "--set", "lr_pi=-1"], "SACConfig.lr_pi must be positive"),
        (["--algo", "sac", "--set", "lr_q=1e30"], "SACConfig.lr_q must lie in (0, 1], got 1e+30"),
        (["--algo", "sac", "--set", "lr_pi=nan"], "SACConfig.lr_pi must be a finite number, got nan"),
        (["--algo", "sac", "--set", "gamma=inf"], "SACConfig.gamma must be a finite number, got inf"),
        (["--algo", "ddpg", "--set", "ou_sigma=nan"], "DDPGConfig.ou_sigma must be a finite number"),
        (["--algo", "ddpg", "--set", "ou_mu=-inf"], "DDPGConfig.ou_mu must be a finite number"),
        (["--algo", "ppo", "--set", "log_std_init=inf"], "PPOConfig.log_std_init must be a finite"),
        (["--algo", "ppo", "--set", "lam=1.5"], "PPOConfig.lam must lie in [0, 1]"),
        (["--algo", "sac", "--set", "batch_size=256", "--set", "buffer_size=100"], "must not exceed"),
    ],
    "sizes beyond the machine": [
        (["--algo", "sac", "--set", "buffer_size=1000000000000"], "more than this machine's"),
        (["--algo", "ppo", "--set", "hidden=1000000,1000000"], "more than this machine's"),
    ],

    "sweeps": [
        (["--algo", "sac", "--sweep", "inv_alpha"], "--sweep inv_alpha: expected field=value1,value2"),
        (["--algo", "sac", "--sweep", "inv_alpha=15,lots"], "--set inv_alpha=lots: expected a number"),
        (["--algo", "sac", "--sweep", "inv_alpha=15,15"], "a value is given twice"),
        (["--algo", "sac", "--sweep", "hidden=64,64"], "a tuple field cannot be swept"),
        (["--algo", "sac", "ddpg", "--sweep", "lr_pi=1e-3"], "give a single --algo"),
    ],
}


@pytest.mark.parametrize("args, message", [case for cases in BAD_INPUT.values() for case in cases],
                         ids=[f"{kind}: {' '.join(args)}" for kind, cases in BAD_INPUT.items()
                              for args, _ in cases])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    code, err = refused([*args, "--out", tmp_path / "never"], capsys)
    assert code == 2 and message in err
    assert len([line for line in err.splitlines() if "error" in line]) == 1     # one line
    assert not (tmp_path / "never").exists()


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("finished") / "run"
    assert train("--algo", "sac", "--steps", 20, "--out", run, *PENDULUM).returncode == 0
    return run


@pytest.mark.parametrize("args, message", [
    (["--set", "lr_pi=1e-3"], "takes only --steps (a longer total), --workers or --ray: remove --set"),
    (["--env", "Pendulum-v1"], "remove --env"),
    (["--seed", "3"], "remove --seed"),
    (["--seed", "0"], "remove --seed"),
    (["--seeds", "1", "2"], "remove --seeds"),
    (["--sweep", "inv_alpha=1,2"], "remove --sweep"),
    (["--out", "elsewhere"], "remove --out"),
    (["--device", "cpu"], "remove --device"),
    (["--workers", "0"], "--workers must be positive"),
    (["--preset", "authors"], "remove --preset"),
    (["--steps", "10"], "is already at step 20; a resume can only train longer"),
    (["--algo", "ppo"], "is a sac run"),
    (["{run}"], "a run folder is given twice"),
])
def test_resume_refuses_what_it_cannot_honour(finished_run, capsys, args, message):
    before = {p.name: p.stat().st_mtime_ns for p in finished_run.iterdir()}
    code, err = refused(["--resume", finished_run, *[a.format(run=finished_run) for a in args]],
                        capsys)
    assert code == 2 and message in err
    assert {p.name: p.stat().st_mtime_ns for p in finished_run.iterdir()} == before


@pytest.mark.parametrize("out, message", [
    ("{file}/run", "is a file, not a folder"),
    ("/proc/laelaps-run", "cannot write /proc/laelaps-run"),
    ("{tmp}/" + "x" * 300, "is longer than 255 bytes"),
])
def test_an_out_that_cannot_be_made_is_refused_and_leaves_nothing(tmp_path, capsys, out, message):
    (tmp_path / "file").write_text("a file")
    before = sorted(tmp_path.iterdir())
    code, err = refused(["--algo", "sac", "--seeds", 0, 1, "--out",
                         out.format(file=tmp_path / "file", tmp=tmp_path)], capsys)
    assert code == 2 and message in err
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.parametrize("args, seeds, names", [
    (["--set", "seed=5"], [5], ["sac-Laelaps-Ramp10-v0-s5"]),
    (["--seed", "7"], [7], ["sac-Laelaps-Ramp10-v0-s7"]),
    (["--seeds", "1", "2", "--sweep", "inv_alpha=15,50"], [1, 1, 2, 2],
     ["sac-Laelaps-Ramp10-v0-s1-inv_alpha-15", "sac-Laelaps-Ramp10-v0-s1-inv_alpha-50",
      "sac-Laelaps-Ramp10-v0-s2-inv_alpha-15", "sac-Laelaps-Ramp10-v0-s2-inv_alpha-50"]),
    ([], [0], ["sac-Laelaps-Ramp10-v0-s0"]),
])
def test_the_seed_is_the_one_asked_for(tmp_path, monkeypatch, args, seeds, names):
    monkeypatch.chdir(tmp_path)                              # default --out: runs/...
    jobs, settings = plan(parser().parse_args(["--algo", "sac", *args]))
    assert [job[2].seed for job in jobs] == seeds
    assert [job[3].name for job in jobs] == names
    assert [s["config"]["seed"] for s in settings.values()] == seeds
    assert not (tmp_path / "runs").exists()                  # plan() writes nothing


def test_an_existing_run_folder_is_never_overwritten(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "keep.txt").write_text("precious")
    code, err = refused(["--algo", "sac", "--out", tmp_path / "run"], capsys)
    assert code == 2 and "is never overwritten" in err
    assert "--resume" in err
    assert (tmp_path / "run" / "keep.txt").read_text() == "precious"


# The refusals below run train.py's main in this process (refused): the run they refuse is
# made by a real command, and a traceback would fail the test as an exception.
def test_resume_refuses_missing_truncated_or_foreign_checkpoints(tmp_path, capsys):
    code, err = refused(["--resume", tmp_path / "nothing"], capsys)
    assert code == 2 and "cannot resume" in err

    run = tmp_path / "run"
    assert tiny_run("sac", run, steps=10).returncode == 0
    data = (run / "checkpoint.pt").read_bytes()
    (run / "checkpoint.pt").write_bytes(data[: len(data) // 3])
    code, err = refused(["--resume", run], capsys)
    assert code == 2 and "cannot load checkpoint" in err

    torch.save({"algo": "ddpg"}, run / "checkpoint.pt")
    code, err = refused(["--resume", run], capsys)
    assert code == 2 and "is from 'ddpg', not 'sac'" in err

    settings = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**settings, "algo": "ddpg"}))
    code, err = refused(["--resume", run], capsys)
    assert code == 2 and "the config does not fit DDPGConfig" in err


def test_resume_refuses_a_checkpoint_whose_tensors_do_not_fit(tmp_path, capsys):
    run = tmp_path / "run"
    assert tiny_run("sac", run, steps=10).returncode == 0
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    state["buffer"]["o"] = torch.zeros(3, 3)                 # edited: the wrong shape
    torch.save(state, run / "checkpoint.pt")
    code, err = refused(["--resume", run, "--steps", 20], capsys)
    assert code == 2
    assert "cannot resume" in err and "does not fit this config's networks" in err


def test_tensorboard_is_optional_and_gets_the_same_rows(tmp_path, capsys):
    if importlib.util.find_spec("tensorboard") is None:
        # Not installed (as in CI): one line naming the package, before anything is written.
        code, err = refused(["--algo", "sac", "--tensorboard", "--out", tmp_path / "r"], capsys)
        assert code == 2 and "pip install tensorboard" in err
        assert not (tmp_path / "r").exists()
    else:
        result = tiny_run("sac", tmp_path / "r", steps=10)
        assert result.returncode == 0
        assert train("--resume", tmp_path / "r", "--steps", 20, "--tensorboard").returncode == 0
        assert list((tmp_path / "r" / "tensorboard").glob("events.out.tfevents.*"))


def test_ray_is_optional_and_its_absence_is_one_line(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "ray" else real(name, *a))
    code, err = refused(["--algo", "sac", "--ray", "--out", tmp_path / "r"], capsys)
    assert code == 2 and "pip install -r requirements-ray.txt" in err
    assert not (tmp_path / "r").exists()


def resume_in(mode, run, *args):
    """train.py --resume run in a new interpreter that computes in `mode` (--native and
    the settings act only as an interpreter starts: not a fork)."""
    return subprocess.run([sys.executable, "train.py", "--resume", run, "--steps", "20", *args],
                          cwd=ROOT, capture_output=True, text=True, env=numerics.environ(mode))


def test_a_resume_goes_on_in_the_numerics_the_run_began_with(tmp_path):
    run = tmp_path / "run"
    assert tiny_run("sac", run, steps=10).returncode == 0          # in the suite's mode
    made = numerics.mode()
    assert json.loads((run / "config.json").read_text())["numerics"]["mode"] == made
    other = resume_in("native" if made == "portable" else "portable", run)
    assert other.returncode == 2
    assert other.stderr.strip().splitlines()[-1].startswith(
        f"error: {run} was trained with {made} numerics: resume it ")
    assert train("--resume", run, "--steps", "20").returncode == 0     # a fork: the suite's mode


def test_a_run_made_before_runs_recorded_their_numerics_resumes_only_natively(tmp_path, capsys,
                                                                             monkeypatch):
    run = tmp_path / "run"
    assert tiny_run("sac", run, steps=10).returncode == 0
    settings = json.loads((run / "config.json").read_text())
    del settings["numerics"]
    (run / "config.json").write_text(json.dumps(settings))
    monkeypatch.setenv(numerics.VARIABLE, "portable")       # refused before any work: in-process
    code, err = refused(["--resume", run, "--steps", "20"], capsys)
    assert code == 2
    assert "was trained with native numerics (it was made before runs recorded it): resume " \
           "it with --native" in err
    native = resume_in("portable", run, "--native")          # the flag a user would add
    assert native.returncode == 0, native.stderr[-2000:]


def test_native_in_a_process_that_already_computes_portably_is_refused(tmp_path, capsys,
                                                                       monkeypatch):
    monkeypatch.setenv(numerics.VARIABLE, "portable")       # as this process computes
    code, err = refused(["--algo", "sac", "--native", "--out", tmp_path / "run"], capsys)
    assert code == 2 and "--native takes effect only as the command starts" in err
    assert not (tmp_path / "run").exists()


def test_more_threads_per_ray_run_are_refused_in_portable_numerics(tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.setenv(numerics.VARIABLE, "portable")
    code, err = refused(["--algo", "sac", "--ray", "--cpus-per-run", "2", "--out",
                         tmp_path / "run"], capsys)
    assert code == 2 and "portable numerics compute on one thread" in err


@pytest.mark.posix
def test_the_resume_command_printed_for_a_native_run_carries_native(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "train.py", "--native", "--algo", "ddpg", "--env",
                             "Pendulum-v1", "--steps", "100000", "--out", out, "--set",
                             "eval_every=100", "--set", "eval_episodes=1", "--set", "hidden=16,16"],
                            cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=numerics.environ("portable"))
    wait_for(out / "checkpoint.pt", proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == f"resume with: python train.py --resume {out} --native"


# --- Where the system has no fcntl and no O_NOFOLLOW, as on Windows ----------------------------
def as_windows(*args, env=None):
    """A command in a real interpreter with fcntl, O_NOFOLLOW, O_NONBLOCK and fchmod hidden
    and msvcrt's lock in their place (tests/as_windows.py)."""
    return subprocess.run([sys.executable, "-m", "tests.as_windows", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, env=env, timeout=forked.HUNG_AFTER_S)


@pytest.mark.posix          # Windows' code path, taken on POSIX (tests/as_windows.py)
def test_without_fcntl_a_run_trains_stops_resumes_exactly_and_evaluates(tmp_path, uninterrupted):
    assert as_windows("-c", "import train, evaluate, figures").returncode == 0
    run = tmp_path / "run"
    stopped = as_windows("train.py", *VARIANTS["ddpg"], *EVERY_10, "--steps", 50, "--out", run,
                         env={**os.environ, INTERRUPT_AT_STEP: "25"})
    assert stopped.returncode == 130, stopped.stderr
    resumed = as_windows("train.py", "--resume", run)
    assert resumed.returncode == 0, resumed.stderr
    assert "continues exactly" in resumed.stderr
    np.testing.assert_equal(rows(run), rows(uninterrupted["ddpg"][0]))
    played = as_windows("evaluate.py", run, "--episodes", 1)
    assert played.returncode == 0 and "mean return" in played.stdout, played.stderr
    summed = as_windows("figures.py", run, "--summary")
    assert summed.returncode == 0 and "ddpg: reached 3.0 in" in summed.stdout, summed.stderr


@pytest.mark.posix          # Windows' code path, taken on POSIX (tests/as_windows.py)
def test_without_fcntl_msvcrts_lock_keeps_a_second_process_out(tmp_path, monkeypatch):
    from services import folder_contract
    from tests import as_windows as windows
    monkeypatch.setattr(folder_contract, "fcntl", None)
    monkeypatch.setattr(folder_contract, "msvcrt", windows, raising=False)
    check = f"from services import folder_contract; folder_contract.check_unlocked({str(tmp_path)!r})"
    with folder_contract.locked(tmp_path):
        held = as_windows("-c", check)
        assert held.returncode != 0 and "is being trained by process" in held.stderr
    assert as_windows("-c", check).returncode == 0          # given back when the file closed


@pytest.mark.posix          # Windows' code path, taken on POSIX (tests/as_windows.py)
def test_without_o_nofollow_a_lock_that_is_a_link_is_refused_before_it_is_opened(tmp_path,
                                                                                  monkeypatch):
    from services import folder_contract
    from services.cli import UsageError
    monkeypatch.delattr(os, "O_NOFOLLOW")
    mine = tmp_path / "mine.txt"
    mine.write_text("a file of the reader's")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / ".lock").symlink_to(mine)
    with pytest.raises(UsageError, match="is a link"):
        folder_contract.check_unlocked(tmp_path / "run")
    assert mine.read_text() == "a file of the reader's"


def test_where_posix_is_missing_its_tests_skip_and_say_why_and_commands_run_unforked():
    # Made to believe it runs on Windows (tests/forked.py): a test that kills a process
    # skips with the reason, and one that runs evaluate.py runs it in a new interpreter
    # (forked.Interpreted).
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0",
                           "tests/test_run_folder.py::test_a_kill_in_the_first_save_leaves_a_"
                           "run_that_resumes_from_step_0",
                           "tests/test_evaluate.py::test_neutral_policy_baseline_reaches_the_goal_on_"
                           "flat_ground"],
                          cwd=ROOT, text=True, capture_output=True, timeout=forked.HUNG_AFTER_S,
                          env={**os.environ, AS_SYSTEM: "windows"})
    assert done.returncode == 0, done.stdout[-2000:]
    assert "1 passed, 1 skipped" in done.stdout
    assert "needs POSIX, which this system is not" in done.stdout
