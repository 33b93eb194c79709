"""Mission time: wall time scaled by the SITL speedup, so rates and timeouts mean vehicle seconds.

A fleet run at speedup K lives K times faster than the wall clock; the GCS heartbeat (1 Hz), the
control rate and every timeout are set in the vehicles' seconds, so they keep their meaning.
"""

import threading
import time


class MissionClock:
    """Monotonic mission seconds since construction, ``speedup`` times the wall clock."""

    def __init__(self, speedup: float = 1.0) -> None:
        if speedup <= 0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.speedup = speedup
        self._start = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._start) * self.speedup

    def wall_seconds(self, mission_seconds: float) -> float:
        return mission_seconds / self.speedup

    def sleep(self, mission_seconds: float) -> None:
        if mission_seconds > 0:
            time.sleep(mission_seconds / self.speedup)

    def sleep_until(self, mission_time: float) -> None:
        self.sleep(mission_time - self.now())

    def wait(self, event: threading.Event, mission_seconds: float) -> bool:
        """Wait for ``event`` at most ``mission_seconds``; True when it was set."""
        return event.wait(max(0.0, mission_seconds) / self.speedup)
