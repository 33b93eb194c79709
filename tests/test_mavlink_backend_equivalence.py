"""The fleet world over MAVLink (a lockstep SITL fleet on real loopback sockets) against in-process.

The same env config and seed must give the same transitions through ``gcs.mavlink_backend`` as
through ``fdm.Fleet``. Sensor noise is switched off on the SITL side, because ATTITUDE carries the
gyro's body rates where the in-process fleet reports the truth; everything else is truth in both.
"""

import dataclasses

import numpy as np
import pytest

from fdm.sensors import SensorConfig
from fdm.sitl.server import SitlConfig, SitlFleet
from gcs.mavlink_backend import LockstepError, MavlinkFleetBackend
from uavnav.commands.fleet_backends import fleet_config_for, make_inprocess_fleet
from uavnav.envs.fleet import FleetEnv, FleetEnvConfig

STEPS = 6
NOISELESS = SensorConfig(
    gyro_noise_rad_s=0.0,
    gyro_bias_walk_rad_s_sqrt_s=0.0,
    accel_noise_m_s2=0.0,
    accel_bias_walk_m_s2_sqrt_s=0.0,
    baro_noise_m=0.0,
    baro_bias_walk_m_sqrt_s=0.0,
    mag_heading_noise_rad=0.0,
    gps_pos_noise_m=0.0,
    gps_alt_noise_m=0.0,
    gps_vel_noise_m_s=0.0,
)


@pytest.fixture(scope="module")
def env_config() -> FleetEnvConfig:
    return FleetEnvConfig(num_agents=2, control_hz=5.0, episode_length=STEPS, reward="shaped")


@pytest.fixture(scope="module")
def sitl(env_config: FleetEnvConfig):
    fleet_config = dataclasses.replace(fleet_config_for(env_config), sensors=NOISELESS)
    config = SitlConfig(
        num_vehicles=env_config.num_agents, lockstep=True, endpoint="tcp:127.0.0.1:0", fleet=fleet_config
    )
    with SitlFleet(config) as server:
        yield server


def _rollout(env: FleetEnv, seed: int) -> list[np.ndarray]:
    """Observations, then (reward, obs, constraints) per step, under fixed open-loop actions."""
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(STEPS, 1, env.num_agents, 2))
    out = [env.reset(seed), env.constraint_values()]
    for a in actions:
        result = env.step(a.astype(np.float32))
        out += [result.rewards, result.obs, result.positions, env.constraint_values()]
    return out


def test_mavlink_path_gives_the_in_process_transitions(env_config: FleetEnvConfig, sitl: SitlFleet) -> None:
    urls = [e.url for e in sitl.endpoints]
    backend = MavlinkFleetBackend(urls, env_config.control_hz, env_config.physics_hz, env_config.telemetry_hz)
    try:
        over_mavlink = FleetEnv(env_config, backend)
        first = _rollout(over_mavlink, seed=11)
        second = _rollout(over_mavlink, seed=12)  # a second episode: the reset really resets
    finally:
        backend.close()
    in_process = FleetEnv(env_config, make_inprocess_fleet(env_config))
    expected = _rollout(in_process, 11) + _rollout(in_process, 12)
    for got, want in zip(first + second, expected, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-5, rtol=0)
    assert not np.allclose(first[0], second[0])


def test_a_fleet_that_is_not_in_lockstep_is_refused(env_config: FleetEnvConfig) -> None:
    fleet_config = fleet_config_for(env_config)
    config = SitlConfig(num_vehicles=1, lockstep=False, endpoint="tcp:127.0.0.1:0", fleet=fleet_config)
    with SitlFleet(config) as server:
        backend = MavlinkFleetBackend(
            [server.endpoints[0].url], env_config.control_hz, env_config.physics_hz, env_config.telemetry_hz,
            ack_timeout_s=0.5,
        )  # fmt: skip
        try:
            with pytest.raises(LockstepError, match="refused"):
                backend.reset(np.zeros((1, 3)), np.zeros(1), seed=1)
        finally:
            backend.close()
