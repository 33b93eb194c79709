"""MAVLink2 message signing: the key file, the incoming verdict, and signing what we send.

A signed frame carries link id, a 48-bit timestamp (10 µs units since 2015-01-01 UTC) and the first
six bytes of SHA-256(key + frame up to and including the timestamp). A frame is accepted when the
hash matches and its timestamp is newer than the last one accepted from the same
(link id, system id, component id) stream; a stream never seen before may start at most one minute
behind our own clock. Without a key everything is accepted, as ArduPilot and PX4 SITL do.
"""

import enum
import hashlib
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.errors import FdmConfigError

KEY_LEN = 32
_EPOCH_2015_UNIX_S = 1420070400
_NEW_STREAM_SLACK = 60 * 100_000  # one minute in 10 µs units


class SigningKeyError(FdmConfigError):
    """The key file is missing or unreadable; the message names the file."""


def load_key(path: Path) -> bytes:
    """A key file holds either 64 hex digits (the 32-byte key) or a passphrase, whose SHA-256 is the
    key (the convention of MAVProxy's ``signing setup``)."""
    try:
        text = path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"{path}: cannot read signing key ({exc})") from exc
    if not text:
        raise SigningKeyError(f"{path}: signing key file is empty; expected 64 hex digits or a passphrase")
    if len(text) == 2 * KEY_LEN:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def now_timestamp() -> int:
    """The current time in signing units."""
    return int((time.time() - _EPOCH_2015_UNIX_S) * 100_000)


class Verdict(enum.Enum):
    ACCEPTED = "accepted"
    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad_signature"
    REPLAYED = "replayed"


class SignatureChecker:
    """Verdicts for incoming frames of one endpoint; ``key=None`` accepts everything."""

    def __init__(self, key: bytes | None) -> None:
        self._key = key
        self._last: dict[tuple[int, int, int], int] = {}

    @property
    def enabled(self) -> bool:
        return self._key is not None

    def check(self, msg: mavlink.MAVLink_message) -> Verdict:
        if self._key is None:
            return Verdict.ACCEPTED
        frame: bytearray = msg.get_msgbuf()
        header = msg.get_header()
        if frame[0] != mavlink.PROTOCOL_MARKER_V2 or not header.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED:
            return Verdict.UNSIGNED
        digest = hashlib.sha256(self._key + bytes(frame[:-6])).digest()[:6]
        if digest != bytes(frame[-6:]):
            return Verdict.BAD_SIGNATURE
        link_id = frame[-13]
        timestamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, header.srcSystem, header.srcComponent)
        last = self._last.get(stream)
        if last is None:
            if timestamp + _NEW_STREAM_SLACK < now_timestamp():
                return Verdict.REPLAYED
        elif timestamp <= last:
            return Verdict.REPLAYED
        self._last[stream] = timestamp
        return Verdict.ACCEPTED


def sign_outgoing(codec: mavlink.MAVLink, key: bytes, link_id: int = 0) -> None:
    """Make ``codec`` sign everything it packs from now on."""
    codec.signing.secret_key = key
    codec.signing.link_id = link_id
    codec.signing.sign_outgoing = True
    codec.signing.timestamp = now_timestamp()
