"""Check your work in lab N:  python -m labs.check N  [--build]

Without --build: the checks of lab N's "Break it" exercises, the tests in tests/ marked
`labN`. They pass on the repository's code; each fails on the break its lab describes,
with a message that says what went wrong (tests/test_lab_exercises.py applies every break
and shows it). With --build: the checks of lab N's "Build it" exercise (tests marked
`labN` and `build`), which fail until the student's own code does what the lab asks.
"""
import argparse
import sys
import textwrap
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1] / "tests"
LABS = range(1, 9)


def parser():
    p = argparse.ArgumentParser(prog="python -m labs.check", description=__doc__.splitlines()[0])
    p.add_argument("lab", type=int, choices=LABS, help="the lab's number")
    p.add_argument("--build", action="store_true", help="check the lab's Build it exercise")
    return p


class Lessons:
    """A pytest plugin that keeps each failed check's message, to print it whole."""

    def __init__(self):
        self.failed = []

    def pytest_runtest_logreport(self, report):
        if report.failed:
            crash = getattr(report.longrepr, "reprcrash", None)
            message = crash.message if crash else str(report.longrepr)
            self.failed.append((report.nodeid, message.removeprefix("AssertionError: ")))

    def print(self):
        for nodeid, message in self.failed:
            print(f"\nFAILED {nodeid}")
            print(textwrap.fill(message, 88, initial_indent="  ", subsequent_indent="  "))


def main(argv=None):
    args = parser().parse_args(argv)
    marks = f"lab{args.lab} and {'' if args.build else 'not '}build"
    # addopts cleared: the default run's `-m 'not slow and not build'` would hide them.
    options = ["-o", "addopts=", "-p", "no:cacheprovider", "-p", "no:hypothesispytest",
               "-p", "no:benchmark", "-q", "-rN", "--tb=no",
               "--assert=plain", "-m", marks]
    # Only the files that name the lab's marker are collected, not the whole suite.
    files = [str(f) for f in sorted(TESTS.glob("test_*.py"))
             if f"mark.lab{args.lab}" in f.read_text()]
    lessons = Lessons()
    code = pytest.main([*files, *options], plugins=[lessons]) if files else \
        pytest.ExitCode.NO_TESTS_COLLECTED
    lessons.print()
    what = f"lab {args.lab}'s {'Build it' if args.build else 'Break it'} checks"
    if code == pytest.ExitCode.NO_TESTS_COLLECTED:
        # Nothing to check is not a failure: exit 0, and say so plainly.
        print(f"{what}: this lab has none, so there is nothing to check (the lab page "
              "says which exercises it has).")
        return 0
    if code == pytest.ExitCode.TESTS_FAILED:
        print(f"\n{what}: some fail. Each message above says what went wrong.")
    elif code == pytest.ExitCode.OK:
        print(f"\n{what}: all pass.")
    return int(code)


if __name__ == "__main__":
    sys.exit(main())
