"""The same fleet policy in-process and through the full GCS loop, on the same episodes (issues 6, 7).

For each test episode the fleet world of the model's training config draws the spawn points and
targets (seed S, S+1, ...; every heading north, because a mission's vehicles spawn facing north).
The episode is flown twice:

- in-process: ``uavnav.envs.fleet.FleetEnv`` on ``fdm.Fleet`` (truth observations), the policy and
  its safety layer, for the world's episode length, with no action delay (a world trained with a
  random delay flies the reference episode without one);
- through the GCS: a mission with those spawn points and targets, flown by ``uavnav gcs``'s code
  path (``gcs.mission_run.fly_mission``) on a local SITL fleet with its default sensor noise, the
  EKF's estimates as observations, MAVLink on loopback, at ``--control-hz`` (a multiple of the
  policy's rate), with the world's reach radius, ``reach_s`` equal to the episode's duration and
  a geofence ``--fence-margin`` metres beyond the arena (the world has none; a vehicle outside it is
  landed, so the episode fails); ``--personality`` picks the SITL's autopilot conventions, and
  ``--loss``/``--delay-ms`` put every link behind a lossy, delayed loopback proxy
  (``gcs.lossy_proxy``; the delay is one way, in vehicle time).

An episode counts as a success when every vehicle came within the reach radius during the
episode's duration (the GCS then holds it there; in-process the policy keeps flying, so the
world's own end-of-episode success is also printed). Prints per-episode lines and, with
``--json``, one object of figures.

    python tools/gcs_loop_eval.py --model fleet-n3-safe-maddpg --episodes 30 --speedup 2 [--json]
        [--personality px4] [--loss 0.2 --delay-ms 100] [--policy-hz 10]
"""

import argparse
import collections
import dataclasses
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from fdm.config import default_fleet_config
from gcs.guard import GUARD_CAUSES
from gcs.lossy_proxy import LossyLinks
from gcs.mission import Personality, load_mission, local_sitl_endpoint
from gcs.mission_run import fly_mission
from uavnav.commands.fleet_backends import make_inprocess_fleet
from uavnav.envs.fleet import FleetEnv, FleetEnvConfig
from uavnav.policy import LoadedModel, load_model
from uavnav.training_config import WorldKind, world_config_from_mapping

ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}


class NorthFacingSpawns:
    """A FleetBackend wrapper: every vehicle spawns facing north; remembers the spawn points."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.spawn_ned = np.zeros((inner.num_vehicles, 3))

    def __getattr__(self, name: str) -> Any:  # num_vehicles, control_period_s, step
        return getattr(self._inner, name)

    def reset(self, spawn_ned: np.ndarray, yaw_rad: np.ndarray, seed: int) -> Any:
        self.spawn_ned = np.array(spawn_ned, dtype=float)
        return self._inner.reset(spawn_ned, np.zeros_like(yaw_rad), seed)


def fly_in_process(env: FleetEnv, model: LoadedModel, seed: int) -> tuple[np.ndarray, dict]:
    """One episode; returns the spawn points and the episode's figures."""
    obs = env.reset(seed=seed)
    spawn = env.backend.spawn_ned.copy()
    ever = np.zeros(env.num_agents, dtype=bool)
    collisions, reached = 0, np.zeros(env.num_agents, dtype=bool)
    for _ in range(env.episode_length):
        actions = model.policy.act(obs)
        if model.safety is not None:
            actions = model.safety.correct(obs, env.constraint_values(), actions).actions
        result = env.step(np.asarray(actions, dtype=np.float32))
        obs, reached = result.obs, result.reached[0]
        ever |= reached
        collisions += int(result.collisions[0])
    return spawn, {
        "all_reached": bool(ever.all()),
        "success_at_end": bool(reached.all()),
        "collisions": collisions,
    }


