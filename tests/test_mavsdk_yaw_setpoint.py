"""The MAVSDK link carries a yaw-rate demand as an absolute yaw setpoint; a vehicle whose attitude
controller turns at gain * (setpoint - yaw), like the SITL's (2 /s, capped at 90 deg/s), must still
fly the contract's full yaw rate and stop turning when the demand stops."""

import math

import pytest

from gcs.mavsdk_link import MAX_YAW_LEAD_RAD, integrated_yaw_setpoint

SITL_YAW_GAIN_PER_S = 2.0
SITL_MAX_YAW_RATE_RAD_S = math.radians(90.0)
PERIOD_S = 0.1


def fly(demands_rad_s: list[float], yaw_rad: float = 3.0) -> list[float]:
    """Yaw after each 0.1 s setpoint of a P-controlled vehicle (integrated in 10 substeps)."""
    setpoint = yaw_rad
    yaws = []
    for demand in demands_rad_s:
        setpoint = integrated_yaw_setpoint(setpoint, yaw_rad, demand, PERIOD_S)
        for _ in range(10):
            error = math.remainder(setpoint - yaw_rad, math.tau)
            rate = max(-SITL_MAX_YAW_RATE_RAD_S, min(SITL_MAX_YAW_RATE_RAD_S, SITL_YAW_GAIN_PER_S * error))
            yaw_rad = math.remainder(yaw_rad + rate * PERIOD_S / 10, math.tau)
        yaws.append(yaw_rad)
    return yaws


@pytest.mark.parametrize("demand", [1.5, -1.5])
def test_the_full_yaw_rate_demand_is_flown_across_the_wrap(demand: float) -> None:
    yaws = fly([demand] * 40)  # 4 s from yaw 3 rad: crosses +-pi
    achieved = math.remainder(yaws[-1] - yaws[-11], math.tau) / (10 * PERIOD_S)
    assert achieved == pytest.approx(demand, abs=0.05)


def test_the_turn_stops_when_the_demand_does() -> None:
    yaws = fly([1.5] * 20 + [0.0] * 30)
    stopped_at = yaws[19]
    assert abs(math.remainder(yaws[-1] - yaws[-2], math.tau)) < 1e-3
    assert abs(math.remainder(yaws[-1] - stopped_at, math.tau)) <= MAX_YAW_LEAD_RAD


def test_the_setpoint_never_leads_the_vehicle_by_more_than_the_cap() -> None:
    setpoint = integrated_yaw_setpoint(0.0, 0.0, 100.0, 1.0)  # a vehicle that does not turn
    assert setpoint == pytest.approx(MAX_YAW_LEAD_RAD)
    assert integrated_yaw_setpoint(setpoint, 0.0, -100.0, 1.0) == pytest.approx(-MAX_YAW_LEAD_RAD)
