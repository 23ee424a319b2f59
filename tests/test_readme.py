"""The README's Quickstart is what CI runs: the two must not drift apart."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quickstart_commands():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.+?)\n```", section)


def test_ci_runs_the_readme_test_command_exactly():
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    test_command = [c for c in quickstart_commands() if "pytest" in c]
    assert len(test_command) == 1
    assert test_command[0] in ci_lines


def test_every_quickstart_command_starts_with_the_one_install_step():
    # The test command also installs the optional requirements-ray.txt, so that the
    # tests of train.py --ray run.
    train, test = quickstart_commands()
    assert train.startswith("pip install -r requirements.txt && ")
    assert test.startswith("pip install -r requirements.txt -r requirements-ray.txt && ")


SCRIPTS = ("train", "evaluate", "figures")
# Lab 8's Build it adds this scenario; its commands run once the student has.
BUILT_IN_A_LAB = "--scenario ramp12"


def documented_commands():
    """(file, command) of every `python train.py|evaluate.py|figures.py ...` in the README
    and docs/, from code blocks and inline code."""
    found = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        text = page.read_text()
        spans = re.findall(r"`([^`\n]+)`", text) + re.findall(r"^ *(python .+)$", text, re.M)
        for span in spans:
            for match in re.finditer(r"python (train|evaluate|figures)\.py((?: (?!then\b|and\b)[^ ;|]+)*)",
                                     span):
                found.append((page.relative_to(ROOT), match.group(1), match.group(2).split()))
    return found


def test_every_documented_command_is_one_its_script_takes():
    # The commands of the README, the results and the labs are what readers type: each
    # must parse with its script's options (train.py, evaluate.py or figures.py).
    import evaluate
    import figures
    import train
    parsers = {name: module.parser() for name, module in
               zip(SCRIPTS, (train, evaluate, figures))}
    commands = documented_commands()
    assert len(commands) > 80
    wrong = []
    for page, script, words in commands:
        if BUILT_IN_A_LAB in " ".join(words):
            continue
        try:
            parsers[script].parse_args([w for w in words if w != "..."])   # "...": elided
        except SystemExit as exit:                   # argparse refuses: status 2; --help: 0
            if exit.code:
                wrong.append(f"{page}: python {script}.py {' '.join(words)}")
    assert not wrong, "commands the scripts refuse:\n" + "\n".join(wrong)


def test_the_python_check_runs_the_readmes_install_and_test_commands():
    # benchmarks/check_pythons.py runs, in a fresh venv per Python, what CI runs here.
    from benchmarks import check_pythons
    install, test = check_pythons.quickstart()
    assert f"{install} && {test}" in (ROOT / ".ci" / "run").read_text().splitlines()
    assert install.startswith("pip install ") and "pytest" in test
