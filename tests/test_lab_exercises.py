"""The labs' exercises can fail: every break is caught, every build check can be met.

A lab page's "Break it" exercise shows its break as a `diff` block (the lines to change,
with a few lines around them). Here each break is applied to a copy of the repository,
and the lab's check (`python -m labs.check N`) must then fail, on an assertion whose
message names the rule that broke (RULES), not on an import error or with a catch-all of
the lab's rules: a check that cannot fail is caught here. The
`diff` blocks of docs/labs/answers/NN.md are the answer key's code for lab N's "Build it"
exercise: the build check must fail on the skeleton and pass once they are applied.
"""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LABS = sorted((ROOT / "docs" / "labs").glob("0*.md"))
ANSWERS = ROOT / "docs" / "labs" / "answers"
# __pycache__ is copied: copytree keeps each file's mtime, so the compiled modules stay valid
# for every file but the one a break changes, which is compiled again.
NOT_COPIED = shutil.ignore_patterns(".git", "runs", ".pytest_cache", ".venv")


def lab_number(page):
    return int(page.name[:2])


def diffs(page):
    """(path, old text, new text) of each `diff` block of a page: a `--- path` line, then
    lines that start with ' ' (kept), '-' (removed) or '+' (added)."""
    found = []
    for block in re.findall(r"```diff\n(.*?)```", page.read_text(), flags=re.S):
        header, *lines = block.splitlines()
        assert header.startswith("--- "), f"{page.name}: a diff block starts with '--- path'"
        old = [line[1:] for line in lines if line[:1] in (" ", "-")]
        new = [line[1:] for line in lines if line[:1] in (" ", "+")]
        found.append((header[4:].strip(), "\n".join(old) + "\n", "\n".join(new) + "\n"))
    return found


def apply(tree, path, old, new):
    file = tree / path
    text = file.read_text()
    assert text.count(old) == 1, f"{path}: the lines to change must occur once:\n{old}"
    file.write_text(text.replace(old, new))


def copy_of_the_repository(tmp_path):
    tree = tmp_path / "repo"
    shutil.copytree(ROOT, tree, ignore=NOT_COPIED)
    return tree


def check(tree, *args):
    return subprocess.run([sys.executable, "-m", "labs.check", *args], cwd=tree,
                          env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True,
                          text=True, timeout=300)


# What each break's message must name: the rule it broke, in the words of its check.
RULES = {
    "lab1-0": "dθ/dt = 0 at both ends of the swing",
    "lab1-1": "a foot on the ground pushes backwards",
    "lab2-0": "the law of cosines has two solutions",
    "lab2-1": "the speed limit caps only torque in the direction of motion",
    "lab3-0": "the env must remember each step's CoM",
    "lab4-0": "without noise.reset() when an episode ends",
    "lab4-1": "Store `terminated`, never `terminated or truncated`",
    "lab5-0": "subtract Σ log(1 - tanh²(u_i))",
    "lab5-1": "is data for V and must be computed under torch.no_grad()",
    "lab5-2": "a validation that samples measures the exploring policy",
    "lab5-3": "feeds it to Q as it is, unsquashed",
    "lab6-0": "Â flows back across an episode's end",
    "lab6-1": "δ does not bootstrap at t = 3, where the time limit cut the episode short",
    "lab6-2": "a validation that samples measures the exploring Gaussian",
    "lab7-0": "Student's t for 1 of them is 12.7",
    "lab7-1": "the runs validate on different episodes",
}
BREAKS = [pytest.param(lab_number(page), *diff, RULES.get(f"lab{lab_number(page)}-{k}"),
                       id=f"lab{lab_number(page)}-{k}")
          for page in LABS for k, diff in enumerate(diffs(page))]
BUILDS = sorted(lab_number(page) for page in ANSWERS.glob("0*.md") if diffs(page))


def test_every_lab_has_an_exercise_that_changes_code():
    with_break = {lab for lab, *_ in (p.values for p in BREAKS)}
    assert with_break | set(BUILDS) == set(range(1, 9))
    assert len(BREAKS) >= 10 and len(BUILDS) >= 3
    assert {p.id for p in BREAKS} == set(RULES), "each break needs the rule its message names"


@pytest.mark.parametrize("lab, path, old, new, rule", BREAKS)
def test_each_break_fails_its_labs_check_with_a_lesson(tmp_path, lab, path, old, new, rule):
    tree = copy_of_the_repository(tmp_path)
    apply(tree, path, old, new)
    result = check(tree, str(lab))
    out = result.stdout + result.stderr
    assert result.returncode == 1 and "FAILED" in out, out[-3000:]
    # Every failure is an assertion with its message, not a crash of the broken code.
    assert not re.search(r"^  [A-Z]\w*(Error|Exception)\b", result.stdout, re.M), out[-3000:]
    # And the message names the rule this break broke, not a catch-all of the lab's rules.
    assert rule in " ".join(result.stdout.split()), f"the message does not say: {rule}\n{out[-3000:]}"


@pytest.mark.parametrize("lab", BUILDS)
def test_each_build_check_fails_on_the_skeleton_and_passes_on_the_answer(tmp_path, lab):
    tree = copy_of_the_repository(tmp_path)
    skeleton = check(tree, str(lab), "--build")
    assert skeleton.returncode == 1, skeleton.stdout[-3000:] + skeleton.stderr[-3000:]
    for diff in diffs(ANSWERS / f"{lab:02d}.md"):
        apply(tree, *diff)
    answer = check(tree, str(lab), "--build")
    assert answer.returncode == 0, answer.stdout[-3000:] + answer.stderr[-3000:]


def test_a_labs_check_with_nothing_to_check_says_so_and_exits_0():
    # Lab 1 has no Build it exercise: --build has nothing to run, which is no failure.
    done = subprocess.run([sys.executable, "-m", "labs.check", "1", "--build"], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "lab 1's Build it checks: this lab has none" in done.stdout
