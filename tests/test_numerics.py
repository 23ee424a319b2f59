"""services/numerics.py: portable numerics give the same bits on every x86-64 CPU with AVX2.

The settings act only as numpy and torch load, so what they do is checked in real
interpreters; the suite itself computes in portable mode (tests/conftest.py).
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from services import numerics

ROOT = Path(__file__).resolve().parents[1]
PROBE = ("import json, sys; from services import numerics; "
         "numerics.configure(native='--native' in sys.argv); "
         "import numpy, torch; from numpy._core._multiarray_umath import __cpu_features__ as f; "
         "print(json.dumps({**numerics.record(), 'numpy_avx512': f.get('X86_V4', f['AVX512_SKX']), "
         "'mkl_cbwr': __import__('os').environ.get('MKL_CBWR')}))")


def probe(*args, **env):
    """numerics.record() and numpy's AVX-512 flag in a new interpreter under env."""
    done = subprocess.run([sys.executable, "-c", PROBE, *args], cwd=ROOT, text=True,
                          capture_output=True, env={**os.environ, **env}, check=True)
    return json.loads(done.stdout)


def test_portable_mode_takes_torchs_avx2_kernels_numpys_without_avx512_and_one_thread():
    seen = probe(LAELAPS_NUMERICS="portable")
    assert seen["mode"] == "portable" and seen["torch_threads"] == 1
    # AVX2 on any CPU that has it, AVX-512 ones included; a CPU without AVX2 gets DEFAULT.
    assert seen["torch_cpu_capability"] in ("AVX2", "DEFAULT")
    assert seen["numpy_avx512"] is False and seen["mkl_cbwr"] == "COMPATIBLE"


def test_native_in_a_process_started_by_a_portable_one_drops_the_parents_settings():
    # A child of a portable process inherits its settings: --native removes them.
    seen = probe("--native", **numerics.PORTABLE, LAELAPS_NUMERICS="portable")
    assert seen["mode"] == "native" and seen["mkl_cbwr"] is None


def test_under_laelaps_numerics_native_the_users_own_settings_stay():
    seen = probe(LAELAPS_NUMERICS="native", MKL_CBWR="AVX2")
    assert seen["mode"] == "native" and seen["mkl_cbwr"] == "AVX2"


def test_an_unknown_mode_is_one_line_and_exit_2():
    done = subprocess.run([sys.executable, "train.py", "--algo", "sac"], cwd=ROOT, text=True,
                          capture_output=True, env={**os.environ, "LAELAPS_NUMERICS": "fast"})
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == ("error: LAELAPS_NUMERICS='fast': expected "
                                                    "portable or native")


def test_configure_after_torch_has_loaded_says_the_process_computes_natively(monkeypatch,
                                                                             capsys):
    monkeypatch.setenv(numerics.VARIABLE, "portable")
    for name in numerics.PORTABLE:
        monkeypatch.delenv(name, raising=False)      # as in a process that never configured
    assert numerics.configure() == "native" and numerics.mode() == "native"
    assert "computes natively; import services.numerics first" in capsys.readouterr().err


# A short SAC run on the toy task and three steps of the training ramp (the planner's
# arrays, IK, physics), in a new interpreter in portable mode.
RUN = """
import json
from services import numerics
numerics.configure()
import gymnasium as gym, numpy as np, torch
import envs
from algos.sac import SACConfig, train
from tests.toy_env import PointToOrigin
row = train(PointToOrigin, SACConfig(total_steps=300, eval_every=300, update_after=100,
                                     hidden=(64, 64), eval_episodes=2))[-1]
env = gym.make("Laelaps-Ramp10-v0")
o, _ = env.reset(seed=0)
for a in (-0.5, 0.0, 0.5):
    o, _, _, _, _ = env.step(np.full(8, a, np.float32))
print(json.dumps({"sac": {k: row[k] for k in ("eval_return", "loss_q", "entropy", "q_mean")},
                  "obs": o.tolist()}))
"""
# Recorded in portable mode on an AMD EPYC (AVX2, no AVX-512). Every x86-64 CPU with AVX2
# and FMA must give these bits, an AVX-512 Intel included: that is the promise of portable
# numerics (docs/performance.md). This machine in native mode gives other last digits
# (eval_return -92.33136072651001): the test fails wherever the settings do not act.
RECORDED = {"sac": {"eval_return": -92.33135885267714, "loss_q": 3.117718449575984,
                    "entropy": 1.0340048272663087, "q_mean": -3.702011534063822},
            "obs": [-0.06099673733115196, -0.2197723090648651, 0.20303183794021606,
                    0.2190830558538437, 0.9291545748710632, 0.4850013852119446]}
# What a user's shell may hold: other kernels, other threads. Portable mode overrides it.
OTHER_SETTINGS = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "AUTO",
                  "NPY_DISABLE_CPU_FEATURES": "X86_V3", "OMP_NUM_THREADS": "2"}


@pytest.mark.recorded_bits
@pytest.mark.parametrize("shell", [{}, OTHER_SETTINGS], ids=["plain", "other-settings"])
def test_a_portable_run_gives_the_recorded_bits(shell):
    done = subprocess.run([sys.executable, "-c", RUN], cwd=ROOT, text=True, capture_output=True,
                          env={**os.environ, **shell, "LAELAPS_NUMERICS": "portable"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout.splitlines()[-1]) == RECORDED


def test_the_recorded_bits_are_expected_on_linux_x86_64_with_avx2_and_fma_alone():
    here = dict(system="linux", machine="x86_64", flags={"avx2", "fma", "sse2"}, libc="glibc")
    assert numerics.why_bits_differ(**here) is None
    assert numerics.why_bits_differ(**{**here, "machine": "arm64", "system": "darwin"}) == \
        "the CPU is arm64, not x86-64"
    assert numerics.why_bits_differ(**{**here, "flags": {"avx", "sse2"}}) == "the CPU lacks AVX2 and FMA"
    assert "not glibc's" in numerics.why_bits_differ(**{**here, "system": "win32", "machine": "AMD64"})
    assert "musl" in numerics.why_bits_differ(**{**here, "libc": "musl"})


def test_where_the_recorded_bits_cannot_hold_their_tests_skip_and_say_why():
    # The check made to believe it runs on an ARM CPU (tests/conftest.py): the tests that
    # compare with recorded bits skip with the reason; the others here still run and pass.
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs",
                           "tests/test_numerics.py::test_a_portable_run_gives_the_recorded_bits",
                           "tests/test_numerics.py::test_portable_mode_takes_torchs_avx2_kernels_"
                           "numpys_without_avx512_and_one_thread"],
                          cwd=ROOT, text=True, capture_output=True,
                          env={**os.environ, "LAELAPS_TESTS_AS_MACHINE": "aarch64"})
    assert done.returncode == 0, done.stdout[-2000:]
    assert "1 passed, 2 skipped" in done.stdout
    assert "recorded bits not expected here: the CPU is aarch64, not x86-64" in done.stdout
