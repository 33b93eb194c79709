"""Telemetry logs (.tlog) as MAVProxy and pymavlink tools read them.

A .tlog is a plain concatenation of records: an 8-byte big-endian count of microseconds since the
Unix epoch, then one raw MAVLink frame. Both directions go into the same file, as a GCS records them.
"""

import struct
import threading
import time
from pathlib import Path


class TlogWriter:
    """Appends timestamped frames to one .tlog file; safe to call from several threads."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = path.open("wb")
        self._lock = threading.Lock()

    def write(self, frame: bytes) -> None:
        stamp = struct.pack(">Q", int(time.time() * 1e6))
        with self._lock:
            if not self._file.closed:
                self._file.write(stamp + bytes(frame))

    def close(self) -> None:
        with self._lock:
            self._file.close()