def mission_text(
    model_name: str,
    world: FleetEnvConfig,
    spawn: np.ndarray,
    targets: np.ndarray,
    hz: float,
    fence_margin_m: float,
    latency_compensation: bool,
    sitl_endpoint: str | None,
    policy_hz: float | None = None,
    guard: bool = True,
) -> str:
    vehicles = [
        {
            "name": f"uav{i + 1}",
            "system_id": i + 1,
            "connection": "sitl",
            "spawn_ned_m": [round(float(spawn[i, 0]), 4), round(float(spawn[i, 1]), 4)],
            "target": {"ned_m": [round(float(targets[i, 0]), 4), round(float(targets[i, 1]), 4)]},
        }
        for i in range(len(spawn))
    ]
    mission = {
        "origin": ORIGIN,
        "cruise_alt_m": world.cruise_alt_m,
        "policy": model_name,
        "control_hz": hz,
        "reach_radius_m": world.reach_radius_m,
        "min_separation_m": world.collision_distance_m,
        "end_action": "hover",
        "latency_compensation": latency_compensation,
        "ekf": {"gps_latency_s": default_fleet_config().sensors.gps_latency_s},  # the local SITL's
        "geofence": {"half_width_m": world.arena_half_m + fence_margin_m, "max_alt_m": 3.0},
        "timeouts": {"reach_s": world.episode_length / world.control_hz, "hover_s": 0.5},
        "vehicles": vehicles,
    }
    if policy_hz is not None:
        mission["policy_hz"] = policy_hz
    if not guard:
        mission["guard"] = {"enabled": False}
    if sitl_endpoint is not None:
        mission["sitl"] = {"endpoint": sitl_endpoint}
    return yaml.safe_dump(mission, sort_keys=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="fleet-n3-safe-maddpg", help="a shipped fleet model name")
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--speedup", type=float, default=2.0, help="SITL speedup of the GCS runs")
    parser.add_argument("--control-hz", type=float, default=10.0, help="the GCS control loop's rate")
    parser.add_argument(
        "--policy-hz",
        type=float,
        default=None,
        help="the missions' policy_hz: the rate the GCS runs the policy at (default: its training rate)",
    )
    parser.add_argument(
        "--fence-margin",
        type=float,
        default=1.0,
        help="the missions' geofence: this many metres beyond the arena (the world has no fence)",
    )
    parser.add_argument("--personality", choices=[p.value for p in Personality], default="ardupilot")
    parser.add_argument("--loss", type=float, default=0.0, help="fraction of frames dropped, each way")
    parser.add_argument("--delay-ms", type=float, default=0.0, help="extra one-way delay, vehicle time")
    parser.add_argument(
        "--no-latency-compensation",
        action="store_true",
        help="missions with latency_compensation: false (no lead of the policy's positions)",
    )
    parser.add_argument(
        "--no-guard", action="store_true", help="missions with guard: {enabled: false} (no last-resort brake)"
    )
    parser.add_argument("--port", type=int, default=None, help="vehicle 0's SITL port (default: the SITL's)")
    parser.add_argument("--out", type=Path, default=None, help="where the GCS run directories go")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    endpoint = None if args.port is None else local_sitl_endpoint(Personality(args.personality), args.port)
    model = load_model(args.model)
    stored = model.config
    world = world_config_from_mapping(WorldKind.FLEET, stored["env"], source=f"{args.model} (stored config)")
    world = dataclasses.replace(world, action_delay_steps=0, action_delay_jitter_steps=0)
    backend = NorthFacingSpawns(make_inprocess_fleet(world))
    env = FleetEnv(world, backend)
    out = args.out or Path(tempfile.mkdtemp(prefix="gcs-loop-eval-"))
    rows = []
    for episode in range(args.episodes):
        seed = args.seed + episode
        spawn, in_process = fly_in_process(env, model, seed)
        path = out / f"episode-{seed}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            mission_text(
                args.model,
                world,
                spawn,
                env.targets[0],
                args.control_hz,
                args.fence_margin,
                not args.no_latency_compensation,
                endpoint,
                args.policy_hz,
                not args.no_guard,
            )
        )
        mission = load_mission(path)
        with LossyLinks(loss=args.loss, delay_s=args.delay_ms / 1000 / args.speedup, seed=seed) as links:
            code, summary = fly_mission(
                mission,
                str(path),
                out / f"episode-{seed}",
                speedup=args.speedup,
                personality=Personality(args.personality),
                url_filter=links,
                show_table=False,
            )
        gcs = {
            "all_reached": all(v["reached"] for v in summary["vehicles"]),
            "exit_code": int(code),
            "min_separation_m": summary["min_separation_m"],
            "late_tick_fraction": summary["late_tick_fraction"],
            "guard_holds": summary["guard_holds"],
            "min_vehicle_clock_pace": min(
                (v["vehicle_clock_pace"] for v in summary["vehicles"] if v["vehicle_clock_pace"] is not None),
                default=None,
            ),
        }
        rows.append({"seed": seed, "in_process": in_process, "gcs": gcs})
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    in_rate = float(np.mean([r["in_process"]["all_reached"] for r in rows]))
    gcs_rate = float(np.mean([r["gcs"]["all_reached"] for r in rows]))
    figures = {
        "model": args.model,
        "episodes": args.episodes,
        "seed": args.seed,
        "speedup": args.speedup,
        "control_hz": args.control_hz,
        "policy_hz": args.policy_hz,
        "fence_margin_m": args.fence_margin,
        "personality": args.personality,
        "loss": args.loss,
        "delay_ms": args.delay_ms,
        "latency_compensation": not args.no_latency_compensation,
        "guard": not args.no_guard,
        "gcs_exit_code_counts": dict(
            sorted(collections.Counter(str(r["gcs"]["exit_code"]) for r in rows).items())
        ),
        "in_process_all_reached_rate": in_rate,
        "in_process_success_at_end_rate": float(np.mean([r["in_process"]["success_at_end"] for r in rows])),
        "in_process_collisions": int(sum(r["in_process"]["collisions"] for r in rows)),
        "gcs_all_reached_rate": gcs_rate,
        "difference_points": round(100.0 * (gcs_rate - in_rate), 1),
        "gcs_min_separation_m": min(r["gcs"]["min_separation_m"] for r in rows),
        "gcs_guard_holds": {
            cause: sum(r["gcs"]["guard_holds"][cause] for r in rows) for cause in GUARD_CAUSES
        },
        "gcs_max_late_tick_fraction": max(r["gcs"]["late_tick_fraction"] for r in rows),
        "gcs_min_vehicle_clock_pace": min(
            (
                r["gcs"]["min_vehicle_clock_pace"]
                for r in rows
                if r["gcs"]["min_vehicle_clock_pace"] is not None
            ),
            default=None,
        ),
        "run_directory": str(out),
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:34s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
