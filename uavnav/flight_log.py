"""The flight log: one CSV (``flight.csv``) with one row per vehicle per sample.

Written by anything that flies the fleet world -- the ground station (``gcs``, from EKF estimates),
episode recordings of :class:`uavnav.envs.fleet.FleetEnv` (truth) -- and read by
:func:`uavnav.flight_plots.plot_flight_log`. Columns (SI units, radians, local NED of the mission
frame; an empty cell is "not known" and reads back as NaN)::

    time_s, vehicle,
    north_m, east_m, down_m, vn_m_s, ve_m_s, vd_m_s,
    roll_rad, pitch_rad, yaw_rad, p_rad_s, q_rad_s, r_rad_s,
    roll_sp_rad, pitch_sp_rad, yaw_rate_sp_rad_s, climb_rate_sp_m_s,
    target_north_m, target_east_m, target_down_m,
    crashed, reached

``vehicle`` is the vehicle index (0-based, the agent order of the policy); ``crashed`` and
``reached`` are 0/1.
"""

import csv
import dataclasses
from pathlib import Path
from types import TracebackType
from typing import IO

import numpy as np

from uavnav.backend import AttitudeSetpoints, FleetState
from uavnav.errors import UserError

FLIGHT_CSV = "flight.csv"

COLUMNS = (
    "time_s",
    "vehicle",
    "north_m",
    "east_m",
    "down_m",
    "vn_m_s",
    "ve_m_s",
    "vd_m_s",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "roll_sp_rad",
    "pitch_sp_rad",
    "yaw_rate_sp_rad_s",
    "climb_rate_sp_m_s",
    "target_north_m",
    "target_east_m",
    "target_down_m",
    "crashed",
    "reached",
)
_REQUIRED = ("time_s", "vehicle", "north_m", "east_m", "down_m")


def flight_csv_path(path: str | Path) -> Path:
    """``path`` itself if it names a file, else ``path/flight.csv``."""
    path = Path(path)
    return path if path.suffix == ".csv" else path / FLIGHT_CSV


def _cells(values: np.ndarray | None, n: int, width: int) -> list[list[str]]:
    if values is None:
        return [[""] * width for _ in range(n)]
    array = np.asarray(values, dtype=float).reshape(n, width)
    return [["" if not np.isfinite(v) else repr(float(v)) for v in row] for row in array]


class FlightLogWriter:
    """Appends samples of N vehicles to a flight CSV; use as a context manager or call close()."""

    def __init__(self, path: str | Path) -> None:
        self.path = flight_csv_path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[str] = self.path.open("w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file)
        self._csv.writerow(COLUMNS)

    def write(
        self,
        time_s: float,
        pos_ned: np.ndarray,
        *,
        vel_ned: np.ndarray | None = None,
        euler_rad: np.ndarray | None = None,
        rates_body: np.ndarray | None = None,
        setpoints: AttitudeSetpoints | None = None,
        targets_ned: np.ndarray | None = None,
        crashed: np.ndarray | None = None,
        reached: np.ndarray | None = None,
    ) -> None:
        """One sample: arrays (N, 3) or (N,); any of the optional ones may be unknown (None)."""
        pos = np.asarray(pos_ned, dtype=float)
        n = pos.shape[0]
        sp = None if setpoints is None else np.stack([np.asarray(v, dtype=float) for v in setpoints], axis=-1)
        flags = [None if f is None else np.asarray(f, dtype=float).reshape(n, 1) for f in (crashed, reached)]
        blocks = [
            _cells(pos, n, 3),
            _cells(vel_ned, n, 3),
            _cells(euler_rad, n, 3),
            _cells(rates_body, n, 3),
            _cells(sp, n, 4),
            _cells(targets_ned, n, 3),
            [["" if flags[0] is None else str(int(flags[0][i, 0]))] for i in range(n)],
            [["" if flags[1] is None else str(int(flags[1][i, 0]))] for i in range(n)],
        ]
        for i in range(n):
            row = [repr(float(time_s)), str(i)]
            for block in blocks:
                row.extend(block[i])
            self._csv.writerow(row)

    def write_state(
        self,
        state: FleetState,
        *,
        setpoints: AttitudeSetpoints | None = None,
        targets_ned: np.ndarray | None = None,
        reached: np.ndarray | None = None,
    ) -> None:
        """One sample from a backend's state (``FleetEnv.state``, a GCS estimate, ...)."""
        self.write(
            state.time_s,
            state.pos_ned,
            vel_ned=state.vel_ned,
            euler_rad=state.euler_rad,
            rates_body=state.rates_body,
            setpoints=setpoints,
            targets_ned=targets_ned,
            crashed=state.crashed,
            reached=reached,
        )

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "FlightLogWriter":
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()


@dataclasses.dataclass(frozen=True)
class FlightLog:
    """A flight log read back: every column as a float array over rows (NaN where unknown)."""

    path: Path
    columns: dict[str, np.ndarray]

    @property
    def vehicles(self) -> list[int]:
        return sorted({int(v) for v in self.columns["vehicle"]})

    def for_vehicle(self, vehicle: int) -> dict[str, np.ndarray]:
        """The columns of one vehicle's rows, in time order."""
        rows = self.columns["vehicle"] == vehicle
        order = np.argsort(self.columns["time_s"][rows], kind="stable")
        return {name: values[rows][order] for name, values in self.columns.items()}


def read_flight_log(path: str | Path) -> FlightLog:
    """Read a flight CSV (or a directory holding ``flight.csv``); one-line error if it is not one."""
    csv_path = flight_csv_path(path)
    try:
        with csv_path.open(newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise UserError(f"{csv_path}: empty file, expected a flight log with header {COLUMNS[0]},...")
            missing = [name for name in _REQUIRED if name not in header]
            if missing:
                raise UserError(f"{csv_path}: not a flight log, column '{missing[0]}' is missing")
            rows = list(reader)
    except OSError as error:
        raise UserError(f"{csv_path}: cannot read flight log ({error.strerror})") from None
    columns: dict[str, np.ndarray] = {}
    for index, name in enumerate(header):
        values = np.full(len(rows), np.nan)
        for r, row in enumerate(rows):
            cell = row[index] if index < len(row) else ""
            if cell:
                try:
                    values[r] = float(cell)
                except ValueError:
                    raise UserError(
                        f"{csv_path}: line {r + 2}, column '{name}': got {cell!r}, expected a number"
                    ) from None
        columns[name] = values
    for name in COLUMNS:
        columns.setdefault(name, np.full(len(rows), np.nan))
    return FlightLog(csv_path, columns)
