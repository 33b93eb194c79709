"""Figures of a flight log (``uavnav plot RUN/flight.csv``): trajectories, attitude, altitude.

:func:`plot_flight_log` writes four PNGs into ``out_dir``: the 3D trajectories with targets, the
same seen from above (north up, east right), roll and pitch against their setpoints plus the yaw
rate against its setpoint, and altitude over time. Columns a log does not know (NaN) are skipped.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from uavnav.flight_log import FlightLog, read_flight_log


def _known(values: np.ndarray) -> bool:
    return bool(np.any(np.isfinite(values)))


def _yaw_rate(v: dict[str, np.ndarray]) -> np.ndarray:
    """Euler yaw rate from body rates: psi' = (q sin(phi) + r cos(phi)) / cos(theta)."""
    return (v["q_rad_s"] * np.sin(v["roll_rad"]) + v["r_rad_s"] * np.cos(v["roll_rad"])) / np.cos(
        v["pitch_rad"]
    )


def plot_trajectories_3d(log: FlightLog, path: Path) -> Path:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for i in log.vehicles:
        v = log.for_vehicle(i)
        (line,) = ax.plot(v["east_m"], v["north_m"], -v["down_m"], label=f"uav_{i}")
        ax.scatter(v["east_m"][:1], v["north_m"][:1], -v["down_m"][:1], color=line.get_color(), marker="o")
        if _known(v["target_north_m"]):
            last = np.flatnonzero(np.isfinite(v["target_north_m"]))[-1]
            ax.scatter(
                v["target_east_m"][last], v["target_north_m"][last], -v["target_down_m"][last],
                color=line.get_color(), marker="*", s=120,
            )  # fmt: skip
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_zlabel("altitude (m)")
    ax.set_title("trajectories (o start, * target)")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_top_view(log: FlightLog, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 6))
    for i in log.vehicles:
        v = log.for_vehicle(i)
        (line,) = ax.plot(v["east_m"], v["north_m"], label=f"uav_{i}")
        ax.plot(v["east_m"][:1], v["north_m"][:1], "o", color=line.get_color())
        if _known(v["target_north_m"]):
            last = np.flatnonzero(np.isfinite(v["target_north_m"]))[-1]
            ax.plot(v["target_east_m"][last], v["target_north_m"][last], "*", ms=14, color=line.get_color())
        if _known(v["crashed"]) and np.nanmax(v["crashed"]) > 0:
            first = np.flatnonzero(v["crashed"] > 0)[0]
            ax.plot(v["east_m"][first], v["north_m"][first], "x", ms=12, color="k")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_title("top view (o start, * target, x crash)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_attitude(log: FlightLog, path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    panels = (
        ("roll (deg)", "roll_rad", "roll_sp_rad"),
        ("pitch (deg)", "pitch_rad", "pitch_sp_rad"),
        ("yaw rate (deg/s)", None, "yaw_rate_sp_rad_s"),
    )
    for ax, (label, actual, setpoint) in zip(axes, panels, strict=True):
        for i in log.vehicles:
            v = log.for_vehicle(i)
            value = _yaw_rate(v) if actual is None else v[actual]
            (line,) = ax.plot(v["time_s"], np.degrees(value), label=f"uav_{i}")
            if _known(v[setpoint]):
                ax.plot(v["time_s"], np.degrees(v[setpoint]), "--", color=line.get_color(), lw=1)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].set_title("attitude (solid) against setpoint (dashed)")
    axes[0].legend(ncol=4, fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_altitude(log: FlightLog, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(9, 4))
    for i in log.vehicles:
        v = log.for_vehicle(i)
        (line,) = ax.plot(v["time_s"], -v["down_m"], label=f"uav_{i}")
        if _known(v["target_down_m"]):
            ax.plot(v["time_s"], -v["target_down_m"], ":", color=line.get_color(), lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("altitude (m)")
    ax.grid(True, alpha=0.3)
    ax.set_title("altitude (dotted: target altitude)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_flight_log(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Read the flight log at ``path`` (file or directory) and write its figures into ``out_dir``."""
    log = read_flight_log(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectories_3d(log, out / "flight_3d.png"),
        plot_top_view(log, out / "flight_top.png"),
        plot_attitude(log, out / "flight_attitude.png"),
        plot_altitude(log, out / "flight_altitude.png"),
    ]
