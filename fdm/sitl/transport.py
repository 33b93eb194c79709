"""Where each vehicle's MAVLink bytes go: connection strings and the three socket transports.

Connection strings are written from the vehicle's side, as ArduPilot's ``--serial0`` and PX4's
``mavlink start`` options are:

- ``tcp:HOST:PORT`` (alias ``tcpin:``): the vehicle listens; a GCS connects with ``tcp:HOST:PORT``.
- ``udpout:HOST:PORT``: the vehicle sends to HOST:PORT and answers on the same socket; a GCS
  listens with ``udpin:0.0.0.0:PORT`` (PX4 SITL's offboard link to 14540).
- ``udpin:HOST:PORT``: the vehicle listens and answers whoever last wrote to it; a GCS sends with
  ``udpout:HOST:PORT``.

Vehicle ``i`` uses ``PORT + stride * i``. Sockets are non-blocking; a send that cannot complete is
dropped (telemetry is periodic) and counted, and a peer that goes away is forgotten, never fatal.
"""

import abc
import enum
import errno
import selectors
import socket
from collections.abc import Callable
from dataclasses import dataclass, replace

MAX_UDP_PEERS = 8
MAX_TCP_CLIENTS = 16
_RECV_SIZE = 65536


class LinkKind(enum.Enum):
    TCP_SERVER = "tcp"
    UDP_OUT = "udpout"
    UDP_IN = "udpin"


_PREFIXES = {"tcp": LinkKind.TCP_SERVER, "tcpin": LinkKind.TCP_SERVER, "udpout": LinkKind.UDP_OUT}
_PREFIXES["udpin"] = LinkKind.UDP_IN


@dataclass(frozen=True)
class EndpointSpec:
    kind: LinkKind
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> "EndpointSpec":
        """``udpin:HOST:PORT``, ``udpout:HOST:PORT`` or ``tcp:HOST:PORT``; raises ValueError."""
        parts = text.split(":")
        if len(parts) != 3 or parts[0] not in _PREFIXES or not parts[1]:
            raise ValueError(f"{text!r}: expected udpin:HOST:PORT, udpout:HOST:PORT or tcp:HOST:PORT")
        try:
            port = int(parts[2])
        except ValueError:
            raise ValueError(f"{text!r}: port {parts[2]!r} is not an integer") from None
        if not 0 <= port <= 65535:
            raise ValueError(f"{text!r}: port {port} outside 0..65535")
        return cls(_PREFIXES[parts[0]], parts[1], port)

    def for_instance(self, index: int, stride: int) -> "EndpointSpec":
        if self.port == 0:
            return self
        return replace(self, port=self.port + stride * index)

    def __str__(self) -> str:
        return f"{self.kind.value}:{self.host}:{self.port}"


def client_urls(spec: EndpointSpec) -> tuple[str, str]:
    """(pymavlink connection string, MAVSDK URL) a GCS uses to reach this endpoint."""
    host = "127.0.0.1" if spec.host in ("0.0.0.0", "") else spec.host
    if spec.kind is LinkKind.TCP_SERVER:
        return f"tcp:{host}:{spec.port}", f"tcpout://{host}:{spec.port}"
    if spec.kind is LinkKind.UDP_OUT:
        return f"udpin:0.0.0.0:{spec.port}", f"udpin://0.0.0.0:{spec.port}"
    return f"udpout:{host}:{spec.port}", f"udpout://{host}:{spec.port}"


# (peer id, bytes, whether the bytes are one complete datagram) -> whether any frame in them was
# accepted (decoded and, with a signing key, correctly signed): only such a sender becomes a peer
Receiver = Callable[[object, bytes, bool], bool]


class Transport(abc.ABC):
    """One vehicle's socket(s), registered with the server's selector."""

    def __init__(self, spec: EndpointSpec, selector: selectors.BaseSelector, receiver: Receiver) -> None:
        self.spec = spec
        self._selector = selector
        self._receiver = receiver
        self.tx_dropped = 0
        self.peer_count = 0

    @abc.abstractmethod
    def send(self, data: bytes) -> None: ...

    @abc.abstractmethod
    def close(self) -> None: ...


