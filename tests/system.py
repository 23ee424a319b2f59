"""Which system the tests run on, as far as POSIX goes: Linux and macOS are POSIX; Windows
is not (no fork server, no SIGKILL or SIGXFSZ, no setrlimit, no fcntl, and os.kill ends a
process whatever the signal). LAELAPS_TESTS_AS_SYSTEM=windows makes a POSIX machine take
Windows' paths: the tests marked posix skip (tests/conftest.py), and the commands run in
new interpreters instead of forks (tests/forked.py)."""
import os

AS_SYSTEM = "LAELAPS_TESTS_AS_SYSTEM"
POSIX = os.name == "posix" and os.environ.get(AS_SYSTEM, "").lower() != "windows"
