"""The ``uavnav`` command as a user runs it: a real subprocess, its exit code and its output."""

import subprocess
import sys

import pytest

from uavnav.commands import COMMANDS


def uavnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavnav", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_every_subcommand() -> None:
    result = uavnav("--help")
    assert result.returncode == 0
    for name in ("train", "eval", "plot", "models", "sitl", "gcs"):
        assert name in result.stdout


def test_version() -> None:
    result = uavnav("--version")
    assert result.returncode == 0
    assert result.stdout.startswith("uavnav ")


def test_no_subcommand_prints_help_and_exits_2() -> None:
    result = uavnav()
    assert result.returncode == 2
    assert "COMMAND" in result.stdout


@pytest.mark.parametrize("name", [command.NAME for command in COMMANDS])
def test_every_subcommand_has_help(name: str) -> None:
    result = uavnav(name, "--help")
    assert result.returncode == 0, result.stderr
    assert "usage: uavnav " + name in result.stdout


def test_unknown_subcommand_is_a_usage_error() -> None:
    result = uavnav("fly-to-the-moon")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