class TcpServerTransport(Transport):
    def __init__(self, spec: EndpointSpec, selector: selectors.BaseSelector, receiver: Receiver) -> None:
        super().__init__(spec, selector, receiver)
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((spec.host, spec.port))
        self._listener.listen(8)
        self._listener.setblocking(False)
        self.spec = replace(spec, port=self._listener.getsockname()[1])
        self._clients: list[socket.socket] = []
        selector.register(self._listener, selectors.EVENT_READ, self._accept)

    def _accept(self) -> None:
        try:
            conn, _ = self._listener.accept()
        except OSError:
            return
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if len(self._clients) >= MAX_TCP_CLIENTS:  # a connection flood costs the oldest client only
            self._drop(self._clients[0])
        self._clients.append(conn)
        self.peer_count = len(self._clients)
        self._selector.register(conn, selectors.EVENT_READ, lambda: self._read(conn))

    def _read(self, conn: socket.socket) -> None:
        try:
            data = conn.recv(_RECV_SIZE)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self._drop(conn)
            return
        self._receiver(conn, data, False)

    def _drop(self, conn: socket.socket) -> None:
        if conn in self._clients:
            self._clients.remove(conn)
            self._selector.unregister(conn)
            conn.close()
        self.peer_count = len(self._clients)

    def send(self, data: bytes) -> None:
        for conn in list(self._clients):
            try:
                sent = conn.send(data)
            except BlockingIOError:
                self.tx_dropped += 1
                continue
            except OSError:
                self._drop(conn)
                continue
            if sent < len(data):
                # a partial frame would corrupt the stream for this client: stop talking to it
                self._drop(conn)

    def close(self) -> None:
        for conn in list(self._clients):
            self._drop(conn)
        self._selector.unregister(self._listener)
        self._listener.close()


class UdpTransport(Transport):
    """``udpout`` (fixed remote, learns nothing) and ``udpin`` (answers the last few senders)."""

    def __init__(self, spec: EndpointSpec, selector: selectors.BaseSelector, receiver: Receiver) -> None:
        super().__init__(spec, selector, receiver)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._peers: list[tuple[str, int]] = []
        if spec.kind is LinkKind.UDP_OUT:
            self._sock.bind(("127.0.0.1" if spec.host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
            self._peers = [(spec.host, spec.port)]
        else:
            self._sock.bind((spec.host, spec.port))
            self.spec = replace(spec, port=self._sock.getsockname()[1])
        self.peer_count = len(self._peers)
        selector.register(self._sock, selectors.EVENT_READ, self._read)

    def _read(self) -> None:
        for _ in range(64):
            try:
                data, addr = self._sock.recvfrom(_RECV_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable reported on a later recv
            accepted = self._receiver(addr, data, True)
            if accepted and self.spec.kind is LinkKind.UDP_IN and addr not in self._peers:
                # learnt only from accepted frames, so unsigned or junk datagrams from many source
                # ports cannot push the real GCS out of the peer list
                self._peers.append(addr)
                del self._peers[:-MAX_UDP_PEERS]
                self.peer_count = len(self._peers)

    def send(self, data: bytes) -> None:
        for addr in self._peers:
            try:
                self._sock.sendto(data, addr)
            except BlockingIOError:
                self.tx_dropped += 1
            except OSError as exc:
                if exc.errno not in (errno.ECONNREFUSED, errno.ENETUNREACH, errno.EHOSTUNREACH):
                    self.tx_dropped += 1

    def close(self) -> None:
        self._selector.unregister(self._sock)
        self._sock.close()


def open_transport(spec: EndpointSpec, selector: selectors.BaseSelector, receiver: Receiver) -> Transport:
    if spec.kind is LinkKind.TCP_SERVER:
        return TcpServerTransport(spec, selector, receiver)
    return UdpTransport(spec, selector, receiver)
