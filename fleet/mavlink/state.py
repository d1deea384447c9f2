"""The compact state message on the fleet network: a signed MAVLink 2 FLEET_STATE frame.

Pure codec: :class:`StateEncoder` turns a :class:`CompactState` into a signed frame and
:class:`StateDecoder` verifies and decodes one frame, raising :class:`fleet.errors.DecodeError`
whose ``kind`` names the counter it belongs to:

``not_mavlink``    not a MAVLink 2 frame (bad magic, length, truncated)
``bad_crc``        framing right, checksum wrong
``unsigned``       no signature block although the fleet signs everything
``bad_signature``  signature does not match the fleet key
``replay``         signature timestamp not newer than the last one seen on that stream
``future``         signature timestamp further ahead of this host's clock than the drift bound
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

import binascii
import hashlib
import hmac
import struct
from typing import Mapping, NamedTuple

from fleet.errors import DecodeError
from fleet.mavlink import dialect

try:  # CPython's own SHA-256: for a 60-byte frame it costs less than half of OpenSSL's setup
    from _sha256 import sha256 as _sha256  # Python 3.11
except ImportError:  # pragma: no cover - other interpreters and versions
    try:
        from _sha2 import sha256 as _sha256  # Python 3.12+
    except ImportError:
        _sha256 = hashlib.sha256

UNKNOWN_I32 = 0x7FFFFFFF
COMP_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
_EPOCH_2015 = 1420070400.0
_SIGNED = 0x01
_HEADER = 10
_SIG_LEN = 13
_NEW_STREAM_WINDOW = 60 * 100_000  # 1 minute in 10 us units, as the MAVLink spec suggests


class CompactState(NamedTuple):
    """What a FLEET_STATE frame says (a named tuple: built on every frame of the hot path)."""

    uav: int
    state: int
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None


def mavlink_time(wall_s: float) -> int:
    return int((wall_s - _EPOCH_2015) * 100_000)


class StateEncoder:
    """Packs FLEET_STATE frames for one drone, signed with the fleet key (link id = uav id).

    Packed with ``struct`` and a C CRC; pymavlink's ``pack`` is the reference the unit tests
    compare against byte for byte (it costs several times more per frame: this runs 10 times a
    second on a small companion computer and sits on the fleet's latency path)."""

    def __init__(self, uav: int, key: bytes, wall_s: float, last_stamp: int = 0) -> None:
        """``last_stamp``: the last timestamp this drone signed before a restart (persisted):
        the stream goes on after it even if the wall clock went back."""
        m = dialect.load()
        self._crc_extra = bytes([m.MAVLink_fleet_state_message.crc_extra])
        msgid = m.MAVLINK_MSG_ID_FLEET_STATE
        self._msgid_lo, self._msgid_hi = msgid & 0xFFFF, msgid >> 16
        self._sysid = uav & 0xFF  # also the signature's link id
        self._key = key
        self._seq = 0
        self.timestamp = max(mavlink_time(wall_s), last_stamp)
        self.uav = uav

    def encode(self, s: CompactState, wall_s: float) -> bytes:
        stamp = int((wall_s - _EPOCH_2015) * 100_000)
        if stamp <= self.timestamp:
            stamp = self.timestamp + 1
        self.timestamp = stamp
        lat, lon, alt = s.lat_deg, s.lon_deg, s.alt_m
        payload = _PAYLOAD.pack(
            UNKNOWN_I32 if lat is None else round(lat * 1e7),
            UNKNOWN_I32 if lon is None else round(lon * 1e7),
            UNKNOWN_I32 if alt is None else round(alt * 1e3),
            s.uav, s.state).rstrip(b"\0") or b"\0"  # MAVLink 2 trims trailing zero bytes
        seq = self._seq
        self._seq = (seq + 1) & 0xFF
        body = _HEAD.pack(0xFD, len(payload), _SIGNED, 0, seq, self._sysid, COMP_ID,
                          self._msgid_lo, self._msgid_hi) + payload
        crc = frame_crc(body, self._crc_extra)
        signed = body + _TAIL.pack(crc, self._sysid, stamp & 0xFFFFFFFF, stamp >> 32)
        return signed + _sha256(self._key + signed).digest()[:6]


# CRC-16/MCRF4XX is the bit-reflected form of CRC-CCITT (polynomial 0x1021), which
# binascii.crc_hqx computes in C: reflect the input bytes and the initial value, reflect the
# result.  Exact (the unit tests check it against pymavlink's) and several times faster than a
# per-byte Python loop.
_REV8 = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


def frame_crc(frame: bytes, crc_extra: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX of a frame's header after the magic byte and its payload
    (``frame[1:]``), then its message's CRC extra byte, in one C call."""
    crc = binascii.crc_hqx((frame[1:] + crc_extra).translate(_REV8), 0xFFFF)  # (self-reflected)
    return (_REV8[crc & 0xFF] << 8) | _REV8[crc >> 8]


_STAMP = struct.Struct("<IH")  # the signature's 48-bit timestamp, low 32 bits then high 16
_HEAD = struct.Struct("<7BHB")  # magic, len, incompat, compat, seq, sys, comp, msgid (24 bits)
_TAIL = struct.Struct("<HBIH")  # crc, then the signature's link id and timestamp
_PAYLOAD = struct.Struct("<iiiBB")  # wire order: lat, lon, alt, uav_id, state (14 bytes)


class StateDecoder:
    """Verifies and decodes FLEET_STATE frames from every drone of the fleet.

    The hot path is a few slices and one SHA-256: a signature that verifies proves the whole
    frame (CRC included) intact, so the CRC is computed only to tell a corrupted frame
    (``bad_crc``) from a forged one (``bad_signature``), and for unsigned frames.
    """

    def __init__(self, keys: bytes | Mapping[int, bytes], max_ahead_s: float = 0.5) -> None:
        """``keys``: each drone's signing key by uav id (or one key for every drone); a frame
        on drone N's key must be signed with N's.  ``max_ahead_s``: how far a signature's
        timestamp may be ahead of this host's wall clock."""
        self._m = dialect.load()
        self._msgid = self._m.MAVLINK_MSG_ID_FLEET_STATE
        self._crc_extra = {k: v.crc_extra for k, v in self._m.mavlink_map.items()}
        self._keys: Mapping[int, bytes] | None = None if isinstance(keys, bytes) else keys
        self._key = keys if isinstance(keys, bytes) else b""
        self._ahead = int(max_ahead_s * 100_000)
        self._streams: dict[tuple[int, int, int], int] = {}

    def _crc_ok(self, frame: bytes, plen: int, msgid: int) -> bool:
        extra = self._crc_extra.get(msgid)
        if extra is None:
            return True  # a message this dialect does not define: no CRC extra to check with
        end = _HEADER + plen
        return frame_crc(frame[:end], bytes((extra,))) == frame[end] | (frame[end + 1] << 8)

    def decode(self, frame: bytes, key_uav: int, wall_s: float) -> CompactState:
        n = len(frame)
        if n < _HEADER + 2 or frame[0] != 0xFD:
            raise DecodeError("not_mavlink", f"{n} bytes, no MAVLink 2 frame")
        _, plen, incompat, _, _, sysid, compid, mlo, mhi = _HEAD.unpack_from(frame)
        msgid = mlo | (mhi << 16)
        signed = incompat & _SIGNED
        if n != _HEADER + plen + 2 + (_SIG_LEN if signed else 0):
            raise DecodeError("not_mavlink", f"length {n} does not match header")
        if not signed:
            if not self._crc_ok(frame, plen, msgid):
                raise DecodeError("bad_crc", f"checksum wrong, msgid {msgid}")
            raise DecodeError("unsigned", f"unsigned frame from system {sysid}")
        key = self._key if self._keys is None else self._keys.get(key_uav, b"")
        if not key or not hmac.compare_digest(_sha256(key + frame[:-6]).digest()[:6],
                                              frame[-6:]):
            if not self._crc_ok(frame, plen, msgid):
                raise DecodeError("bad_crc", f"checksum wrong, msgid {msgid}")
            raise DecodeError("bad_signature", f"signature mismatch from system {sysid}")
        link_id = frame[-_SIG_LEN]
        tlow, thigh = _STAMP.unpack_from(frame, n - 12)
        stamp = tlow | (thigh << 32)
        stream = (link_id, sysid, compid)
        last = self._streams.get(stream)
        now = mavlink_time(wall_s)
        if stamp > now + self._ahead:
            raise DecodeError("future", f"timestamp {(stamp - now) / 1e5:.3f} s ahead on stream "
                              f"{stream}")
        if last is None and stamp + _NEW_STREAM_WINDOW < now:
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
        return CompactState(uav_id, state,  # (inlined: this runs for every frame of the fleet)
                            None if lat == UNKNOWN_I32 else lat / 1e7,
                            None if lon == UNKNOWN_I32 else lon / 1e7,
                            None if alt == UNKNOWN_I32 else alt / 1e3)
