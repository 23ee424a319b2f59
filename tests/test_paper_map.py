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
