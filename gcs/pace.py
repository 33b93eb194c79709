"""How fast a vehicle's clock runs against mission time.

A vehicle stamps its IMU messages with its own clock (``time_usec`` / ``time_boot_ms``). Over a
flight, vehicle seconds per mission second should be 1: a real vehicle keeps real time, and a SITL
fleet at speedup K keeps K times wall time, as the mission clock does. A SITL that cannot keep up
with its speedup on a loaded machine runs below 1; the mission's rates and delays then mean less
than they say, and a run should be repeated at a lower speedup.
"""

MIN_SPAN_S = 2.0  # mission seconds of samples before a pace is reported
JUMP_BACK_S = 1.0  # a vehicle clock this far behind its last sample was reset (reboot, fleet reset)
SLOW_PACE = 0.9  # below this the GCS warns that the vehicle fell behind


class VehiclePace:
    """Vehicle seconds per mission second since the first sample (or since the vehicle's clock
    jumped back by more than ``JUMP_BACK_S``, e.g. after a reboot or a fleet reset; a sample a
    little older than the last, from another message's clock, is left out)."""

    def __init__(self) -> None:
        self._first: tuple[float, float] | None = None
        self._last: tuple[float, float] | None = None

    def record(self, vehicle_s: float, mission_s: float) -> None:
        if self._last is not None and vehicle_s < self._last[0]:
            if vehicle_s > self._last[0] - JUMP_BACK_S:
                return
            self._first = None
        if self._first is None:
            self._first = (vehicle_s, mission_s)
        self._last = (vehicle_s, mission_s)

    @property
    def ratio(self) -> float | None:
        if self._first is None or self._last is None:
            return None
        mission_span = self._last[1] - self._first[1]
        if mission_span < MIN_SPAN_S:
            return None
        return (self._last[0] - self._first[0]) / mission_span
