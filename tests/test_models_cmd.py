"""``uavnav models`` and the shipped models: every one listed, loadable and runnable."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavnav.commands.train_cmd import make_env
from uavnav.evaluation import evaluate
from uavnav.policy import list_models, load_model
from uavnav.training_config import train_config_from_mapping

MODELS_DIR = Path(__file__).resolve().parents[1] / "uavnav" / "models"
SHIPPED = sorted(p.stem for p in MODELS_DIR.glob("*.pt"))


def test_listing_names_every_shipped_model() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "uavnav", "models", "--json"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    trained = [r for r in rows if r["algorithm"] != "scripted"]
    assert [r["name"] for r in trained] == SHIPPED
    assert {r["name"] for r in rows if r["algorithm"] == "scripted"} >= {"fleet-n3-scripted"}
    for row in trained:
        assert set(row) == {"name", "world", "num_agents", "algorithm", "max_action_delay_steps", "config"}
        stored_env = load_model(row["name"]).config["env"]
        trained_delay = stored_env.get("action_delay_steps", 0) + stored_env.get(
            "action_delay_jitter_steps", 0
        )
        assert row["max_action_delay_steps"] == trained_delay
        assert row["config"].startswith("configs/train/") and row["config"].endswith(".yaml")
        assert (Path(__file__).resolve().parents[1] / row["config"]).is_file()
        assert row["algorithm"] in row["name"] and f"n{row['num_agents']}" in row["name"]


def test_table_has_a_header() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "uavnav", "models"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0
    assert result.stdout.startswith("NAME")
    assert "fleet-n3-scripted" in result.stdout


def test_listed_scripted_baselines_load_and_fly_an_episode() -> None:
    from uavnav.commands.fleet_backends import make_inprocess_fleet
    from uavnav.envs.fleet import FleetEnv, FleetEnvConfig
    from uavnav.policy import list_scripted_baselines

    info = list_scripted_baselines()[0]
    model = load_model(info.name)
    assert model.spec.num_agents == info.num_agents and model.algorithm == "scripted"
    config = FleetEnvConfig(num_agents=info.num_agents, episode_length=10)
    report = evaluate(model, FleetEnv(config, make_inprocess_fleet(config)), episodes=1, seed=0)
    assert report.episodes == 1


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_model_runs_an_episode(name: str) -> None:
    model = load_model(name)
    info = {m.name: m for m in list_models()}[name]
    assert model.spec.num_agents == info.num_agents and model.algorithm == info.algorithm
    config = train_config_from_mapping(model.config, source=name)
    report = evaluate(model, make_env(config, 1), episodes=1, seed=0)
    assert report.episodes == 1 and np.isfinite(report.mean_episode_reward)
