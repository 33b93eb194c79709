"""Mission benchmark: fly a mission on a local SITL fleet, optionally through lossy, delayed links,
and print the issue-7 figures (reach, separation, EKF RMSE, late control ticks).

    python -m gcs.mission_bench --mission configs/missions/three-uav.yaml [--personality px4]
        [--speedup 1] [--loss 0.2 --delay-ms 100] [--port 25760] [--out DIR] [--json]

The delay is in vehicle time (divided by the speedup on the wall clock). Exit code: the mission's.
"""

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

from gcs.lossy_proxy import LossyLinks
from gcs.mission import Personality, SitlConfig, load_mission, local_sitl_endpoint
from gcs.mission_run import fly_mission


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gcs.mission_bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--mission", type=Path, required=True)
    parser.add_argument("--personality", choices=[p.value for p in Personality], default="ardupilot")
    parser.add_argument("--speedup", type=float, default=1.0)
    parser.add_argument("--loss", type=float, default=0.0, help="fraction of frames dropped, each way")
    parser.add_argument("--delay-ms", type=float, default=0.0, help="extra one-way delay, vehicle time")
    parser.add_argument("--port", type=int, default=None, help="vehicle 0's SITL port (default: the SITL's)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    personality = Personality(args.personality)
    endpoint = None
    if args.port is not None:
        endpoint = local_sitl_endpoint(personality, args.port)
    mission = load_mission(args.mission)
    sitl = SitlConfig(personality=personality, speedup=args.speedup, seed=args.seed, endpoint=endpoint)
    mission = dataclasses.replace(
        mission,
        sitl=sitl,
        vehicles=tuple(dataclasses.replace(v, connection="sitl") for v in mission.vehicles),
    )
    out = args.out or Path(tempfile.mkdtemp(prefix="gcs-bench-"))
    with LossyLinks(loss=args.loss, delay_s=args.delay_ms / 1000 / args.speedup, seed=args.seed) as links:
        code, summary = fly_mission(mission, str(args.mission), out, url_filter=links, show_table=False)
    vehicles = summary["vehicles"]
    figures = {
        "mission": str(args.mission),
        "personality": personality.value,
        "speedup": args.speedup,
        "loss": args.loss,
        "delay_ms": args.delay_ms,
        "exit_code": int(code),
        "all_reached": all(v["reached"] for v in vehicles),
        "max_distance_to_target_after_hover_m": max(
            (v["distance_to_target_after_hover_m"] or 0.0) for v in vehicles
        ),
        "min_separation_m": summary["min_separation_m"],
        "separation_violation": summary["separation_violation"],
        "max_ekf_horizontal_rmse_m": max((v["ekf_horizontal_rmse_m"] or 0.0) for v in vehicles),
        "late_tick_fraction": summary["late_tick_fraction"],
        "control_ticks": summary["control_ticks"],
        "max_time_to_target_s": max((v["time_to_target_s"] or 0.0) for v in vehicles),
        "guard_holds": summary["guard_holds"],
        "run_directory": str(out),
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:40s} {value}")
    return int(code)


if __name__ == "__main__":
    sys.exit(main())
