"""Draw the autopilot tuning figure of docs/fdm.md and a scripted 3-UAV episode (flight plots).

    python tools/plot_fdm_tuning.py --out docs

Writes ``fdm_tuning.png`` (take-off and hover at 1 m, a 10 deg pitch step, yaw-rate steps, a
30 deg upset at 2 m) and ``fdm_scripted_*.png`` (uavnav.flight_plots of one fleet-n3-scripted
episode, seed 0), and prints the figures the tests check.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fdm import Fleet
from uavnav.commands.fleet_backends import make_inprocess_fleet
from uavnav.envs.fleet import FleetEnv, FleetEnvConfig
from uavnav.flight_log import FlightLogWriter
from uavnav.flight_plots import plot_flight_log
from uavnav.scripted import ScriptedHeadingPolicy


def _sample(fleet: Fleet, seconds: float, *props: str) -> tuple[np.ndarray, ...]:
    fdm = fleet.vehicles[0].fdm
    rows = []
    for _ in range(round(seconds / fleet.physics_dt_s)):
        fleet.advance(1)
        rows.append([fleet.time_s, *(fdm[p] for p in props)])
    return tuple(np.array(rows).T)


def hover(ax: plt.Axes) -> None:
    fleet = Fleet(1)
    fleet.reset(np.zeros((1, 3)), np.zeros(1), seed=1)
    fleet.vehicles[0].autopilot.takeoff(1.0)
    t, h = _sample(fleet, 9.0, "position/h-agl-ft")
    alt = h * 0.3048
    rms = np.sqrt(np.mean((alt[t > 4.0] - 1.0) ** 2))
    ax.plot(t, alt, label="altitude (CG)")
    ax.axhline(1.0, ls="--", color="k", lw=1, label="target 1.0 m")
    ax.set(title=f"take-off, hover: RMS error {100 * rms:.2f} cm after 4 s", xlabel="time (s)", ylabel="m")
    ax.legend()
    print(f"hover RMS after 4 s: {rms:.4f} m")


def pitch_step(ax: plt.Axes) -> None:
    fleet = Fleet(1)
    fleet.reset(np.array([[0.0, 0.0, -1.0]]), np.zeros(1), seed=1)
    fleet.advance(400)
    start = fleet.time_s
    step = np.radians(10.0)
    fleet.vehicles[0].autopilot.set_attitude_target(0.0, step, 0.0, climb_rate_m_s=0.0)
    t, theta = _sample(fleet, 1.0, "attitude/theta-rad")
    t -= start
    rise = t[np.argmax(theta >= 0.9 * step)] - t[np.argmax(theta >= 0.1 * step)]
    overshoot = max(0.0, (theta.max() - step) / step)
    ax.plot(t, np.degrees(theta), label="pitch")
    ax.step([0, 0, t[-1]], [0, 10, 10], where="post", ls="--", color="k", lw=1, label="setpoint")
    ax.set(
        title=f"10 deg pitch step: rise {1000 * rise:.0f} ms, overshoot {100 * overshoot:.1f} %",
        xlabel="time (s)",
        ylabel="deg",
    )
    ax.legend()
    print(f"pitch step rise time (10-90 %): {rise:.3f} s, overshoot {100 * overshoot:.1f} %")


def yaw_steps(ax: plt.Axes) -> None:
    fleet = Fleet(1)
    fleet.reset(np.array([[0.0, 0.0, -1.0]]), np.zeros(1), seed=1)
    ap = fleet.vehicles[0].autopilot
    times, rates, commands = [], [], []
    for command in (1.0, -0.5, 0.0):
        ap.set_attitude_target(0.0, 0.0, command, climb_rate_m_s=0.0)
        t, r = _sample(fleet, 1.5, "velocities/r-rad_sec")
        times.append(t)
        rates.append(r)
        commands.append(np.full_like(t, command))
    ax.plot(np.concatenate(times), np.concatenate(rates), label="yaw rate r")
    ax.plot(np.concatenate(times), np.concatenate(commands), "--", color="k", lw=1, label="setpoint")
    ax.set(title="yaw-rate steps", xlabel="time (s)", ylabel="rad/s")
    ax.legend()


def upset(ax: plt.Axes) -> None:
    fleet = Fleet(1)
    fleet.reset(
        np.array([[0.0, 0.0, -2.0]]), np.zeros(1), seed=1, spawn_roll_pitch_rad=np.array([[0.5236, 0.0]])
    )
    t, phi, h = _sample(fleet, 2.0, "attitude/phi-rad", "position/h-agl-ft")
    ax.plot(t, np.degrees(phi), label="roll (deg)")
    ax.plot(t, h * 0.3048 * 10, label="altitude (dm)")
    ax.set(title=f"30 deg upset at 2 m: lowest altitude {min(h) * 0.3048:.2f} m", xlabel="time (s)")
    ax.legend()
    print(
        f"upset recovery: lowest altitude {min(h) * 0.3048:.3f} m, final roll {np.degrees(phi[-1]):.2f} deg"
    )


def scripted_episode(out: Path) -> list[Path]:
    config = FleetEnvConfig(num_agents=3)
    env = FleetEnv(config, make_inprocess_fleet(config))
    policy = ScriptedHeadingPolicy(env.spec)
    log_dir = out / "fdm_scripted_log"
    with FlightLogWriter(log_dir) as log:
        env.record_to(log)
        obs = env.reset(0)
        for _ in range(config.episode_length):
            result = env.step(policy.act(obs))
            obs = result.obs
    paths = plot_flight_log(log_dir, out)
    renamed = [p.rename(p.with_name(p.name.replace("flight_", "fdm_scripted_"))) for p in paths]
    (log_dir / "flight.csv").unlink()
    log_dir.rmdir()
    print(f"scripted episode: all reached at the end = {bool(result.reached.all())}")
    return renamed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    hover(axes[0, 0])
    pitch_step(axes[0, 1])
    yaw_steps(axes[1, 0])
    upset(axes[1, 1])
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    fig.suptitle("uavnav autopilot on the JSBSim Mavic model (200 Hz, fdm/data/autopilot.yaml)")
    fig.tight_layout()
    fig.savefig(args.out / "fdm_tuning.png", dpi=100)
    print(args.out / "fdm_tuning.png")
    for path in scripted_episode(args.out):
        print(path)


if __name__ == "__main__":
    main()
