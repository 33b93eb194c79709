"""A loopback proxy that drops and delays whole MAVLink frames: a bad radio link for tests.

It sits between a GCS and one vehicle endpoint (TCP: it listens and connects onwards; UDP: it
listens for the vehicle's datagrams and relays them to the GCS port and back). Each frame, in
either direction, is dropped with probability ``loss`` and otherwise delivered ``delay_s`` later,
in order. Frames are cut at MAVLink boundaries with pymavlink's parser, so a dropped frame is a
lost packet, not a corrupted stream. ``cut()`` silences the link completely (a vehicle that died).
"""

import contextlib
import heapq
import itertools
import socket
import threading
import time

import numpy as np

from gcs.link import mavlink


class _FrameSplitter:
    """Bytes in, whole MAVLink frames out (anything unparseable passes through as it came)."""

    def __init__(self) -> None:
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True

    def frames(self, data: bytes) -> list[bytes]:
        out = []
        for msg in self._parser.parse_buffer(data) or []:
            buf = msg.get_msgbuf()
            if buf:
                out.append(bytes(buf))
        return out


class _DelayLine:
    """Delivers payloads through ``send`` after a fixed delay, on its own thread, in order."""

    def __init__(self, delay_s: float, send) -> None:
        self._delay = delay_s
        self._send = send
        self._queue: list[tuple[float, int, bytes]] = []
        self._counter = itertools.count()
        self._cv = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def put(self, payload: bytes) -> None:
        with self._cv:
            heapq.heappush(self._queue, (time.monotonic() + self._delay, next(self._counter), payload))
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._stop and (not self._queue or self._queue[0][0] > time.monotonic()):
                    timeout = None if not self._queue else max(0.0, self._queue[0][0] - time.monotonic())
                    self._cv.wait(timeout)
                if self._stop:
                    return
                _, _, payload = heapq.heappop(self._queue)
            with contextlib.suppress(OSError):
                self._send(payload)

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=1.0)


class LossyProxy:
    """Proxy for one vehicle URL (``tcp:HOST:PORT`` or ``udpin:HOST:PORT`` as a GCS would use it).

    ``gcs_url`` is what the GCS should connect to instead.
    """

    def __init__(self, vehicle_url: str, *, loss: float, delay_s: float, seed: int | list[int]) -> None:
        self.loss = loss
        self.delay_s = delay_s
        self._rng = np.random.default_rng(seed)
        self._rng_lock = threading.Lock()
        self._cut = threading.Event()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._lines: list[_DelayLine] = []
        self._sockets: list[socket.socket] = []  # closed by close(), so the ports are free again
        self.dropped = 0
        self.passed = 0
        kind, host, port = vehicle_url.split(":")
        if kind in ("tcp", "tcpout"):
            self._listener = socket.create_server(("127.0.0.1", 0))
            self._sockets.append(self._listener)
            self._listener.settimeout(0.2)
            self.gcs_url = f"tcp:127.0.0.1:{self._listener.getsockname()[1]}"
            self._spawn(self._tcp_accept, (host, int(port)))
        elif kind == "udpin":
            # the vehicle sends to HOST:PORT: we take that port, and forward to a new one for the GCS
            self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sockets.append(self._vehicle_side)
            self._vehicle_side.bind((host if host != "0.0.0.0" else "127.0.0.1", int(port)))
            self._vehicle_side.settimeout(0.2)
            probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            probe.bind(("127.0.0.1", 0))
            gcs_port = probe.getsockname()[1]
            probe.close()
            self.gcs_url = f"udpin:127.0.0.1:{gcs_port}"
            self._gcs_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sockets.append(self._gcs_side)
            self._gcs_side.settimeout(0.2)
            self._gcs_address = ("127.0.0.1", gcs_port)
            self._vehicle_address: tuple[str, int] | None = None
            self._spawn(self._udp_pump_up)
            self._spawn(self._udp_pump_down)
        else:
            raise ValueError(f"{vehicle_url!r}: the proxy handles tcp: and udpin: URLs")

    def cut(self) -> None:
        """From now on nothing passes in either direction."""
        self._cut.set()

    def close(self) -> None:
        self._stop.set()
        for line in self._lines:
            line.close()
        for thread in self._threads:
            thread.join(timeout=1.0)
        for sock in self._sockets:
            sock.close()

    def _spawn(self, target, *args) -> None:
        thread = threading.Thread(target=target, args=args, daemon=True)
        thread.start()
        self._threads.append(thread)

    def _keep(self) -> bool:
        if self._cut.is_set():
            return False
        with self._rng_lock:
            keep = self._rng.random() >= self.loss
        if keep:
            self.passed += 1
        else:
            self.dropped += 1
        return keep

    def _line(self, send) -> _DelayLine:
        line = _DelayLine(self.delay_s, send)
        self._lines.append(line)
        return line

    # -- TCP: one GCS connection at a time, relayed to the vehicle's server ---------------------------

    def _tcp_accept(self, vehicle_address: tuple[str, int]) -> None:
        while not self._stop.is_set():
            try:
                gcs, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            try:
                vehicle = socket.create_connection(vehicle_address, timeout=2.0)
            except OSError:
                gcs.close()
                continue
            self._sockets += [gcs, vehicle]
            for src, dst in ((gcs, vehicle), (vehicle, gcs)):
                self._spawn(self._tcp_pump, src, self._line(dst.sendall))

    def _tcp_pump(self, src: socket.socket, line: _DelayLine) -> None:
        splitter = _FrameSplitter()
        src.settimeout(0.2)
        while not self._stop.is_set():
            try:
                data = src.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return
            for frame in splitter.frames(data):
                if self._keep():
                    line.put(frame)

    # -- UDP: vehicle datagrams up to the GCS port, GCS datagrams back to the vehicle ---------------

    def _udp_pump_up(self) -> None:
        line = self._line(lambda payload: self._gcs_side.sendto(payload, self._gcs_address))
        while not self._stop.is_set():
            try:
                data, address = self._vehicle_side.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            self._vehicle_address = address
            if self._keep():
                line.put(data)

    def _udp_pump_down(self) -> None:
        def send(payload: bytes) -> None:
            if self._vehicle_address is not None:
                self._vehicle_side.sendto(payload, self._vehicle_address)

        line = self._line(send)
        while not self._stop.is_set():
            try:
                data, _ = self._gcs_side.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            if self._keep():
                line.put(data)


class LossyLinks:
    """A ``url_filter`` for :func:`gcs.mission_run.fly_mission` that puts every vehicle's link
    behind its own :class:`LossyProxy` (seeded by ``seed`` and the vehicle's index, so runs with
    different seeds drop different frames), and a context manager that closes them. With no loss
    and no delay the links are left alone."""

    def __init__(self, *, loss: float, delay_s: float, seed: int = 0) -> None:
        self.loss = loss
        self.delay_s = delay_s
        self.seed = seed
        self.proxies: list[LossyProxy] = []

    def __call__(self, index: int, url: str) -> str:
        if self.loss == 0 and self.delay_s == 0:
            return url
        proxy = LossyProxy(url, loss=self.loss, delay_s=self.delay_s, seed=[self.seed, index])
        self.proxies.append(proxy)
        return proxy.gcs_url

    def __enter__(self) -> "LossyLinks":
        return self

    def __exit__(self, *exc_info: object) -> None:
        for proxy in self.proxies:
            proxy.close()
