"""Every shipped fleet model loads, is listed by ``uavnav models``, and flies one evaluation episode
in the world of the config that made it, reporting the 2D keys plus ``mean_time_to_target_s``."""

import json

import pytest

from uavnav.cli import main
from uavnav.policy import list_models, load_model
from uavnav.training_config import load_train_config

SHIPPED = (
    "fleet-n3-maddpg",
    "fleet-n3-safe-maddpg",
    "fleet-n3-safe-maddpg-latency",
    "fleet-n5-safe-maddpg",
    "fleet-n5-safe-maddpg-latency",
)
EVAL_KEYS = {
    "success_rate",
    "collisions_per_1000_episodes",
    "mean_episode_reward",
    "min_separation",
    "interventions_per_episode",
    "infeasible_per_episode",
    "mean_time_to_target_s",
    "episodes",
    "seed",
}


def test_uavnav_models_lists_the_fleet_models(capsys) -> None:
    assert main(["models", "--json"]) == 0
    rows = {row["name"]: row for row in json.loads(capsys.readouterr().out)}
    for name in SHIPPED:
        assert rows[name]["world"] == "fleet"
        assert rows[name]["config"] == f"configs/train/{name}.yaml"
    assert rows["fleet-n5-safe-maddpg"]["num_agents"] == 5


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_matches_its_config_and_flies_an_episode(name: str, capsys) -> None:
    model = load_model(name)
    config, _ = load_train_config(name)
    assert model.algorithm == config.algorithm.value
    assert model.spec.num_agents == config.num_agents
    assert (model.safety is not None) == (config.algorithm.value == "safe-maddpg")
    assert main(["eval", "--model", name, "--episodes", "1", "--seed", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) >= EVAL_KEYS and report["episodes"] == 1


def test_every_shipped_fleet_model_is_covered() -> None:
    fleet = {m.name for m in list_models() if m.world == "fleet"}
    assert fleet == set(SHIPPED)
