"""Training in the 3D fleet world: a Safe-MADDPG smoke run on the in-process JSBSim fleet, the same
config through a lockstep SITL fleet over MAVLink (``uavnav train --mavlink``), and the shipped
fleet configs."""

from pathlib import Path

import numpy as np
import pytest

from fdm.sitl.server import SitlConfig, SitlFleet
from uavnav.cli import main
from uavnav.commands.fleet_backends import fleet_config_for
from uavnav.marl.run_dir import read_metrics
from uavnav.policy import load_model
from uavnav.training_config import WorldKind, load_train_config, shipped_config_names

TINY = """\
algorithm: safe-maddpg
world: fleet
env: {num_agents: 2, control_hz: 5.0, episode_length: 8, reward: shaped}
seed: 2
learner: {batch_size: 16, warmup_transitions: 16, steps_per_update: 2, buffer_size: 500, hidden: [16, 16]}
exploration: {episodes: 3, exploration_episodes: 2, demonstration_episodes: 1, imitation_updates: 5}
safety: {random_walk_episodes: 2, horizon_steps: 2, updates: 10, batch_size: 16, inputs: all_observations}
log_interval_episodes: 1
checkpoint_interval_episodes: 3
"""


@pytest.fixture
def tiny_config(tmp_path: Path) -> Path:
    path = tmp_path / "fleet-tiny.yaml"
    path.write_text(TINY, encoding="utf-8")
    return path


def _only_run(out: Path) -> Path:
    (run_dir,) = out.iterdir()
    return run_dir


def test_safe_maddpg_smoke_run_on_the_in_process_fleet(tiny_config: Path, tmp_path: Path) -> None:
    out = tmp_path / "runs"
    assert main(["train", "--config", str(tiny_config), "--out", str(out), "--no-progress"]) == 0
    run_dir = _only_run(out)
    rows = read_metrics(run_dir)
    assert [r["episodes"] for r in rows] == [1, 2, 3]
    assert rows[-1]["updates"] > 0 and np.isfinite(rows[-1]["critic_loss"])
    model = load_model(str(run_dir / "model.pt"))
    assert model.spec.world == "fleet" and model.safety is not None
    assert model.info["safety_fit_mse"] is not None
    figures = tmp_path / "figures"
    plot = ["plot", str(run_dir), "--out", str(figures), "--test-runs", "2", "--test-episodes", "1"]
    assert main(plot) == 0
    drawn = sorted(p.name.split("_fleet")[0] for p in figures.glob("*.png"))
    assert drawn == ["fig6_10", "fig6_11", "fig6_12", "fig6_13", "fig6_14", "fig6_15", "fig6_9"]


def test_the_same_config_trains_through_a_lockstep_sitl_fleet(tiny_config: Path, tmp_path: Path) -> None:
    config, _ = load_train_config(str(tiny_config))
    sitl = SitlConfig(
        num_vehicles=2, lockstep=True, endpoint="tcp:127.0.0.1:0", fleet=fleet_config_for(config.env)
    )
    out = tmp_path / "runs"
    with SitlFleet(sitl) as server:
        urls = ",".join(e.url for e in server.endpoints)
        args = ["train", "--config", str(tiny_config), "--out", str(out), "--no-progress", "--mavlink", urls]
        assert main(args) == 0
        assert server.lockstep_step > 8  # the last episode: its ascent, then its 8 policy steps, in lockstep
    rows = read_metrics(_only_run(out))
    assert [r["episodes"] for r in rows] == [1, 2, 3]


def test_mavlink_with_a_particle_config_is_one_line_error(tmp_path: Path, capsys) -> None:
    config = tmp_path / "particle.yaml"
    config.write_text("algorithm: maddpg\nworld: particle\n", encoding="utf-8")
    assert main(["train", "--config", str(config), "--out", str(tmp_path), "--mavlink", "tcp:x:1"]) == 2
    assert "--mavlink" in capsys.readouterr().err


