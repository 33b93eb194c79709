"""PX4 personality against MAVSDK (a client we did not write), on loopback UDP: discover a
3-vehicle fleet, read telemetry, arm, take off, fly offboard attitude setpoints, land."""

import socket
import time
from collections.abc import Callable

import mavsdk
import pytest
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Attitude, Offboard
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

from fdm.sitl.server import SitlConfig, SitlFleet


def free_udp_base(count: int) -> int:
    """A port p such that p..p+count-1 were free a moment ago."""
    for _ in range(50):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        base = probe.getsockname()[1]
        probe.close()
        socks = []
        try:
            for k in range(count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("0.0.0.0", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free UDP port range")


def until(predicate: Callable[[], object], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_mavsdk_discovers_fleet_and_flies_offboard() -> None:
    base = free_udp_base(3)
    config = SitlConfig(num_vehicles=3, personality="px4", speedup=2.0, endpoint=f"udpout:127.0.0.1:{base}")
    with SitlFleet(config) as sitl:
        assert [e.mavsdk_url for e in sitl.endpoints] == [f"udpin://0.0.0.0:{base + k}" for k in range(3)]
        sdk = mavsdk.Mavsdk(
            mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        )
        try:
            for endpoint in sitl.endpoints:
                assert sdk.add_any_connection(endpoint.mavsdk_url) == mavsdk.ConnectionResult.SUCCESS
            until(lambda: sdk.system_count() == 3, 10, "three systems")
            systems = {s.get_system_id(): s for s in sdk.get_systems()}
            assert sorted(systems) == [1, 2, 3]
            assert all(s.has_autopilot() for s in systems.values())
            system = systems[2]
            telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
            until(lambda: abs(telemetry.position().latitude_deg) > 1.0, 5, "a position")
            position = telemetry.position()
            assert abs(position.latitude_deg - sitl.home.lat_deg) < 1e-3
            assert abs(position.absolute_altitude_m - sitl.home.alt_m) < 1.0
            assert abs(telemetry.attitude_euler().roll_deg) < 2.0
            assert not telemetry.armed()
            until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 5, "HOLD")
            until(lambda: telemetry.landed_state() == LandedState.ON_GROUND, 5, "ON_GROUND")

            action.arm()
            until(telemetry.armed, 5, "armed")
            action.set_takeoff_altitude(3.0)
            action.takeoff()
            until(lambda: telemetry.landed_state() == LandedState.IN_AIR, 15, "IN_AIR")
            until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 15, "HOLD after take-off")
            assert telemetry.position().relative_altitude_m == pytest.approx(3.0, abs=0.4)

            offboard.set_attitude(Attitude(0.0, -5.0, 0.0, 0.45))
            time.sleep(0.4)
            offboard.start()
            until(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5, "OFFBOARD")
            until(lambda: telemetry.attitude_euler().pitch_deg < -3.0, 5, "the commanded pitch")
            truth = sitl.fleet.truth()
            assert truth.euler_rad[1, 1] == pytest.approx(-0.087, abs=0.03)

            action.land()
            until(lambda: telemetry.flight_mode() == FlightMode.LAND or not telemetry.armed(), 5, "LAND")
            until(lambda: not telemetry.armed(), 40, "disarmed after landing")
            assert telemetry.landed_state() == LandedState.ON_GROUND
            assert sitl.fleet.truth().landed[1]
            assert not sitl.fleet.truth().armed[0]  # the other vehicles never moved
        finally:
            sdk.destroy()
