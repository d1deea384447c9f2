"""The compact state message on the fleet network: a signed MAVLink 2 FLEET_STATE frame.

Pure codec: :class:`StateEncoder` turns a :class:`CompactState` into a signed frame and
:class:`StateDecoder` verifies and decodes one frame, raising :class:`fleet.errors.DecodeError`
whose ``kind`` names the counter it belongs to:

``not_mavlink``    not a MAVLink 2 frame (bad magic, length, truncated)
``bad_crc``        framing right, checksum wrong
``unsigned``       no signature block although the fleet signs everything
``bad_signature``  signature does not match the fleet key
``replay``         signature timestamp not newer than the last one seen on that stream
``wrong_message``  a valid frame, but not FLEET_STATE
``id_mismatch``    the uav id in the message, the MAVLink system id and the key disagree

MAVLink 2 signing (https://mavlink.io/en/guide/message_signing.html): the signature is the
first 6 bytes of sha256(secret_key + header + payload + crc + link_id + timestamp); the
timestamp counts 10 us units since 2015-01-01 and must grow on every stream
(link_id, system, component).  pymavlink's own check updates the stream's timestamp before it
checks the signature, so a forged frame could block a real stream; we check in the safe order,
and decode the fixed 14-byte payload with one ``struct`` call rather than pymavlink's parser.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from dataclasses import dataclass

from fleet.errors import DecodeError
from fleet.mavlink import dialect

UNKNOWN_I32 = 0x7FFFFFFF
COMP_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
_EPOCH_2015 = 1420070400.0
_SIGNED = 0x01
_HEADER = 10
_SIG_LEN = 13
_NEW_STREAM_WINDOW = 60 * 100_000  # 1 minute in 10 us units, as the MAVLink spec suggests


@dataclass(frozen=True)
class CompactState:
    uav: int
    state: int
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None


def mavlink_time(wall_s: float) -> int:
    return int((wall_s - _EPOCH_2015) * 100_000)


def _i32(v: float | None, scale: float) -> int:
    return UNKNOWN_I32 if v is None else int(round(v * scale))


def _f(v: int, scale: float) -> float | None:
    return None if v == UNKNOWN_I32 else v / scale


class StateEncoder:
    """Packs FLEET_STATE frames for one drone, signed with the fleet key (link id = uav id)."""

    def __init__(self, uav: int, key: bytes, wall_s: float) -> None:
        self._m = dialect.load()
        self._mav = self._m.MAVLink(None, srcSystem=uav, srcComponent=COMP_ID)
        self._mav.signing.secret_key = key
        self._mav.signing.link_id = uav & 0xFF
        self._mav.signing.sign_outgoing = True
        self._mav.signing.timestamp = mavlink_time(wall_s)
        self.uav = uav

    def encode(self, s: CompactState, wall_s: float) -> bytes:
        sig = self._mav.signing
        sig.timestamp = max(sig.timestamp + 1, mavlink_time(wall_s))
        msg = self._m.MAVLink_fleet_state_message(
            s.uav, s.state, _i32(s.lat_deg, 1e7), _i32(s.lon_deg, 1e7), _i32(s.alt_m, 1e3))
        return bytes(msg.pack(self._mav))


def x25crc(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's CRC-16/MCRF4XX."""
    for b in data:
        tmp = (b ^ crc) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


_PAYLOAD = struct.Struct("<iiiBB")  # wire order: lat, lon, alt, uav_id, state (14 bytes)


class StateDecoder:
    """Verifies and decodes FLEET_STATE frames from every drone of the fleet.

    The hot path is a few slices and one SHA-256: a signature that verifies proves the whole
    frame (CRC included) intact, so the CRC is computed only to tell a corrupted frame
    (``bad_crc``) from a forged one (``bad_signature``), and for unsigned frames.
    """

    def __init__(self, key: bytes) -> None:
        self._m = dialect.load()
        self._msgid = self._m.MAVLINK_MSG_ID_FLEET_STATE
        self._crc_extra = {k: v.crc_extra for k, v in self._m.mavlink_map.items()}
        self._key = key
        self._streams: dict[tuple[int, int, int], int] = {}

    def _crc_ok(self, frame: bytes, plen: int, msgid: int) -> bool:
        extra = self._crc_extra.get(msgid)
        if extra is None:
            return True  # a message this dialect does not define: no CRC extra to check with
        end = _HEADER + plen
        crc = x25crc(bytes([extra]), x25crc(frame[1:end]))
        return crc == frame[end] | (frame[end + 1] << 8)

    def decode(self, frame: bytes, key_uav: int, wall_s: float) -> CompactState:
        n = len(frame)
        if n < _HEADER + 2 or frame[0] != 0xFD:
            raise DecodeError("not_mavlink", f"{n} bytes, no MAVLink 2 frame")
        plen, incompat, sysid, compid = frame[1], frame[2], frame[5], frame[6]
        msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
        signed = bool(incompat & _SIGNED)
        if n != _HEADER + plen + 2 + (_SIG_LEN if signed else 0):
            raise DecodeError("not_mavlink", f"length {n} does not match header")
        if not signed:
            if not self._crc_ok(frame, plen, msgid):
                raise DecodeError("bad_crc", f"checksum wrong, msgid {msgid}")
            raise DecodeError("unsigned", f"unsigned frame from system {sysid}")
        digest = hashlib.sha256(self._key + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(digest, frame[-6:]):
            if not self._crc_ok(frame, plen, msgid):
                raise DecodeError("bad_crc", f"checksum wrong, msgid {msgid}")
            raise DecodeError("bad_signature", f"signature mismatch from system {sysid}")
        link_id = frame[-_SIG_LEN]
        tlow, thigh = struct.unpack_from("<IH", frame, n - 12)
        stamp = tlow | (thigh << 32)
        stream = (link_id, sysid, compid)
        last = self._streams.get(stream)
        if last is None and stamp + _NEW_STREAM_WINDOW < mavlink_time(wall_s):
            raise DecodeError("replay", f"new stream {stream} starts over a minute in the past")
        if last is not None and stamp <= last:
            raise DecodeError("replay", f"timestamp {stamp} not after {last} on stream {stream}")
        if msgid != self._msgid or plen > _PAYLOAD.size:
            raise DecodeError("wrong_message", f"message id {msgid} where FLEET_STATE belongs")
        payload = frame[_HEADER:_HEADER + plen]
        if plen < _PAYLOAD.size:  # MAVLink 2 trims trailing zero bytes
            payload = payload + bytes(_PAYLOAD.size - plen)
        lat, lon, alt, uav_id, state = _PAYLOAD.unpack(payload)
        if not (uav_id == sysid == key_uav):
            raise DecodeError(
                "id_mismatch", f"uav_id {uav_id}, system {sysid}, key says {key_uav}")
        self._streams[stream] = stamp
        return CompactState(uav_id, state, _f(lat, 1e7), _f(lon, 1e7), _f(alt, 1e3))
