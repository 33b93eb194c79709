"""The flight CSV round-trips, tolerates unknown columns, and plots; bad files give one-line errors."""

from pathlib import Path

import numpy as np
import pytest

from uavnav.backend import AttitudeSetpoints
from uavnav.errors import UserError
from uavnav.flight_log import FLIGHT_CSV, FlightLogWriter, read_flight_log
from uavnav.flight_plots import plot_flight_log


def _write(directory: Path, samples: int = 20) -> None:
    with FlightLogWriter(directory) as log:
        for k in range(samples):
            t = 0.1 * k
            pos = np.array([[t, 0.0, -1.0], [0.0, t, -1.2]])
            log.write(
                t,
                pos,
                euler_rad=np.full((2, 3), 0.01 * k),
                rates_body=np.zeros((2, 3)),
                setpoints=AttitudeSetpoints(np.zeros(2), np.full(2, -0.1), np.zeros(2), np.zeros(2)),
                targets_ned=np.array([[3.0, 0.0, -1.0], [0.0, 3.0, -1.0]]),
                crashed=np.array([False, k > 15]),
            )


def test_round_trip_keeps_values_and_marks_unknown_as_nan(tmp_path: Path) -> None:
    _write(tmp_path)
    log = read_flight_log(tmp_path)
    assert log.path == tmp_path / FLIGHT_CSV
    assert log.vehicles == [0, 1]
    v1 = log.for_vehicle(1)
    np.testing.assert_allclose(v1["east_m"], 0.1 * np.arange(20))
    np.testing.assert_allclose(v1["pitch_sp_rad"], -0.1)
    assert np.isnan(v1["vn_m_s"]).all()  # velocity was not logged
    assert v1["crashed"][-1] == 1 and v1["crashed"][0] == 0


def test_plots_write_four_figures(tmp_path: Path) -> None:
    _write(tmp_path / "run")
    paths = plot_flight_log(tmp_path / "run" / FLIGHT_CSV, tmp_path / "figures")
    assert [p.name for p in paths] == [
        "flight_3d.png",
        "flight_top.png",
        "flight_attitude.png",
        "flight_altitude.png",
    ]
    assert all(p.stat().st_size > 5000 for p in paths)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("", "empty file"),
        ("a,b\n1,2\n", "column 'time_s'"),
        ("time_s,vehicle,north_m,east_m,down_m\n0,0,x,0,0\n", "line 2"),
    ],
)
def test_bad_logs_are_one_line_user_errors(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "flight.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(UserError, match=expected) as error:
        read_flight_log(path)
    assert "\n" not in str(error.value)
    with pytest.raises(UserError, match="cannot read"):
        read_flight_log(tmp_path / "missing")
