"""Cut a byte stream into MAVLink frames, decode them, and count everything that is not a frame.

pymavlink is the codec (``MAVLink.decode`` checks CRC and unpacks the payload); framing and the
bookkeeping are ours so that every kind of bad input lands in its own counter and none of it can
raise out of the endpoint. On a bad CRC (or an unknown message id, whose CRC cannot be checked) only the
start byte is dropped and the scan resumes, so a truncated frame followed by a good one costs the
truncated one only.
"""

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

STX_V1 = 0xFE
STX_V2 = 0xFD
_HEADER_V1 = 6
_HEADER_V2 = 10
_CRC_LEN = 2
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = 0x01


@dataclass
class LinkCounters:
    """What one endpoint received, threw away and answered; all monotonically increasing."""

    frames: int = 0
    garbage_bytes: int = 0
    bad_crc: int = 0
    truncated: int = 0
    unknown_id: int = 0
    wrong_target: int = 0
    unsigned_rejected: int = 0
    bad_signature: int = 0
    replayed: int = 0
    acks_sent: int = 0  # COMMAND_ACKs handed to the transport
    tx_errors: int = 0  # outgoing messages dropped because a field could not be encoded
    internal_errors: int = 0  # periodic updates of this vehicle that failed (the others carry on)
    by_type: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, int]:
        return {k: v for k, v in vars(self).items() if k != "by_type"}


class FrameSplitter:
    """Incremental MAVLink v1/v2 frame extraction for one byte stream (a TCP client or a datagram)."""

    def __init__(self, codec: mavlink.MAVLink, counters: LinkCounters) -> None:
        self._codec = codec
        self._counters = counters
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Append ``data``; return every complete, CRC-valid message now available."""
        self._buf += data
        out: list[mavlink.MAVLink_message] = []
        buf = self._buf
        pos = 0
        while True:
            start = _next_stx(buf, pos)
            if start < 0:
                self._counters.garbage_bytes += len(buf) - pos
                pos = len(buf)
                break
            self._counters.garbage_bytes += start - pos
            pos = start
            if len(buf) - pos < 3:
                break
            if buf[pos] == STX_V2:
                flags = buf[pos + 2]
                if flags & ~_IFLAG_SIGNED:
                    self._counters.garbage_bytes += 1
                    pos += 1
                    continue
                size = _HEADER_V2 + buf[pos + 1] + _CRC_LEN + (_SIGNATURE_LEN if flags & _IFLAG_SIGNED else 0)
            else:
                size = _HEADER_V1 + buf[pos + 1] + _CRC_LEN
            if len(buf) - pos < size:
                break
            frame = bytearray(buf[pos : pos + size])
            try:
                msg = self._codec.decode(frame)
            except Exception:  # pymavlink raises MAVError and, on odd input, struct/Value errors
                self._counters.bad_crc += 1
                pos += 1
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                # without the id's CRC seed the frame cannot be verified: it may as well be a
                # truncated frame running into the next one, so only its start byte is dropped
                self._counters.unknown_id += 1
                pos += 1
                continue
            pos += size
            self._counters.frames += 1
            out.append(msg)
        del buf[:pos]
        return out

    def end_of_datagram(self) -> None:
        """A datagram never continues in the next one: whatever is left was a truncated frame."""
        if self._buf:
            self._counters.truncated += 1
            self._buf.clear()


def _next_stx(buf: bytearray, pos: int) -> int:
    a = buf.find(STX_V2, pos)
    b = buf.find(STX_V1, pos)
    if a < 0:
        return b
    if b < 0:
        return a
    return min(a, b)
