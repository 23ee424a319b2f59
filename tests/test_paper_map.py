"""docs/paper-map.md cannot go stale: every file and every function it names exists."""
import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAP = (ROOT / "docs" / "paper-map.md").read_text()
# In a table cell, `path/file.py`: `name`, `Class.attr` ... up to the next file or the cell's end.
CELL = re.compile(r"`([\w/]+\.py)`: ((?:`[\w.]+`(?:,\s*|\s*\(|\s*and\s*)?)+)")


def references():
    for match in CELL.finditer(MAP):
        path = match.group(1)
        for name in re.findall(r"`([\w.]+)`", match.group(2)):
            yield path, name


def defined_names(path):
    """Top-level functions, classes, constants, and Class.member of a Python file."""
    tree = ast.parse((ROOT / path).read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        if isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    names.add(f"{node.name}.{item.name}")
                if isinstance(item, ast.AnnAssign):
                    names.add(f"{node.name}.{item.target.id}")
        if isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names


REFS = sorted(set(references()))


def test_the_map_names_many_places():
    assert len(REFS) > 60


@pytest.mark.parametrize("path, name", REFS)
def test_every_named_file_and_function_exists(path, name):
    assert (ROOT / path).is_file(), f"{path} does not exist"
    assert name in defined_names(path), f"{path} has no {name}"


# Each of the paper's equations (1)-(7) has a function, with the equation quoted in the
# comment right above it. Eq. (6), SAC's maximum-entropy objective, is the sum of SAC's
# three losses: the module docstring quotes it, and each loss quotes its equation of [18].
QUOTED = [(1, "planner/trajectory.py", "stance_position", "Eq. (1)"),
          (2, "planner/trajectory.py", "swing_position", "Eq. (2)"),
          (3, "planner/trajectory.py", "swing_angle", "Eq. (3)"),
          (4, "envs/laelaps_env.py", "reward_terms", "Eq. (4)"),
          (5, "algos/ddpg.py", "loss_pi", "Eq. (5)"),
          (6, "algos/sac.py", "loss_v", "[18] eq. 5"),
          (6, "algos/sac.py", "loss_q", "[18] eq. 7-8"),
          (6, "algos/sac.py", "loss_pi", "[18] eq. 10"),
          (7, "algos/ppo.py", "loss_pi", "Eq. (7)")]


def comment_above(path, name):
    """The block of # lines right above `def name(` in path."""
    lines = (ROOT / path).read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(f"def {name}("))
    block = []
    while i > 0 and lines[i - 1].startswith("#"):
        i -= 1
        block.insert(0, lines[i])
    return "\n".join(block)


@pytest.mark.parametrize("eq, path, name, quote", QUOTED,
                         ids=[f"eq{eq}-{name}" for eq, _, name, _ in QUOTED])
def test_every_equation_is_quoted_right_above_its_function(eq, path, name, quote):
    assert quote in comment_above(path, name)
    assert f"eq. ({eq})" in MAP                       # and the map names it


def test_eq_6_is_quoted_where_its_three_losses_live():
    assert "Eq. (6), the maximum-entropy objective" in ast.get_docstring(
        ast.parse((ROOT / "algos" / "sac.py").read_text()))
