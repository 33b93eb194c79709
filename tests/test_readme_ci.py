"""README.md and .ci/run agree: CI installs and tests exactly as a new user is told to."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## On a fresh machine", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.+?)\n```", section, flags=re.S)


def test_readme_has_the_two_fresh_machine_commands() -> None:
    setup, tests = readme_commands()
    assert "pip install" in setup
    assert "pytest" in tests


def test_ci_runs_the_readme_install_and_test_command() -> None:
    setup, tests = readme_commands()
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    install = re.search(r"pip install (.+?) &&", setup)
    assert install is not None
    assert install.group(1) in ci
    assert tests.strip() in ci
