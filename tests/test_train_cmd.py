"""``uavnav train``: a smoke run through the CLI, config errors, shipped names, and exact resume."""

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from uavnav.commands.train_cmd import make_env
from uavnav.envs.base import MultiAgentEnv
from uavnav.marl.run_dir import metric_columns, read_metrics
from uavnav.marl.trainer import Trainer
from uavnav.policy import load_model
from uavnav.training_config import Algorithm, load_train_config, shipped_config_names

TINY = """\
algorithm: {algorithm}
world: particle
env: {{num_agents: 3, episode_length: 20}}
seed: 3
num_worlds: 4
learner: {{batch_size: 32, warmup_transitions: 64, steps_per_update: 2, buffer_size: 2000, hidden: [16, 16]}}
exploration: {{episodes: 24, exploration_episodes: 16}}
safety: {{random_walk_episodes: 8, updates: 20, batch_size: 32, inputs: all_observations, learn_drift: true}}
log_interval_episodes: 4
checkpoint_interval_episodes: 8
"""


def uavnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavnav", *args], capture_output=True, text=True, timeout=300
    )


def write_config(tmp_path: Path, algorithm: str, name: str = "tiny") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(TINY.format(algorithm=algorithm), encoding="utf-8")
    return path


def test_smoke_run_through_the_cli(tmp_path: Path) -> None:
    config = write_config(tmp_path, "safe-maddpg")
    result = uavnav("train", "--config", str(config), "--out", str(tmp_path / "runs"), "--no-progress")
    assert result.returncode == 0, result.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert run_dir.name.startswith("tiny-")
    assert {p.name for p in run_dir.iterdir()} == {"config.yaml", "metrics.csv", "model.pt", "resume.pt"}
    rows = read_metrics(run_dir)
    assert [r["episodes"] for r in rows] == [4, 8, 12, 16, 20, 24]
    assert list(rows[0]) == metric_columns(3)
    assert rows[-1]["updates"] > 0 and np.isfinite(rows[-1]["critic_loss"])
    model = load_model(str(run_dir / "model.pt"))
    assert model.algorithm == "safe-maddpg" and model.safety is not None
    assert model.policy.act(np.zeros((3, 10), dtype=np.float32)).shape == (3, 2)


def test_bad_config_is_one_stderr_line_naming_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("algorithm: maddpg\nlearner: {actor_lr: -1}\n", encoding="utf-8")
    result = uavnav("train", "--config", str(bad), "--out", str(tmp_path / "runs"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(bad) in lines[0] and "learner.actor_lr" in lines[0]
    assert not (tmp_path / "runs").exists()


def test_unknown_config_name_and_bad_resume_are_one_line_errors(tmp_path: Path) -> None:
    result = uavnav("train", "--config", "no-such-config")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "no-such-config" in result.stderr
    result = uavnav("train", "--resume", str(tmp_path))
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1


def test_every_shipped_config_loads_by_name() -> None:
    names = shipped_config_names()
    assert "particle-n3-safe-maddpg" in names
    for name in names:
        config, path = load_train_config(name)
        assert path.name == f"{name}.yaml"
        assert config.algorithm.value in name


@pytest.mark.parametrize("algorithm", ["per-maddpg", "safe-maddpg"])
def test_resume_after_a_stop_matches_an_uninterrupted_run(tmp_path: Path, algorithm: str) -> None:
    torch.set_num_threads(1)
    config, _ = load_train_config(str(write_config(tmp_path, algorithm)))
    assert config.algorithm is Algorithm(algorithm)

    def factory(b: int) -> MultiAgentEnv:
        return make_env(config, b)

    whole = Trainer.start(config, factory, tmp_path / "whole", "tiny")
    whole.run()
    part = Trainer.start(config, factory, tmp_path / "part", "tiny")
    part.run(stop_after_episodes=8)  # stops at a checkpoint, as a kill after it would
    assert read_metrics(tmp_path / "part")[-1]["episodes"] == 8
    resumed = Trainer.resume(config, factory, tmp_path / "part")
    resumed.run()
    rows_whole, rows_resumed = read_metrics(tmp_path / "whole"), read_metrics(tmp_path / "part")
    for a, b in zip(rows_whole, rows_resumed, strict=True):
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == {
            k: v for k, v in b.items() if k != "wall_time_s"
        }
    for a, b in zip(whole.maddpg.actor.parameters(), resumed.maddpg.actor.parameters(), strict=True):
        torch.testing.assert_close(a, b)


def test_sigterm_stops_training_with_one_line_saying_how_to_resume(tmp_path: Path) -> None:
    import os
    import signal
    import time

    config = tmp_path / "long.yaml"
    config.write_text(
        TINY.format(algorithm="maddpg").replace("episodes: 24, exploration_episodes: 16", "episodes: 100000"),
        encoding="utf-8",
    )
    command = ["train", "--config", str(config), "--out", str(tmp_path / "runs"), "--no-progress"]
    process = subprocess.Popen(
        [sys.executable, "-m", "uavnav", *command],
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None
    assert process.stdout.readline().startswith("run directory: ")
    (run_dir,) = (tmp_path / "runs").iterdir()
    deadline = time.monotonic() + 120
    while not (run_dir / "resume.pt").exists() and time.monotonic() < deadline:
        time.sleep(0.2)  # the first checkpoint
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert stderr.strip().splitlines() == [
        f"uavnav train: error: interrupted; the last checkpoint is kept, episodes since it are redone; "
        f"continue with: uavnav train --resume {run_dir}"
    ]
    assert (run_dir / "resume.pt").exists() and (run_dir / "model.pt").exists()


def test_an_out_that_cannot_be_a_directory_is_one_line(tmp_path: Path) -> None:
    occupied = tmp_path / "a-file"
    occupied.write_text("keep me", encoding="utf-8")
    result = uavnav("train", "--config", str(write_config(tmp_path, "maddpg")), "--out", str(occupied))
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "cannot create the directory" in result.stderr
    assert occupied.read_text(encoding="utf-8") == "keep me"


def test_a_finished_run_extended_by_resume_matches_a_longer_run(tmp_path: Path) -> None:
    """How fleet-n5-safe-maddpg was made: a run to 8 episodes, its config raised to 24, resumed,
    equals one run of 24 (for Safe-MADDPG; PER's beta anneals over the total, so not for PER)."""
    torch.set_num_threads(1)
    config, _ = load_train_config(str(write_config(tmp_path, "safe-maddpg")))
    short = dataclasses.replace(config, exploration=dataclasses.replace(config.exploration, episodes=8))

    def factory(b: int) -> MultiAgentEnv:
        return make_env(config, b)

    whole = Trainer.start(config, factory, tmp_path / "whole", "tiny")
    whole.run()
    Trainer.start(short, factory, tmp_path / "extended", "tiny").run()
    extended = Trainer.resume(config, factory, tmp_path / "extended")
    extended.run()
    rows_whole, rows_extended = read_metrics(tmp_path / "whole"), read_metrics(tmp_path / "extended")
    assert [r["episodes"] for r in rows_extended] == [4, 8, 12, 16, 20, 24]
    for a, b in zip(rows_whole, rows_extended, strict=True):
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == {
            k: v for k, v in b.items() if k != "wall_time_s"
        }
    for a, b in zip(whole.maddpg.actor.parameters(), extended.maddpg.actor.parameters(), strict=True):
        torch.testing.assert_close(a, b)
