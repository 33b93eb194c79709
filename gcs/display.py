"""The live fleet table: phase (with "(guard)" while gcs.guard holds a vehicle), distance to
target, nearest neighbour, link quality and round-trip time per vehicle."""

import sys
from typing import TextIO

import numpy as np

from gcs.orchestrator import Orchestrator


def fleet_table(orchestrator: Orchestrator) -> str:
    vehicles = orchestrator.vehicles
    pos = np.array([v.last_estimate.pos_ned if v.last_estimate else np.full(3, np.nan) for v in vehicles])
    lines = [
        f"t={orchestrator.clock.now():7.1f} s  ticks={orchestrator.ticks} late={orchestrator.late_ticks}",
        f"{'vehicle':<10} {'phase':<16} {'to target m':>11} {'nearest m':>10} {'alt m':>6} {'link':>5} "
        f"{'rtt ms':>6}",
    ]
    for i, vehicle in enumerate(vehicles):
        distance = np.linalg.norm(pos[i, :2] - vehicle.target_ned[:2])
        others = np.delete(pos, i, axis=0)
        nearest = np.nanmin(np.linalg.norm(others - pos[i], axis=1)) if len(others) else np.nan
        quality = vehicle.link.counters.quality
        link = f"{quality:5.0%}" if np.isfinite(quality) else "  n/a"
        rtt_s = vehicle.link.rtt_s
        rtt = "   n/a" if not np.isfinite(rtt_s) else f"{rtt_s * 1000:6.{1 if rtt_s < 0.01 else 0}f}"
        phase = vehicle.phase.value + (" (guard)" if vehicle.guard_hold_ned is not None else "")
        lines.append(
            f"{vehicle.name:<10} {phase:<16} {distance:11.2f} {nearest:10.2f} {-pos[i, 2]:6.2f} {link} {rtt}"
        )
    return "\n".join(lines)


class LiveTable:
    """Redraws the table in place on a terminal; prints it every few seconds otherwise."""

    def __init__(self, stream: TextIO = sys.stderr, every_s: float = 5.0) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.every = 1 if self.tty else max(1, round(every_s))
        self._lines = 0
        self._calls = 0

    def __call__(self, orchestrator: Orchestrator) -> None:
        self._calls += 1
        finished = all(v.phase.terminal for v in orchestrator.vehicles)
        if not self.tty and self._calls % self.every and not finished:
            return
        with np.errstate(invalid="ignore"):
            text = fleet_table(orchestrator)
        if self.tty and self._lines:
            self.stream.write(f"\x1b[{self._lines}F\x1b[J")
        self.stream.write(text + "\n")
        self.stream.flush()
        self._lines = text.count("\n") + 1
