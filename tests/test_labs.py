"""Every command of every lab, and of its answers page, runs, so the labs keep working as
the code changes.

Training commands run with a small budget (20 steps, a validation every 10), rollouts with
one episode and videos with 2 frames per simulated second; everything else runs as
written, in a scratch folder. `python train.py`, `evaluate.py` and `figures.py` run as
forks of a process that has done their imports (tests/forked.py), the rest in a new
interpreter. A lab's `python -m pytest ...` names tests of
this very suite, which run here anyway: the command is checked to select at least one
(`--collect-only`; pytest exits with 5 when it selects none), not run a second time. The
same goes for `python -m labs.check N [--build]`: tests/test_lab_exercises.py runs each
such command, on broken and on whole code, so here it is only checked to be one of those.
`text` blocks (the GUI of lab 3, commands that need a
student's own code) are not run; the logic behind the sliders is tested in
tests/test_evaluate.py, the student's code by the build checks.
"""
import glob
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from labs import columns
from services import folder_contract
from tests import forked
from tests.test_lab_exercises import BREAKS, BUILDS

ROOT = Path(__file__).resolve().parents[1]
LABS = sorted((ROOT / "docs" / "labs").glob("0*.md"))
ANSWERS = sorted((ROOT / "docs" / "labs" / "answers").glob("0*.md"))
LAB_CHECKS = ({f"python -m labs.check {p.values[0]}" for p in BREAKS}
              | {f"python -m labs.check {lab} --build" for lab in BUILDS})
FAST = [(r"--steps \d+", "--steps 20 --set eval_every=10 --set eval_episodes=1"),
        (r"--episodes \d+", "--episodes 1"),
        (r"bench_baselines --seeds \d+", "bench_baselines --seeds 1"),
        (r"--search-seeds \d+", "--search-seeds 1"),
        (r"(--video \S+)", r"\1 --fps 2")]          # 2 frames per simulated second, not 25


def commands(lab):
    blocks = re.findall(r"```bash\n(.*?)```", lab.read_text(), flags=re.S)
    return [line.strip() for block in blocks for line in block.splitlines()
            if line.strip().startswith("python")]


def fast(command, cwd):
    """The command as a shell would run it in cwd, with the small budget."""
    for pattern, replacement in FAST:
        command = re.sub(pattern, replacement, command)
    words = []
    for word in shlex.split(command)[1:]:
        if word in ("train.py", "evaluate.py", "figures.py") or word.startswith(("tests/", "docs/")):
            word = str(ROOT / word)              # the commands run in a scratch folder
        words += sorted(glob.glob(word, root_dir=cwd)) or [word] if "*" in word else [word]
    if words[:2] == ["-m", "pytest"]:
        words.append("--collect-only")
    return [sys.executable, *words]


def test_there_are_eight_labs_each_with_commands_exercises_a_check_and_answers():
    assert len(LABS) == 8 and [a.name for a in ANSWERS] == [lab.name[:2] + ".md" for lab in LABS]
    for lab in LABS:
        text = lab.read_text()
        assert commands(lab), lab.name
        for heading in ("**Goal.**", "**Background.**", "## Tasks", "## What you should see",
                        "## Exercises", "## Check your work"):
            assert heading in text, f"{lab.name} lacks {heading}"
        assert f"python -m labs.check {int(lab.name[:2])}" in text, f"{lab.name}: no check"
        assert f"(answers/{lab.name[:2]}.md)" in text, f"{lab.name}: no link to its answers"


@pytest.mark.parametrize("lab", LABS + ANSWERS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_command_of_the_lab_runs(lab, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for command in commands(lab):
        if command.startswith("python -m labs.check"):
            assert command in LAB_CHECKS, f"{command}: test_lab_exercises.py never runs it"
            continue
        words = fast(command, tmp_path)
        script = Path(words[1]).name
        if words[1] == str(ROOT / script) and script in forked.SCRIPTS:
            result = forked.run(script, *words[2:], cwd=tmp_path)   # the command, less start-up
        else:
            result = subprocess.run(words, cwd=tmp_path, env=env, capture_output=True, text=True,
                                    timeout=300)
        assert result.returncode == 0, f"{command}\n{result.stdout[-2000:]}\n{result.stderr[-2000:]}"


def test_labs_columns_prints_each_runs_columns_at_the_steps_they_share(capsys):
    # Lab 6's task 3 reads kl and clip_frac of two runs side by side.
    runs = sorted((ROOT / "docs" / "results" / "rerun" / "fig5a").glob("ppo-*-s[01]"))
    assert columns.main([*map(str, runs), "--columns", "kl", "clip_frac"]) == 0
    header, first, *rest = capsys.readouterr().out.splitlines()
    assert header.split() == ["step", "ppo-Laelaps-Ramp10-v0-s0:", "kl",
                              "ppo-Laelaps-Ramp10-v0-s0:", "clip_frac",
                              "ppo-Laelaps-Ramp10-v0-s1:", "kl", "ppo-Laelaps-Ramp10-v0-s1:",
                              "clip_frac"]
    kept = [folder_contract.read_progress(run)[0] for run in runs]
    assert first.split() == ["500"] + [f"{row[c]:.4g}" for row in kept for c in ("kl", "clip_frac")]
    assert len(rest) == 49                               # 50 validations in 25K steps
    # A column the run does not have: one line that names it, exit status 2.
    assert columns.main([str(runs[0]), "--columns", "kl", "entropy"]) == 2
    assert "has no column entropy" in capsys.readouterr().err
