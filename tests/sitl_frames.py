"""A test stand-in for a ground station: real MAVLink frames from system 255 straight into vehicle
1's link of an in-process ``SitlFleet`` (no socket), and the vehicle's answers decoded."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.sitl.server import SitlFleet


class InProcessGcs:
    def __init__(self, sitl: SitlFleet) -> None:
        self.sitl = sitl
        self.link = sitl.links[0]
        self.codec = mavlink.MAVLink(None, 255, 190)
        self.decoder = mavlink.MAVLink(None)
        self.received: list[mavlink.MAVLink_message] = []
        self.link._send_bytes = self._capture  # the test stands in for the socket

    def _capture(self, data: bytes) -> None:
        self.received.append(self.decoder.decode(bytearray(data)))

    def send(self, msg: mavlink.MAVLink_message) -> None:
        frame = bytes(msg.pack(self.codec))
        self.codec.seq = (self.codec.seq + 1) % 256
        self.link.receive("gcs", frame, True)

    def of_type(self, kind: str) -> list[mavlink.MAVLink_message]:
        return [m for m in self.received if m.get_type() == kind]

    def acks(self, command: int) -> list[int]:
        return [m.result for m in self.of_type("COMMAND_ACK") if m.command == command]
