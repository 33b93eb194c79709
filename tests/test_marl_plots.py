"""``uavnav plot``: the thesis figures from a run directory, and the flight-log hand-off."""

import subprocess
import sys
from pathlib import Path

import torch

from uavnav.commands.train_cmd import make_env
from uavnav.marl.trainer import Trainer
from uavnav.training_config import train_config_from_mapping


def test_figures_from_two_runs(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    runs = []
    for algorithm in ("maddpg", "safe-maddpg"):
        config = train_config_from_mapping(
            {
                "algorithm": algorithm,
                "env": {"num_agents": 3, "episode_length": 10},
                "num_worlds": 4,
                "learner": {"batch_size": 16, "warmup_transitions": 32, "buffer_size": 500, "hidden": [8]},
                "exploration": {"episodes": 8, "exploration_episodes": 8},
                "safety": {"random_walk_episodes": 4, "updates": 5, "batch_size": 16},
                "log_interval_episodes": 4,
            },
            source="test",
        )
        run_dir = tmp_path / algorithm
        Trainer.start(config, lambda b, c=config: make_env(c, b), run_dir, "test").run()
        runs.append(str(run_dir))
    out = tmp_path / "figures"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "uavnav",
            "plot",
            *runs,
            "--out",
            str(out),
            "--test-episodes",
            "4",
            "--test-runs",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert "test run 2/2 (4 episodes)" in result.stderr  # progress while the evaluations run
    names = {p.name for p in out.iterdir()}
    for figure in (
        "fig6_1_mean_training_reward.png",
        "fig6_2_training_collisions.png",
        "fig6_3_collisions_vs_agents.png",
        "fig6_4_test_collisions_vs_agents.png",
        "fig6_5_7_best_reward_maddpg.png",
        "fig6_6_8_worst_reward_safe-maddpg.png",
    ):
        assert figure in names
        assert (out / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(result.stdout.split()) == sorted(str(out / n) for n in names)


def test_a_path_that_is_neither_is_a_one_line_error(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "uavnav", "plot", str(tmp_path / "nothing")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1


def test_a_truncated_metrics_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("algorithm: maddpg\n", encoding="utf-8")
    (run / "metrics.csv").write_text("episode,reward\n1,0.5\n2,", encoding="utf-8")
    result = subprocess.run(
        [sys.executable, "-m", "uavnav", "plot", str(run), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert "line 3 is not a complete row of numbers" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_an_out_that_cannot_be_a_directory_is_one_line(tmp_path: Path) -> None:
    occupied = tmp_path / "a-file"
    occupied.write_text("keep me", encoding="utf-8")
    result = subprocess.run(
        [sys.executable, "-m", "uavnav", "plot", str(tmp_path), "--out", str(occupied)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "cannot create the directory" in result.stderr
    assert occupied.read_text(encoding="utf-8") == "keep me"