@pytest.mark.parametrize("name", [n for n in shipped_config_names() if n.startswith("fleet-")])
def test_shipped_fleet_configs_load(name: str) -> None:
    config, _ = load_train_config(name)
    assert config.world is WorldKind.FLEET
    assert config.env.arena_half_m == 5.0 and config.env.cruise_alt_m == 1.0


def test_ekf_observations_see_the_estimate_while_rewards_stay_on_the_truth() -> None:
    from uavnav.commands.fleet_backends import make_inprocess_fleet
    from uavnav.envs.fleet import FleetEnv, FleetEnvConfig

    common = {"num_agents": 2, "control_hz": 5.0, "episode_length": 10, "sensors": True, "reward": "shaped"}
    truth_env = FleetEnv(FleetEnvConfig(**common), make_inprocess_fleet(FleetEnvConfig(**common)))
    ekf_config = FleetEnvConfig(**common, observations="ekf")
    ekf_env = FleetEnv(ekf_config, make_inprocess_fleet(ekf_config))
    actions = np.random.default_rng(5).uniform(-1, 1, size=(10, 1, 2, 2)).astype(np.float32)
    truth_env.reset(seed=4)
    ekf_env.reset(seed=4)
    for a in actions:
        truth_step, ekf_step = truth_env.step(a), ekf_env.step(a)
        np.testing.assert_allclose(ekf_step.positions, truth_step.positions, atol=1e-9)
        np.testing.assert_allclose(ekf_step.rewards, truth_step.rewards, atol=1e-9)
    position_error_m = np.abs(ekf_step.obs[..., :3] - truth_step.obs[..., :3]) * ekf_config.arena_half_m
    assert 0.0 < position_error_m.max() < 1.0  # the estimate: close to the truth, never equal to it


def test_the_in_process_ekf_fuses_gps_fixes_at_the_fleets_latency_as_the_missions_do() -> None:
    from fdm import Fleet
    from gcs.ekf import EkfNoise
    from gcs.estimated_fleet import EstimatedFleet
    from uavnav.commands.fleet_backends import fleet_config_for, make_inprocess_fleet
    from uavnav.envs.fleet import FleetEnv, FleetEnvConfig

    config = FleetEnvConfig(num_agents=2, control_hz=5.0, episode_length=8, sensors=True, observations="ekf")
    fleet_config = fleet_config_for(config)
    assert fleet_config.sensors.gps_latency_s > 0.0

    def estimates(backend: object) -> np.ndarray:
        env = FleetEnv(config, backend)
        env.reset(seed=3)
        for _ in range(config.episode_length):
            env.step(np.array([[[1.0, 0.2], [1.0, -0.2]]], dtype=np.float32))
        return env.state.estimate.pos_ned

    def with_latency(latency_s: float) -> EstimatedFleet:
        noise = EkfNoise(gps_latency_s=latency_s)
        return EstimatedFleet(Fleet(2, fleet_config), config.control_hz, config.telemetry_hz, noise)

    built = estimates(make_inprocess_fleet(config))
    np.testing.assert_array_equal(built, estimates(with_latency(fleet_config.sensors.gps_latency_s)))
    assert not np.allclose(built, estimates(with_latency(0.0)))


def test_ekf_observations_need_the_sensors(tmp_path: Path, capsys) -> None:
    config = tmp_path / "bad.yaml"
    config.write_text("algorithm: maddpg\nworld: fleet\nenv: {observations: ekf}\n", encoding="utf-8")
    assert main(["train", "--config", str(config), "--out", str(tmp_path)]) == 2
    assert "observations" in capsys.readouterr().err


def test_demonstrations_need_a_world_with_a_scripted_baseline(tmp_path: Path, capsys) -> None:
    config = tmp_path / "particle.yaml"
    text = "algorithm: maddpg\nworld: particle\nexploration: {episodes: 2, demonstration_episodes: 1}\n"
    config.write_text(text, encoding="utf-8")
    assert main(["train", "--config", str(config), "--out", str(tmp_path)]) == 2
    assert "demonstration_episodes" in capsys.readouterr().err
