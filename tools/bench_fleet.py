"""Real-time factor of fdm.Fleet against a bare JSBSim loop over the same vehicles (issue 4).

For N = 1, 3, 5, 10 vehicles at the default rates (fdm/data/fleet.yaml: physics 200 Hz with the
autopilot inside JSBSim's FCS, telemetry 20 Hz with contacts, crash rules and GPS fixes, control
10 Hz), it flies ``--seconds`` of simulated time twice:

- fleet: ``Fleet.step`` with attitude + climb-rate setpoints every control period (what training
  and the SITL endpoint do), sensors and collision checks on;
- bare:  the same JSBSim models (same XML, same autopilot, same initial state and commands) stepped
  by a plain ``for tick: for vehicle: fdm.run()`` loop -- the physical limit of this design.

The process is pinned to one core and timed in CPU seconds (``time.process_time``), so other
programs on a shared machine do not count; each case is measured ``--repeats`` times,
interleaved, and the best is kept. The ratio fleet/bare is the share of JSBSim's speed the fleet
keeps (target >= 0.6); the real-time factor is simulated seconds per CPU second of one core
(target >= 50 for N = 3).

    python tools/bench_fleet.py            # a table
    python tools/bench_fleet.py --json     # one JSON object
"""

import argparse
import json
import os
import time

import numpy as np

from fdm import Fleet
from fdm.autopilot import VerticalMode
from fdm.config import default_fleet_config

SIZES = (1, 3, 5, 10)
CRUISE_ALT_M = 1.0


class _Setpoints:
    """Attitude + climb-rate setpoints (the fields of uavnav.backend.AttitudeSetpoints)."""

    def __init__(self, n: int, pitch_rad: float, climb_m_s: float) -> None:
        self.roll_rad = np.zeros(n)
        self.pitch_rad = np.full(n, pitch_rad)
        self.yaw_rate_rad_s = np.full(n, 0.2)
        self.climb_rate_m_s = np.full(n, climb_m_s)


def _spawn(n: int) -> np.ndarray:
    return np.array([[2.0 * (i % 4), 2.0 * (i // 4), -CRUISE_ALT_M] for i in range(n)])


def time_fleet(n: int, seconds: float) -> float:
    fleet = Fleet(n)
    fleet.reset(_spawn(n), np.zeros(n), seed=0)
    setpoints = _Setpoints(n, pitch_rad=-0.05, climb_m_s=0.0)
    steps = round(seconds / fleet.control_period_s)
    start = time.process_time()
    for _ in range(steps):
        fleet.step(setpoints)
    return time.process_time() - start


def time_bare(n: int, seconds: float) -> float:
    """The same vehicles in the same state and mode as the fleet's, stepped by JSBSim alone."""
    fleet = Fleet(n)
    fleet.reset(_spawn(n), np.zeros(n), seed=0)
    fdms = []
    for vehicle in fleet.vehicles:
        fdm = vehicle.fdm
        fdm["ap/roll-cmd-rad"] = 0.0
        fdm["ap/pitch-cmd-rad"] = -0.05
        fdm["ap/yaw-rate-cmd-rps"] = 0.2
        fdm["ap/vertical-mode"] = VerticalMode.CLIMB_RATE
        fdm["ap/climb-rate-cmd-mps"] = 0.0
        fdm["ap/integrator-reset"] = 0
        fdms.append(fdm)
    runs = [fdm.run for fdm in fdms]
    ticks = round(seconds / fleet.physics_dt_s)
    start = time.process_time()
    for _ in range(ticks):
        for run in runs:
            run()
    return time.process_time() - start


def bench(seconds: float, repeats: int) -> dict[str, float]:
    rates = default_fleet_config()
    result: dict[str, float] = {
        "seconds_simulated": seconds,
        "repeats": repeats,
        "physics_hz": rates.physics_hz,
        "telemetry_hz": rates.telemetry_hz,
        "control_hz": rates.control_hz,
    }
    for n in SIZES:
        fleet_best, bare_best = np.inf, np.inf
        for _ in range(repeats):
            fleet_best = min(fleet_best, time_fleet(n, seconds))
            bare_best = min(bare_best, time_bare(n, seconds))
        result[f"realtime_factor_n{n}"] = seconds / fleet_best
        result[f"bare_jsbsim_realtime_factor_n{n}"] = seconds / bare_best
        result[f"ratio_to_bare_jsbsim_n{n}"] = bare_best / fleet_best
        result[f"fleet_us_per_vehicle_tick_n{n}"] = fleet_best / (n * seconds * rates.physics_hz) * 1e6
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run (default 10)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved runs, best kept (default 3)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    result = bench(args.seconds, args.repeats)
    if args.json:
        print(json.dumps(result))
        return
    print(f"{'N':>3} {'fleet x realtime':>17} {'bare JSBSim x realtime':>23} {'fleet / bare':>13}")
    for n in SIZES:
        fleet, bare = result[f"realtime_factor_n{n}"], result[f"bare_jsbsim_realtime_factor_n{n}"]
        print(f"{n:>3} {fleet:>17.1f} {bare:>23.1f} {result[f'ratio_to_bare_jsbsim_n{n}']:>13.2f}")


if __name__ == "__main__":
    main()
