"""The vehicle clock's pace against mission time (gcs.pace), and the warning ``uavnav gcs`` prints."""

from pathlib import Path

import pytest

from gcs.pace import MIN_SPAN_S, VehiclePace


def test_the_pace_is_vehicle_seconds_per_mission_second_once_there_are_enough() -> None:
    pace = VehiclePace()
    assert pace.ratio is None
    for k in range(11):  # a vehicle keeping 0.7 of mission time, from vehicle time 100 s
        pace.record(100.0 + 0.07 * k, 5.0 + 0.1 * k)
    assert MIN_SPAN_S > 1.0 and pace.ratio is None  # 1 s of samples is not enough
    for k in range(11, 31):
        pace.record(100.0 + 0.07 * k, 5.0 + 0.1 * k)
    assert pace.ratio == pytest.approx(0.7)


def test_a_sample_slightly_older_than_the_last_is_left_out() -> None:
    pace = VehiclePace()
    for k in range(31):
        pace.record(10.0 + 0.1 * k, 0.1 * k)
        pace.record(10.0 + 0.1 * k - 0.015, 0.1 * k + 0.001)  # SCALED_IMU a step behind HIGHRES_IMU
    assert pace.ratio == pytest.approx(1.0)


def test_a_clock_that_jumps_back_starts_the_measurement_again() -> None:
    pace = VehiclePace()
    for k in range(31):
        pace.record(50.0 + 0.05 * k, 0.1 * k)  # half speed
    for k in range(31):
        pace.record(0.1 * k, 3.1 + 0.1 * k)  # rebooted (or reset), now at full speed
    assert pace.ratio == pytest.approx(1.0)


def test_uavnav_gcs_warns_when_a_vehicle_fell_behind(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    import gcs.mission_run
    from uavnav.cli import main

    def fake_flight(*args: object, **kwargs: object) -> tuple[int, dict]:
        vehicles = [
            {"name": "uav1", "reached": True, "vehicle_clock_pace": 0.998},
            {"name": "uav2", "reached": True, "vehicle_clock_pace": 0.61},
            {"name": "uav3", "reached": True, "vehicle_clock_pace": None},
        ]
        return 0, {"exit_reason": "success", "min_separation_m": 1.2, "vehicles": vehicles}

    monkeypatch.setattr(gcs.mission_run, "fly_mission", fake_flight)
    mission = Path(__file__).resolve().parents[1] / "configs" / "missions" / "three-uav.yaml"
    assert main(["gcs", "--mission", str(mission), "--sitl", "--out", str(tmp_path / "run")]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(warnings) == 1
    assert warnings[0].startswith("uavnav gcs: warning: uav2's clock ran at 0.61 of mission time")
    assert "lower --speedup" in warnings[0]
