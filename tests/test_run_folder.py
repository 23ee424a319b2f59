"""A run folder is untrusted input: nothing read from it ever runs code.

gym.make("module:Env-v0") imports `module` first. A shared run folder whose config.json
names such an id, with the module beside it, must be refused by every command that reads
it, and the module must never be imported (its marker file never appears).
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.mark.parametrize("command", [
    ["evaluate.py", "{run}"],
    ["evaluate.py", "{run}", "--fig5b", "{tmp}/fig.png"],
    ["evaluate.py", "{run}", "--summary"],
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
