"""How a mission ended, as an exit code that says which kind of failure happened.

When several kinds happened, the most serious one wins: a separation violation, then a geofence
violation, then a vehicle that failed (link lost, command refused, never connected), then a vehicle
that was healthy but did not reach its target in time. Ctrl-C lands every vehicle and exits 130.
"""

import enum


class ExitCode(enum.IntEnum):
    SUCCESS = 0
    USER_ERROR = 2  # bad mission file or flags; nothing flew
    TARGET_NOT_REACHED = 3
    SEPARATION_VIOLATION = 4
    GEOFENCE_VIOLATION = 5
    VEHICLE_FAILED = 6
    INTERRUPTED = 130


def mission_exit_code(
    *, separation_violation: bool, geofence_violation: bool, vehicle_failed: bool, all_reached: bool
) -> ExitCode:
    if separation_violation:
        return ExitCode.SEPARATION_VIOLATION
    if geofence_violation:
        return ExitCode.GEOFENCE_VIOLATION
    if vehicle_failed:
        return ExitCode.VEHICLE_FAILED
    if not all_reached:
        return ExitCode.TARGET_NOT_REACHED
    return ExitCode.SUCCESS
