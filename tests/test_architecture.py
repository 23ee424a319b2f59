"""The rooms and which may import which (docs/architecture.md), read from every import of
every module, nested ones included: layers run one way, and a command never imports
another command. And the linter, as pyproject.toml configures it."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {"train", "evaluate", "figures"}
# Each room, and the rooms it must never import (of the project's own).
NEVER = {
    "commands": COMMANDS | {"benchmarks", "labs", "tests"},
    "benchmarks": COMMANDS | {"labs", "tests"},
    "labs": COMMANDS | {"benchmarks", "tests"},
    "services": COMMANDS | {"benchmarks", "labs", "tests"},
    "envs": COMMANDS | {"services", "benchmarks", "labs", "tests", "algos"},
    "algos": COMMANDS | {"services", "benchmarks", "labs", "tests", "envs", "robot", "planner"},
    "robot": COMMANDS | {"services", "benchmarks", "labs", "tests", "envs", "algos"},
    "planner": COMMANDS | {"services", "benchmarks", "labs", "tests", "envs", "algos", "robot"},
}


def room(path):
    rel = path.relative_to(ROOT)
    return "commands" if len(rel.parts) == 1 else rel.parts[0]


def imported(path):
    """The project's top-level names that `path` imports, anywhere in it."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


MODULES = sorted(p for p in ROOT.rglob("*.py")
                 if room(p) in NEVER and not any(part.startswith(".") for part in p.parts))


def test_the_root_holds_the_three_commands_and_nothing_else():
    assert {p.stem for p in ROOT.glob("*.py")} == COMMANDS


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_each_module_imports_only_what_its_room_may(path):
    found = imported(path) & (NEVER[room(path)] - {path.stem})
    assert not found, (f"{path.relative_to(ROOT)} ({room(path)}) imports {sorted(found)}, which "
                       "its room may not (docs/architecture.md)")


def test_the_rule_catches_a_command_importing_a_command(tmp_path):
    # The check itself can fail: figures.py importing evaluate.py, as it once did.
    source = tmp_path / "figures.py"
    source.write_text("import numpy\nfrom evaluate import load_policy\n")
    assert imported(source) & COMMANDS == {"evaluate"}


def test_the_code_passes_the_linter():
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", str(ROOT)],
                            cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-1000:]
