"""Failsafes and mode rules, driven in-process: real frames into a vehicle's endpoint, the fleet
advanced period by period in the test's thread (deterministic, no sockets, no wall clock)."""

from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sitl_frames import InProcessGcs

from fdm.sitl.personality import ArduCopterMode, Px4Mode
from fdm.sitl.server import SitlConfig, SitlFleet

M = mavlink
PERIODS_PER_S = 50


class Gcs(InProcessGcs):
    """The in-process test client plus the commands and clock these failsafe tests drive."""

    def command(self, cmd: int, *params: float) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.received.clear()
        self.send(self.codec.command_long_encode(1, 1, cmd, 0, *p))
        acks = self.acks(cmd)
        assert len(acks) == 1
        return acks[0]

    def heartbeat(self) -> None:
        self.send(self.codec.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0))

    def attitude(self, pitch_q: tuple[float, float, float, float], thrust: float) -> None:
        self.send(self.codec.set_attitude_target_encode(0, 1, 1, 7, pitch_q, 0, 0, 0, thrust))

    def run(self, seconds: float, each_period: Callable[[], None] | None = None) -> None:
        for _ in range(round(seconds * PERIODS_PER_S)):
            if each_period is not None:
                each_period()
            self.sitl.advance_periods(1)

    def texts(self) -> list[str]:
        return [m.text for m in self.of_type("STATUSTEXT")]

    def height(self) -> float:
        return float(-self.sitl.fleet.truth().pos_ned[0, 2])


def make(personality: str) -> tuple[SitlFleet, Gcs]:
    sitl = SitlFleet(SitlConfig(num_vehicles=1, personality=personality, endpoint="udpin:127.0.0.1:0"))
    return sitl, Gcs(sitl)


def test_ardupilot_gcs_heartbeat_loss_lands() -> None:
    sitl, gcs = make("ardupilot")
    try:
        gcs.heartbeat()
        assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, ArduCopterMode.GUIDED) == M.MAV_RESULT_ACCEPTED
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == M.MAV_RESULT_ACCEPTED
        gcs.run(4.0, gcs.heartbeat)
        assert gcs.height() > 1.8
        assert gcs.link.flight.mode is ArduCopterMode.GUIDED
        gcs.received.clear()
        gcs.run(5.5)  # FS_GCS_TIMEOUT = 5 s
        assert gcs.link.flight.mode is ArduCopterMode.LAND
        assert any("GCS heartbeat lost" in t for t in gcs.texts())
    finally:
        sitl.stop()


def test_ardupilot_geofence_breach_lands() -> None:
    sitl, gcs = make("ardupilot")
    try:
        gcs.send(gcs.codec.param_set_encode(1, 1, b"FENCE_ALT_MAX", 3.0, M.MAV_PARAM_TYPE_REAL32))
        assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, ArduCopterMode.GUIDED_NOGPS) == M.MAV_RESULT_ACCEPTED
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        gcs.run(5.0, lambda: gcs.attitude((1, 0, 0, 0), 0.9))  # climb at 2 m/s until the fence
        assert gcs.link.flight.mode is ArduCopterMode.LAND
        assert any("Geofence" in t for t in gcs.texts())
        assert gcs.height() < 4.5
    finally:
        sitl.stop()


def test_px4_offboard_needs_stream_and_falls_back_to_hold() -> None:
    sitl, gcs = make("px4")
    try:
        main, sub = Px4Mode.OFFBOARD.value
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, float("nan"), float("nan"), float("nan")) == 0
        gcs.run(4.0)
        assert gcs.link.flight.mode is Px4Mode.AUTO_LOITER
        assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, main, sub) == M.MAV_RESULT_DENIED  # no stream yet
        gcs.run(0.3, lambda: gcs.attitude((1, 0, 0, 0), 0.5))
        assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, main, sub) == M.MAV_RESULT_ACCEPTED
        gcs.run(1.0, lambda: gcs.attitude((1, 0, 0, 0), 0.5))
        assert gcs.link.flight.mode is Px4Mode.OFFBOARD
        gcs.run(1.5)  # COM_OF_LOSS_T = 1 s, COM_OBL_RC_ACT = hold
        assert gcs.link.flight.mode is Px4Mode.AUTO_LOITER
        assert any("Offboard setpoints lost" in t for t in gcs.texts())
        assert sitl.fleet.vehicles[0].autopilot.armed
    finally:
        sitl.stop()


def test_px4_heartbeat_encodes_main_and_sub_mode() -> None:
    sitl, gcs = make("px4")
    try:
        heartbeat = gcs.link.heartbeat()
        assert heartbeat.autopilot == M.MAV_AUTOPILOT_PX4
        assert (heartbeat.custom_mode >> 16) & 0xFF == 4  # AUTO
        assert (heartbeat.custom_mode >> 24) & 0xFF == 3  # LOITER
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196) == M.MAV_RESULT_ACCEPTED
        assert gcs.link.heartbeat().base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        sitl.stop()


def test_command_int_and_set_mode_message() -> None:
    sitl, gcs = make("ardupilot")
    try:
        gcs.received.clear()
        gcs.send(gcs.codec.command_int_encode(1, 1, 0, M.MAV_CMD_DO_SET_MODE, 0, 0, 1, 4, 0, 0, 0, 0, 0))
        acks = [m for m in gcs.received if m.get_type() == "COMMAND_ACK"]
        assert [(a.command, a.result) for a in acks] == [(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED)]
        assert gcs.link.flight.mode is ArduCopterMode.GUIDED
        gcs.send(
            gcs.codec.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ArduCopterMode.GUIDED_NOGPS)
        )
        assert gcs.link.flight.mode is ArduCopterMode.GUIDED_NOGPS
        gcs.send(gcs.codec.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 77))  # no such mode
        assert gcs.received[-1].result == M.MAV_RESULT_DENIED
        assert gcs.link.flight.mode is ArduCopterMode.GUIDED_NOGPS
        assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == M.MAV_RESULT_FAILED  # not armed
    finally:
        sitl.stop()


def test_default_stream_rates_and_consistent_positions() -> None:
    sitl, gcs = make("px4")
    try:
        gcs.run(0.02)
        gcs.received.clear()
        gcs.run(3.0)
        counts: dict[str, int] = {}
        for msg in gcs.received:
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
        assert counts["HEARTBEAT"] == 3
        assert counts["SYS_STATUS"] == 3
        assert counts["ATTITUDE"] == counts["GLOBAL_POSITION_INT"] == counts["SIM_STATE"] == 30
        assert counts["EXTENDED_SYS_STATE"] == 6 and counts["HOME_POSITION"] in (1, 2)
        gpi = next(m for m in reversed(gcs.received) if m.get_type() == "GLOBAL_POSITION_INT")
        sim = next(m for m in reversed(gcs.received) if m.get_type() == "SIM_STATE")
        assert sim.lat_int == gpi.lat and sim.lon_int == gpi.lon
        status = next(m for m in reversed(gcs.received) if m.get_type() == "SYS_STATUS")
        assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    finally:
        sitl.stop()
    sitl, gcs = make("ardupilot")
    try:
        gcs.command(M.MAV_CMD_DO_SET_MODE, 1, ArduCopterMode.LAND)  # not armable in LAND
        gcs.received.clear()
        gcs.run(1.0)
        status = next(m for m in gcs.received if m.get_type() == "SYS_STATUS")
        assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    finally:
        sitl.stop()
