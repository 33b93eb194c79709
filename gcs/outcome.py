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


EXIT_CODE_HELP = """\
exit codes:
  0    every vehicle reached its target, no separation or geofence violation
  2    bad mission file or flags (nothing flew)
  3    a healthy vehicle did not reach its target within timeouts.reach_s
  4    two vehicles came closer than min_separation_m
  5    a vehicle left the geofence (it was landed)
  6    a vehicle failed: never connected, refused a command, or lost its link
  130  interrupted (Ctrl-C): every vehicle was told to land
  when several kinds happen, the first of 4, 5, 6, 3 wins
"""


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
