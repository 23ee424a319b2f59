"""How the numbers are computed: the same on every x86-64 CPU with AVX2 (portable, the
default), or with each CPU's fastest kernels (native).

torch, MKL and numpy each choose their kernels by the CPU's instruction set when they load,
and kernels of other widths sum in other orders: one seed then gives one run on an AVX-512
Intel and another on an AVX2 AMD, from the first update on. Portable mode fixes every such
choice (docs/performance.md, "Numerics: the same numbers on every CPU"):

    ATEN_CPU_CAPABILITY=avx2   torch's own kernels (elementwise maths, reductions, Adam):
                               the AVX2 build on every CPU, never the AVX-512 one.
    MKL_CBWR=COMPATIBLE        MKL's matrix products: its one code path that gives the same
                               bits on Intel and AMD (its AVX2 branch holds on Intel CPUs
                               only; elsewhere MKL falls back to its own choice).
    NPY_DISABLE_CPU_FEATURES   numpy's AVX-512 loops (SVML's float64 sin, cos and arctan2,
                               which the gait calls on arrays): off, so that AVX-512 CPUs
                               take the AVX2 loops, which agree with glibc's.
    one thread                 MKL's reproducible mode and torch's parallel reductions hold
                               only at a fixed thread count; one is what the parallel runs use.

What no setting can fix: glibc's maths library, which the physics and numpy call, runs its
FMA versions on CPUs with AVX2 and FMA and other versions elsewhere. So "every CPU" means
every x86-64 CPU with AVX2 and FMA (Intel since 2013, AMD since 2015); ARM CPUs and GPUs
compute with other libraries altogether.

The settings are environment variables that the libraries read once, when they load. So
every entry point (train.py, evaluate.py, benchmarks/, tests/conftest.py) imports this
module and calls configure() before anything imports numpy or torch, and the processes
they start (workers, Ray tasks, the tests' commands) inherit the mode.
"""
import os
import platform
import sys

VARIABLE = "LAELAPS_NUMERICS"        # portable (the default) or native
MODES = ("portable", "native")


def numpy_avx512():
    """numpy's names for its AVX-512 loops, read from its version without importing it: from
    numpy 2.3 on they are grouped as X86_V4; numpy 2.2, Python 3.10's last, names each."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        major, minor = (int(part) for part in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        major, minor = 2, 3
    if (major, minor) >= (2, 3):
        return "X86_V4 AVX512_ICL AVX512_SPR"
    return "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"


KERNELS = {"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": "COMPATIBLE",
           "NPY_DISABLE_CPU_FEATURES": numpy_avx512()}
THREADS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MKL_DYNAMIC": "FALSE"}
PORTABLE = {**KERNELS, **THREADS}
TOO_LATE = ("--native takes effect only as the command starts, before torch loads; this "
            "process already computes in portable mode")


def configure(native=False):
    """Set the mode (native if asked, else $LAELAPS_NUMERICS, else portable) for this process
    and the ones it starts; returns it. SystemExit(2) on an unknown mode. Where numpy or
    torch loaded before the portable settings were in place (train.py imported in a
    notebook, say), the process computes natively: the mode says so, with a warning."""
    inherited = os.environ.get(VARIABLE, "portable")
    mode = "native" if native else inherited
    if mode not in MODES:
        print(f"error: {VARIABLE}={mode!r}: expected portable or native", file=sys.stderr)
        raise SystemExit(2)
    os.environ[VARIABLE] = mode
    if mode == "native":
        # --native in a process started by a portable one: the kernel settings are that
        # parent's, not the user's, and go. Under LAELAPS_NUMERICS=native every variable
        # is the user's own (MKL_CBWR=COMPATIBLE, say, to compare).
        if native and inherited == "portable":
            for name, value in KERNELS.items():
                if os.environ.get(name) == value:
                    del os.environ[name]
        return mode
    if any(os.environ.get(name) != value for name, value in PORTABLE.items()):
        loaded = [name for name in ("numpy", "torch") if name in sys.modules]
        if loaded:
            print(f"warning: {' and '.join(loaded)} loaded before numerics.configure(), so "
                  "this process computes natively; import services.numerics first for "
                  "portable numbers (services/numerics.py)", file=sys.stderr)
            os.environ[VARIABLE] = "native"
            return "native"
        os.environ.update(PORTABLE)
    return mode


def configure_command(module_name):
    """configure() for a command's module, as its first line: native if run as a script
    (module_name "__main__") with --native among its arguments. Imported by a test or
    another process, a command takes the inherited mode."""
    return configure(native=module_name == "__main__" and "--native" in sys.argv[1:])


def mode():
    """The mode this process computes in (after configure())."""
    return os.environ.get(VARIABLE, "portable")


def child_env():
    """The variables a process started elsewhere (a Ray task) needs to compute like this one."""
    return {VARIABLE: mode(), **(PORTABLE if mode() == "portable" else {})}


def environ(new_mode):
    """The environment of a process started here that is to compute in `new_mode`."""
    env = {**os.environ, VARIABLE: new_mode}
    if new_mode == "portable":
        return {**env, **PORTABLE}
    return {name: value for name, value in env.items() if KERNELS.get(name) != value}


def cpu_model():
    """The CPU's model name, as the operating system gives it."""
    try:
        with open("/proc/cpuinfo") as info:          # Linux
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cpu_flags():
    """The CPU's feature flags as Linux lists them, or None where the system does not say."""
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return None


def why_bits_differ(system=None, machine=None, flags=None, libc=None):
    """Why portable numerics are not expected to give the recorded bits here (the kept runs', the labs'
    tables, tests/test_numerics.py's), or None where they can: Linux on an x86-64 CPU with
    AVX2 and FMA, with glibc, whose maths library the physics calls. Elsewhere runs still
    repeat their own numbers, seed for seed, on the same machine. The arguments default
    to this machine's."""
    system = system or sys.platform
    machine = machine or platform.machine()
    flags = cpu_flags() if flags is None else flags
    libc = libc if libc is not None else platform.libc_ver()[0]
    if machine.lower() not in ("x86_64", "amd64"):
        return f"the CPU is {machine}, not x86-64"
    if not system.startswith("linux"):
        return f"the system is {system}, whose maths library is not glibc's"
    if libc != "glibc":
        return f"the C library is {libc or 'not glibc'}, whose maths functions differ from glibc's"
    missing = [flag for flag in ("avx2", "fma") if flag not in (flags or ())]
    if missing:
        return f"the CPU lacks {' and '.join(f.upper() for f in missing)}"
    return None


def record():
    """What computed a run's numbers, for its config.json: the mode, the CPU, the kernels
    torch dispatches to (its CPU capability), its threads, and whether the numbers are the
    kept runs' bit for bit ("recorded_bits": "hold", or why they are not expected to be)."""
    import torch
    why = why_bits_differ()
    return {"mode": mode(), "cpu": cpu_model(),
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "torch_threads": torch.get_num_threads(),
            "recorded_bits": "hold" if mode() == "portable" and why is None
            else f"not expected: {why or 'native numerics'}"}


def bits_note():
    """The one line a portable command prints where the recorded bits cannot hold, or None."""
    why = why_bits_differ()
    if mode() != "portable" or why is None:
        return None
    return (f"note: {why}, so the numbers here are not expected to be the kept runs' and the "
            "labs' bit for bit (those hold on Linux x86-64 CPUs with AVX2 and FMA); a run "
            "still repeats its own numbers here, seed for seed")
