"""A local ``uavnav sitl`` fleet as a subprocess, so its failures cannot take the GCS down.

The fleet prints one line per vehicle, ``sysid=K url=URL`` (URL as a GCS connects to it); this
module waits for those lines and stops the process (SIGINT, then SIGTERM, then kill) at the end.
"""

import dataclasses
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

_LINE = re.compile(r"sysid=(\d+)\s+url=(\S+)(?:\s+mavsdk=(\S+))?")


@dataclasses.dataclass(frozen=True)
class SitlEndpoint:
    system_id: int
    url: str  # pymavlink
    mavsdk_url: str | None


class LocalSitlError(Exception):
    pass


class LocalSitl:
    """``python -m uavnav sitl ...`` running in the background."""

    def __init__(
        self,
        num_vehicles: int,
        *,
        personality: str,
        speedup: float,
        home: tuple[float, float, float],
        seed: int,
        spawn_ne_m: np.ndarray | None,
        log_path: Path,
        endpoint: str | None = None,
        signing_key_file: str | None = None,
        lockstep: bool = False,
    ) -> None:
        self.num_vehicles = num_vehicles
        self.log_path = log_path
        self._spawn_file: Path | None = None
        args = [
            sys.executable, "-m", "uavnav", "sitl",
            "--vehicles", str(num_vehicles),
            "--personality", personality,
            "--speedup", f"{speedup:g}",
            "--home", ",".join(f"{v:.7f}" for v in home),
            "--seed", str(seed),
        ]  # fmt: skip
        if endpoint is not None:
            args += ["--endpoint", endpoint]
        if signing_key_file is not None:
            args += ["--signing-key", signing_key_file]
        if lockstep:
            args.append("--lockstep")
        if spawn_ne_m is not None:
            handle, name = tempfile.mkstemp(prefix="uavnav-spawn-", suffix=".yaml")
            os.close(handle)
            self._spawn_file = Path(name)
            self._spawn_file.write_text(yaml.safe_dump([[float(n), float(e)] for n, e in spawn_ne_m]))
            args += ["--spawn", str(self._spawn_file)]
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = log_path.open("w", encoding="utf-8")
        self.process = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=self._log, text=True, start_new_session=True
        )
        self.endpoints: list[SitlEndpoint] = []
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read_stdout, daemon=True)
        self._reader.start()

    def _read_stdout(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self._log.write(line)
            self._log.flush()
            match = _LINE.search(line)
            if match:
                self.endpoints.append(SitlEndpoint(int(match.group(1)), match.group(2), match.group(3)))
                if len(self.endpoints) == self.num_vehicles:
                    self._ready.set()

    def wait_ready(self, timeout_s: float) -> list[SitlEndpoint]:
        deadline = time.monotonic() + timeout_s
        while not self._ready.wait(0.1):
            if self.process.poll() is not None:
                raise LocalSitlError(
                    f"uavnav sitl exited with code {self.process.returncode} before it was ready "
                    f"(see {self.log_path})"
                )
            if time.monotonic() > deadline:
                raise LocalSitlError(
                    f"uavnav sitl printed no endpoints within {timeout_s:g} s (see {self.log_path})"
                )
        return list(self.endpoints)

    def stop(self) -> None:
        for sig, wait_s in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0)):
            if self.process.poll() is not None:
                break
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                continue
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=5.0)
        self._reader.join(timeout=2.0)
        self._log.close()
        if self._spawn_file is not None:
            self._spawn_file.unlink(missing_ok=True)
