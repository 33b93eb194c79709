"""Fly one mission end to end: check it, start the local SITL if asked, fly, leave the record.

Everything that can refuse the mission (the file, the policy fit, signing keys) runs before any
link opens. The run directory gets one .tlog per vehicle, flight.csv, summary.json,
trajectory.png and, with a local fleet, sitl.log.
"""

import contextlib
import dataclasses
import datetime
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from gcs.clock import MissionClock
from gcs.display import LiveTable
from gcs.ekf import EkfNoise
from gcs.link import read_signing_key
from gcs.local_sitl import LocalSitl, LocalSitlError
from gcs.mission import SITL, LinkBackend, MissionConfig, Personality, SitlConfig
from gcs.orchestrator import FlightTick, Orchestrator
from gcs.outcome import ExitCode
from gcs.policy_choice import ChosenPolicy, choose_policy
from gcs.run_record import FlightRecorder, plot_trajectories, write_summary
from gcs.vehicle import Vehicle
from uavnav.errors import UserError

UrlFilter = Callable[[int, str], str]


def default_run_dir() -> Path:
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"gcs-{stamp}"


def _signing_key(path: str | None, source: str, key: str) -> bytes | None:
    """The key from ``path``, which is relative to the mission file when it is not absolute."""
    if path is None:
        return None
    if not Path(path).is_absolute() and (Path(source).parent / path).is_file():
        path = str(Path(source).parent / path)
    try:
        return read_signing_key(path)
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{source}: key '{key}': cannot read signing key {path} ({exc})") from None


def fly_mission(
    mission: MissionConfig,
    source: str,
    out_dir: Path,
    *,
    force_sitl: bool = False,
    speedup: float | None = None,
    personality: Personality | None = None,
    policy: ChosenPolicy | None = None,
    url_filter: UrlFilter | None = None,
    on_tick: Callable[[FlightTick], None] | None = None,
    show_table: bool = True,
) -> tuple[ExitCode, dict]:
    """Fly ``mission``; returns the exit code and the summary written to ``out_dir``.

    ``url_filter`` rewrites each vehicle's URL (a proxy in between) and ``on_tick`` sees every
    control tick after the recorder; both exist for tests and tools."""
    chosen = policy or choose_policy(mission, source)
    keys = [
        _signing_key(v.signing_key or mission.signing_key, source, f"vehicles[{i}].signing_key")
        for i, v in enumerate(mission.vehicles)
    ]
    sitl_config = mission.sitl or SitlConfig()
    if personality is not None:
        sitl_config = dataclasses.replace(sitl_config, personality=personality)
    if speedup is not None:
        sitl_config = dataclasses.replace(sitl_config, speedup=speedup)
    sitl_indices = [i for i, v in enumerate(mission.vehicles) if force_sitl or v.connection == SITL]
    urls = {i: v.connection for i, v in enumerate(mission.vehicles)}
    system_ids = {i: v.system_id for i, v in enumerate(mission.vehicles)}
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out_dir}: cannot create the run directory ({exc.strerror})") from None
    fleet: LocalSitl | None = None
    try:
        if sitl_indices:
            fleet = _start_fleet(mission, sitl_indices, sitl_config, out_dir, source)
            for i, endpoint in zip(sitl_indices, fleet.wait_ready(60.0), strict=True):
                mavsdk_backend = mission.vehicles[i].backend is LinkBackend.MAVSDK
                urls[i] = endpoint.mavsdk_url if mavsdk_backend and endpoint.mavsdk_url else endpoint.url
                system_ids[i] = endpoint.system_id
        # an explicit --speedup also applies to vehicles started elsewhere (an external SITL)
        run_speedup = speedup if speedup is not None else (sitl_config.speedup if sitl_indices else 1.0)
        clock = MissionClock(run_speedup)
        vehicles = [
            Vehicle(
                i,
                v.name,
                url_filter(i, urls[i]) if url_filter else urls[i],
                system_ids[i],
                mission.target_ned(i),
                clock,
                mission.geo_origin,
                mission.timeouts,
                out_dir,
                keys[i],
                v.backend,
                EkfNoise(gps_latency_s=mission.ekf.gps_latency_s),
            )
            for i, v in enumerate(mission.vehicles)
        ]
        names = [v.name for v in mission.vehicles]
        recorder = FlightRecorder(out_dir, mission.targets_ned())
        orchestrator = Orchestrator(
            mission,
            vehicles,
            chosen.model.policy,
            chosen.model.safety,
            chosen.params,
            clock,
            on_tick=recorder if on_tick is None else _both(recorder, on_tick),
            on_display=LiveTable(sys.stderr) if show_table else None,
            ticks_per_action=chosen.ticks_per_action,
            safety_distance_m=chosen.trained_safety_distance_m,
            observe_previous_action=chosen.previous_action,
        )
        try:
            result = orchestrator.run()
        finally:
            recorder.close()
        with _interrupts_ignored():  # the flight is over: let its record be written whole
            summary = write_summary(
                out_dir / "summary.json",
                vehicles,
                result,
                {
                    "mission": source,
                    "policy": chosen.name,
                    "policy_algorithm": chosen.algorithm,
                    "safety_layer": orchestrator.safety is not None,
                    "control_hz": mission.control_hz,
                    "speedup": run_speedup,
                    "sitl_personality": sitl_config.personality.value if sitl_indices else None,
                },
            )
            plot_trajectories(out_dir / "trajectory.png", recorder, mission.targets_ned(), names)
        return result.exit_code, summary
    except LocalSitlError as exc:
        raise UserError(str(exc)) from None
    finally:
        if fleet is not None:
            fleet.stop()


@contextlib.contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """Ctrl-C and SIGTERM do nothing inside: the vehicles have already landed or hover, and a
    half-written record (no summary, no plot) would lose the flight. Main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, signal.SIG_IGN)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _both(first: Callable[[FlightTick], None], second: Callable[[FlightTick], None]):
    def call(tick: FlightTick) -> None:
        first(tick)
        second(tick)

    return call


def _start_fleet(
    mission: MissionConfig, indices: list[int], config: SitlConfig, out_dir: Path, source: str
) -> LocalSitl:
    key_files = {mission.vehicles[i].signing_key or mission.signing_key for i in indices}
    if len(key_files) > 1:
        raise UserError(
            f"{source}: key 'signing_key': the local SITL fleet has one signing key, "
            f"the mission gives its vehicles {len(key_files)} different ones"
        )
    spawns = [mission.vehicles[i].spawn_ned_m for i in indices]
    spawn_ne = None if any(s is None for s in spawns) else np.array(spawns, dtype=float)
    o = mission.origin
    return LocalSitl(
        len(indices),
        personality=config.personality.value,
        speedup=config.speedup,
        home=(o.lat, o.lon, o.alt),
        seed=config.seed,
        spawn_ne_m=spawn_ne,
        log_path=out_dir / "sitl.log",
        endpoint=config.endpoint,
        signing_key_file=key_files.pop(),
    )
