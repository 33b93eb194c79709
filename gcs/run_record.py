"""The run directory a mission leaves: flight CSVs, summary.json, trajectory PNG (the .tlogs come
from the links). Written so a person can read what happened without the GCS; ``uavnav plot DIR``
draws the flight log's own figures.
"""

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs.guard import GUARD_CAUSES
from gcs.orchestrator import FlightTick, MissionResult
from gcs.vehicle import Vehicle
from uavnav.atomic import write_text_atomically
from uavnav.backend import AttitudeSetpoints
from uavnav.flight_log import FLIGHT_CSV, FlightLogWriter

TRUTH_CSV = "flight_truth.csv"


class FlightRecorder:
    """Streams every control tick to flight.csv (EKF estimates, the setpoints sent, targets) and
    flight_truth.csv (SIM_STATE truth), both in the :mod:`uavnav.flight_log` format, and keeps
    the positions for the trajectory plot."""

    def __init__(self, out_dir: Path, targets_ned: np.ndarray) -> None:
        self.targets_ned = targets_ned
        self._estimate = FlightLogWriter(out_dir / FLIGHT_CSV)
        self._truth = FlightLogWriter(out_dir / TRUTH_CSV)
        self.est: list[np.ndarray] = []
        self.truth: list[np.ndarray] = []

    def __call__(self, tick: FlightTick) -> None:
        self.est.append(tick.est_pos_ned.copy())
        self.truth.append(tick.true_pos_ned.copy())
        sp = tick.setpoints
        self._estimate.write(
            tick.time_s,
            tick.est_pos_ned,
            vel_ned=tick.est_vel_ned,
            euler_rad=tick.euler_rad,
            rates_body=tick.rates_body,
            setpoints=AttitudeSetpoints(sp[:, 0], sp[:, 1], sp[:, 2], sp[:, 3]),
            targets_ned=self.targets_ned,
            reached=tick.reached,
        )
        if np.isfinite(tick.true_pos_ned).any():
            self._truth.write(
                tick.time_s,
                tick.true_pos_ned,
                vel_ned=tick.true_vel_ned,
                euler_rad=tick.true_euler_rad,
                targets_ned=self.targets_ned,
                reached=tick.reached,
            )

    def close(self) -> None:
        self._estimate.close()
        self._truth.close()


def _finite_or_none(value: float, digits: int) -> float | None:
    return round(value, digits) if math.isfinite(value) else None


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
    pace = vehicle.estimator.pace.ratio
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
        "acks_presumed": vehicle.link.counters.acks_presumed,
        "guard_holds": dict(vehicle.guard_holds),  # gcs.guard: times its brake took over, by cause
        "link_quality": _finite_or_none(vehicle.link.counters.quality, 3),
        "link_rtt_ms": _finite_or_none(vehicle.link.rtt_s * 1000, 1),  # mission ms, TIMESYNC median
        "stream_fallbacks": vehicle.stream_fallbacks,
        "vehicle_clock_pace": None if pace is None else round(pace, 3),  # gcs.pace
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
        "guard_holds": {cause: sum(v.guard_holds[cause] for v in vehicles) for cause in GUARD_CAUSES},
        "non_finite_actions": result.non_finite_actions,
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
