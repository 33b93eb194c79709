"""The run directory a mission leaves: flight CSV, summary.json, trajectory PNG (tlogs come from
the links). Written so a person can read what happened without the GCS.

flight.csv has one row per vehicle per control tick: the EKF estimate, the truth where SIM_STATE
gave it (empty otherwise) and the setpoint sent (empty when none was).
"""

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs.orchestrator import FlightTick, MissionResult
from gcs.vehicle import Vehicle
from uavnav.atomic import write_text_atomically

FLIGHT_COLUMNS = (
    "time_s", "vehicle", "phase",
    "est_north_m", "est_east_m", "est_down_m", "est_vn_m_s", "est_ve_m_s", "est_vd_m_s", "est_yaw_rad",
    "true_north_m", "true_east_m", "true_down_m",
    "sp_roll_rad", "sp_pitch_rad", "sp_yaw_rate_rad_s", "sp_climb_rate_m_s", "sp_thrust", "safety_intervened",
)  # fmt: skip


def _cell(value: float) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4f}"


class FlightRecorder:
    """Collects ticks (for the plot) and streams them to flight.csv."""

    def __init__(self, path: Path, names: list[str]) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.names = names
        self._file = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)
        self._writer.writerow(FLIGHT_COLUMNS)
        self.est: list[np.ndarray] = []
        self.truth: list[np.ndarray] = []

    def __call__(self, tick: FlightTick) -> None:
        self.est.append(tick.est_pos_ned.copy())
        self.truth.append(tick.true_pos_ned.copy())
        for i, name in enumerate(self.names):
            self._writer.writerow(
                [f"{tick.time_s:.3f}", name, tick.phases[i].value]
                + [_cell(float(v)) for v in tick.est_pos_ned[i]]
                + [_cell(float(v)) for v in tick.est_vel_ned[i]]
                + [_cell(float(tick.est_yaw_rad[i]))]
                + [_cell(float(v)) for v in tick.true_pos_ned[i]]
                + [_cell(float(v)) for v in tick.setpoints[i]]
                + [_cell(float(tick.thrust[i])), int(bool(tick.intervened[i]))]
            )

    def close(self) -> None:
        self._file.close()


def vehicle_summary(vehicle: Vehicle, result: MissionResult) -> dict[str, Any]:
    truth = vehicle.estimator.truth()
    final = (
        truth.pos_ned
        if truth is not None
        else (vehicle.last_estimate.pos_ned if vehicle.last_estimate else None)
    )
    final_distance = None if final is None else float(np.linalg.norm(final[:2] - vehicle.target_ned[:2]))
    end_error = vehicle.target_error_at_end_m
    rmse = vehicle.estimator.horizontal_rmse_m()
    separation = float(result.min_separation_m[vehicle.index])
    return {
        "name": vehicle.name,
        "system_id": vehicle.link.system_id,
        "reached": vehicle.reached,
        "time_to_target_s": None if vehicle.time_to_target_s is None else round(vehicle.time_to_target_s, 2),
        "min_separation_m": round(separation, 3) if math.isfinite(separation) else None,
        "ekf_horizontal_rmse_m": None if rmse is None else round(rmse, 4),
        "distance_to_target_after_hover_m": None if end_error is None else round(end_error, 3),
        "final_horizontal_distance_to_target_m": None if final_distance is None else round(final_distance, 3),
        "final_phase": vehicle.phase.value,
        "failure": vehicle.failure,
        "autopilot": None if vehicle.conventions is None else vehicle.conventions.autopilot.value,
        "gps_fixes_rejected": vehicle.estimator.gps_rejected,
        "link_quality": round(vehicle.link.counters.quality, 3),
        "stream_fallbacks": vehicle.stream_fallbacks,
    }


def write_summary(path: Path, vehicles: list[Vehicle], result: MissionResult, extra: dict[str, Any]) -> dict:
    finite = result.min_separation_m[np.isfinite(result.min_separation_m)]
    summary = {
        "success": result.exit_code == 0,
        "exit_code": int(result.exit_code),
        "exit_reason": result.exit_code.name.lower(),
        "separation_violation": result.separation_violation,
        "geofence_violation": result.geofence_violation,
        "min_separation_m": round(float(finite.min()), 3) if finite.size else None,
        "control_ticks": result.ticks,
        "late_ticks": result.late_ticks,
        "late_tick_fraction": round(result.late_ticks / max(result.ticks, 1), 5),
        "safety_interventions": result.interventions,
        "mission_duration_s": round(result.duration_s, 2),
        **extra,
        "vehicles": [vehicle_summary(v, result) for v in vehicles],
    }
    write_text_atomically(path, json.dumps(summary, indent=2) + "\n")
    return summary


def plot_trajectories(path: Path, recorder: FlightRecorder, targets: np.ndarray, names: list[str]) -> None:
    """A 3D view and a top view of every vehicle's estimated (solid) and true (dotted) path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not recorder.est:
        return
    est = np.stack(recorder.est)  # (T, N, 3)
    truth = np.stack(recorder.truth)
    fig = plt.figure(figsize=(12, 5.5))
    ax3d = fig.add_subplot(1, 2, 1, projection="3d")
    top = fig.add_subplot(1, 2, 2)
    for i, name in enumerate(names):
        keep = np.abs(est[:, i, 0]) < 1e3
        color = f"C{i % 10}"
        ax3d.plot(est[keep, i, 1], est[keep, i, 0], -est[keep, i, 2], color=color, label=name)
        top.plot(est[keep, i, 1], est[keep, i, 0], color=color, label=f"{name} estimate")
        if np.isfinite(truth[:, i, 0]).any():
            top.plot(truth[:, i, 1], truth[:, i, 0], color=color, linestyle=":", linewidth=1)
        ax3d.scatter(targets[i, 1], targets[i, 0], -targets[i, 2], color=color, marker="x", s=60)
        top.scatter(targets[i, 1], targets[i, 0], color=color, marker="x", s=60)
    ax3d.set_xlabel("east m")
    ax3d.set_ylabel("north m")
    ax3d.set_zlabel("altitude m")
    ax3d.set_title("trajectories (x = target)")
    top.set_xlabel("east m")
    top.set_ylabel("north m")
    top.set_aspect("equal", adjustable="datalim")
    top.set_title("top view (solid: EKF estimate, dotted: truth)")
    top.legend(fontsize=7, loc="best")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
