"""``uavnav sitl``: run a simulated fleet, one MAVLink endpoint per JSBSim quadcopter"""

import argparse
import math
import signal
import sys
from pathlib import Path

from uavnav.errors import UserError

NAME = "sitl"
SUMMARY = "run a simulated fleet, one MAVLink endpoint per JSBSim quadcopter"
DESCRIPTION = """\
Start N simulated quadcopters, each behind its own MAVLink endpoint with system id i+1, print one
line per vehicle (system id and the connection URL a GCS uses), and run until Ctrl-C or SIGTERM.

Default endpoints mirror the real SITLs:
  ardupilot  vehicle i listens on TCP 5760+10*i      (GCS: tcp:127.0.0.1:5760)
  px4        vehicle i sends to UDP 14540+i          (GCS: udpin:0.0.0.0:14540, MAVSDK udpin://0.0.0.0:14540)
--endpoint gives vehicle 0's side as tcp:HOST:PORT, udpout:HOST:PORT or udpin:HOST:PORT; vehicle i
adds i*--port-stride to the port.

--lockstep: the simulation advances only when the clients of all vehicles ask for the next step
(COMMAND_LONG 31010, param1 = step number, param2 = physics ticks); see docs/sitl.md.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--vehicles", type=int, default=1, metavar="N", help="number of vehicles, 1..250 (default 1)"
    )
    parser.add_argument(
        "--personality",
        choices=("ardupilot", "px4"),
        default="ardupilot",
        help="autopilot conventions: modes, thrust meaning, parameters, failsafes (default ardupilot)",
    )
    parser.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="K",
        help="simulated seconds per wall second, > 0 (default 1)",
    )
    parser.add_argument(
        "--home",
        metavar="LAT,LON,ALT",
        help="fleet home: latitude and longitude in degrees, altitude in metres above sea level "
        "(default 47.397742,8.545594,488)",
    )
    parser.add_argument(
        "--spawn",
        type=Path,
        metavar="FILE",
        help="YAML list of one [north_m, east_m(, yaw_deg)] per vehicle, metres from home, "
        "at least 1 m apart (default: a 3 m grid around home)",
    )
    parser.add_argument(
        "--signing-key",
        type=Path,
        metavar="FILE",
        help="MAVLink2 signing key file: 64 hex digits or a passphrase; unsigned, wrongly "
        "signed and replayed frames are then dropped (default: no signing, everything accepted)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of sensor noise and turbulence, >= 0 (default 0)"
    )
    parser.add_argument("--lockstep", action="store_true", help="advance only on client step requests")
    parser.add_argument("--endpoint", metavar="SPEC", help="vehicle 0's connection string (see above)")
    parser.add_argument(
        "--port-stride",
        type=int,
        metavar="K",
        help="port offset between vehicles, >= 0 (default 10 for ardupilot, 1 for px4)",
    )


def _parse_home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise UserError(f"--home {text!r}: expected LAT,LON,ALT (three numbers)") from None
    if not (-90 < lat < 90 and -180 <= lon <= 180 and -1000 <= alt <= 20000):
        raise UserError(
            f"--home {text!r}: expected latitude in (-90, 90) (no poles: east is undefined there), "
            "longitude in [-180, 180] and altitude in [-1000, 20000] m"
        )
    return lat, lon, alt


def run(args: argparse.Namespace) -> int:
    previous = signal.signal(signal.SIGTERM, _interrupt)  # SIGTERM while starting: stop like Ctrl-C
    try:
        return _run(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _run(args: argparse.Namespace) -> int:
    from fdm.errors import FdmConfigError
    from fdm.sitl.server import SitlConfig, SitlFleet
    from fdm.sitl.signing import load_key
    from fdm.sitl.transport import EndpointSpec

    if args.seed < 0:
        raise UserError(f"--seed {args.seed}: expected an integer >= 0")
    if args.port_stride is not None and args.port_stride < 0:
        raise UserError(f"--port-stride {args.port_stride}: expected an integer >= 0")
    if not 1 <= args.vehicles <= 250:
        raise UserError(f"--vehicles {args.vehicles}: expected 1..250 (system ids 1..250)")
    if not (args.speedup > 0 and math.isfinite(args.speedup)):
        raise UserError(f"--speedup {args.speedup}: expected a number > 0")
    home = _parse_home(args.home) if args.home else None
    try:
        if args.endpoint:
            EndpointSpec.parse(args.endpoint)
        key = load_key(args.signing_key) if args.signing_key else None
        config = SitlConfig(
            num_vehicles=args.vehicles,
            personality=args.personality,
            speedup=args.speedup,
            home=home,
            spawn_file=args.spawn,
            signing_key=key,
            seed=args.seed,
            lockstep=args.lockstep,
            endpoint=args.endpoint,
            port_stride=args.port_stride,
        )
        sitl = SitlFleet(config)
    except (FdmConfigError, ValueError) as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise UserError(
            f"cannot open {exc}; is another SITL or program using the port? "
            "(--endpoint and --port-stride choose other ports)"
        ) from None
    for endpoint in sitl.endpoints:
        print(endpoint.line(), flush=True)
    mode = "lockstep" if args.lockstep else f"speedup {args.speedup:g}"
    print(
        f"uavnav sitl: {args.vehicles} {args.personality} vehicle(s), {mode}; Ctrl-C to stop", file=sys.stderr
    )

    def stop(signum: int, frame: object) -> None:
        sitl.request_stop()

    signal.signal(signal.SIGTERM, stop)
    try:
        sitl.run()
    except KeyboardInterrupt:
        pass
    finally:
        report = sitl.link_report()
        sitl.stop()
    for line in report:
        print(f"uavnav sitl: {line}", file=sys.stderr)
    print("uavnav sitl: stopped", file=sys.stderr)
    return 0
