"""``uavnav eval``: the --json schema, determinism, and one-line refusals."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from uavnav.commands.train_cmd import make_env
from uavnav.evaluation import evaluate
from uavnav.marl.trainer import Trainer
from uavnav.policy import load_model
from uavnav.training_config import train_config_from_mapping

KEYS = {
    "success_rate": float,
    "collisions_per_1000_episodes": float,
    "mean_episode_reward": float,
    "min_separation": float,
    "interventions_per_episode": float,
    "infeasible_per_episode": float,
    "episodes": int,
    "seed": int,
}


def uavnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavnav", *args], capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.set_num_threads(1)
    config = train_config_from_mapping(
        {
            "algorithm": "safe-maddpg",
            "env": {"num_agents": 3, "episode_length": 15},
            "num_worlds": 4,
            "learner": {"batch_size": 32, "warmup_transitions": 64, "buffer_size": 1000, "hidden": [16, 16]},
            "exploration": {"episodes": 8, "exploration_episodes": 8},
            "safety": {"random_walk_episodes": 4, "updates": 10, "batch_size": 32},
            "log_interval_episodes": 4,
        },
        source="test",
    )
    run_dir = tmp_path_factory.mktemp("run")
    Trainer.start(config, lambda b: make_env(config, b), run_dir, "test").run()
    return run_dir / "model.pt"


def test_json_schema(checkpoint: Path) -> None:
    result = uavnav("eval", "--checkpoint", str(checkpoint), "--episodes", "30", "--seed", "11", "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    for key, kind in KEYS.items():
        assert isinstance(report[key], kind), key
    assert report["episodes"] == 30 and report["seed"] == 11
    assert 0.0 <= report["success_rate"] <= 1.0
    assert report["mean_time_to_target_s"] is None or report["mean_time_to_target_s"] > 0
    assert report["algorithm"] == "safe-maddpg"
    rates = report["agent_reach_rates"]
    assert len(rates) == 3 and all(0.0 <= r <= 1.0 for r in rates)
    assert min(rates) >= report["success_rate"]  # an episode succeeds only when every agent reached


def test_a_resume_state_is_refused_in_one_line_naming_the_model(checkpoint: Path) -> None:
    resume = checkpoint.parent / "resume.pt"
    result = uavnav("eval", "--checkpoint", str(resume), "--episodes", "1")
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "resume state" in result.stderr and str(checkpoint) in result.stderr


def test_table_output(checkpoint: Path) -> None:
    result = uavnav("eval", "--checkpoint", str(checkpoint), "--episodes", "5")
    assert result.returncode == 0, result.stderr
    assert "success rate" in result.stdout and "collisions per 1000" in result.stdout
    assert "reached, per agent" in result.stdout


def test_same_seed_same_report_and_episode_count_is_exact(checkpoint: Path) -> None:
    model = load_model(str(checkpoint))
    config = train_config_from_mapping(model.config, source="test")
    first = evaluate(model, make_env(config, 4), episodes=10, seed=3, keep_traces=True)
    second = evaluate(model, make_env(config, 4), episodes=10, seed=3)
    assert first.to_json() == second.to_json()
    assert first.episodes == 10
    assert first.best is not None and first.best.positions.shape == (15, 3, 2)
    assert first.best.rewards.mean() >= first.worst.rewards.mean()


def one_line_error(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    return lines[0]


def test_missing_checkpoint(tmp_path: Path) -> None:
    line = one_line_error(uavnav("eval", "--checkpoint", str(tmp_path / "absent.pt"), "--episodes", "1"))
    assert "absent.pt" in line


def test_unknown_model_name() -> None:
    assert "no-such-model" in one_line_error(uavnav("eval", "--model", "no-such-model", "--episodes", "1"))


def test_checkpoint_for_another_number_of_agents(checkpoint: Path, tmp_path: Path) -> None:
    other = tmp_path / "n5.yaml"
    other.write_text("algorithm: maddpg\nenv: {num_agents: 5}\n", encoding="utf-8")
    line = one_line_error(
        uavnav("eval", "--checkpoint", str(checkpoint), "--config", str(other), "--episodes", "1")
    )
    assert "trained for 3 agents, the world has 5" in line


def test_negative_seed_is_one_line_and_exit_2(checkpoint: Path) -> None:
    result = uavnav("eval", "--checkpoint", str(checkpoint), "--episodes", "2", "--seed", "-5")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "uavnav eval: error: --seed: got -5, expected an integer >= 0"
    ]


def test_safety_from_flies_another_models_layer_and_refuses_one_without(checkpoint: Path) -> None:
    own = json.loads(uavnav("eval", "--checkpoint", str(checkpoint), "--episodes", "8", "--json").stdout)
    borrowed = uavnav(
        "eval", "--checkpoint", str(checkpoint), "--safety-from", str(checkpoint), "--episodes", "8", "--json"
    )
    assert borrowed.returncode == 0, borrowed.stderr
    report = json.loads(borrowed.stdout)
    assert report["model"] == f"{own['model']}+safety:{own['model']}"
    assert report["interventions_per_episode"] == own["interventions_per_episode"]

    refused = uavnav("eval", "--checkpoint", str(checkpoint), "--safety-from", "particle-n3-maddpg")
    assert refused.returncode == 2
    assert "particle-n3-maddpg: that model has no safety layer" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1

    other_n = uavnav("eval", "--checkpoint", str(checkpoint), "--safety-from", "particle-n5-safe-maddpg")
    assert other_n.returncode == 2
    assert "trained for 5 agents, the world has 3" in other_n.stderr


def test_the_scripted_fleet_controller_is_built_for_the_worlds_pitch_limit(tmp_path: Path) -> None:
    config = tmp_path / "fleet.yaml"
    config.write_text(
        "algorithm: maddpg\nworld: fleet\n"
        "env: {num_agents: 2, control_hz: 5.0, episode_length: 5, max_pitch_rad: 0.2}\n"
    )
    result = uavnav(
        "eval", "--model", "fleet-n2-scripted", "--config", str(config), "--episodes", "1", "--json"
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["episodes"] == 1


def test_an_action_delay_is_evaluated_in_the_fleet_world_and_refused_elsewhere(
    tmp_path: Path, checkpoint: Path
) -> None:
    config = tmp_path / "fleet.yaml"
    config.write_text(
        "algorithm: maddpg\nworld: fleet\nenv: {num_agents: 2, control_hz: 5.0, episode_length: 8}\n"
    )
    common = ["eval", "--model", "fleet-n2-scripted", "--config", str(config), "--episodes", "1", "--json"]
    prompt, late = (uavnav(*common, "--action-delay-steps", k) for k in ("0", "2"))
    assert prompt.returncode == 0 and late.returncode == 0, prompt.stderr + late.stderr
    prompt_report, late_report = json.loads(prompt.stdout), json.loads(late.stdout)
    assert (prompt_report["action_delay_steps"], late_report["action_delay_steps"]) == (0, 2)
    assert late_report["mean_episode_reward"] != prompt_report["mean_episode_reward"]

    refused = uavnav("eval", "--checkpoint", str(checkpoint), "--action-delay-steps", "1")
    assert refused.returncode == 2
    assert (
        refused.stderr.strip()
        == "uavnav eval: error: --action-delay-steps: only the fleet world models link latency"
    )
