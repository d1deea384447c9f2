"""The recording's channels: every fleet key mapped to an MCAP channel with a schema.

One channel per key, named by the key without ``fleet/<fleet>/`` and with a leading ``/`` (for
example ``/uav/2/telemetry``, ``/zone/drop/lease/3``, ``/gcs/command/hold``), message encoding
``json`` with a ``jsonschema`` schema made from the message type (msgspec's JSON Schema), so the
MCAP tools and Foxglove read every field.  The compact state (signed MAVLink) is recorded
decoded.  Two derived channels use Foxglove's well-known schemas: ``/uav/<n>/location``
(``foxglove.LocationFix``, for the map) from each compact state, and ``/log`` (``foxglove.Log``)
from every event.  Liveliness changes go to ``/alive``; a payload that does not decode goes to
``/undecodable`` (key, base64 bytes, why), so nothing the fleet said is lost.

Pure: :func:`classify` takes a key and payload and returns the records to write.  Channel
metadata says ``kind`` (the family, used by replay and plots) and ``derived`` ("true": made
here, never republished).
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from typing import Any, Union

import msgspec

from fleet.wire import messages as m
from fleet.wire import zone as zm
from fleet.errors import DecodeError
from fleet.keys import Keys, parse_uav
from fleet.mavlink.state import StateDecoder
from fleet.wire import work as sm


class StateRecord(msgspec.Struct, frozen=True):
    """A compact state as recorded (decoded from the signed FLEET_STATE frame)."""

    uav: int
    state: int
    state_name: str
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None


class AliveRecord(msgspec.Struct, frozen=True):
    key: str
    uav: int | None
    worker: bool
    alive: bool


class RawRecord(msgspec.Struct, frozen=True):
    key: str
    payload_b64: str
    why: str


_TYPES: dict[str, Any] = {
    "state": StateRecord, "telemetry": m.Telemetry, "event": m.Event, "ack": m.CommandAck,
    "work": sm.Message, "command": m.Command, "zone_clear": zm.Clear,
    "lease": Union[zm.Held, zm.Released, zm.Yielded], "alive": AliveRecord,
    "undecodable": RawRecord,
}

LOCATION_FIX = {
    "title": "foxglove.LocationFix", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                        "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"}, "latitude": {"type": "number"},
        "longitude": {"type": "number"}, "altitude": {"type": "number"},
        "position_covariance": {"type": "array", "items": {"type": "number"},
                                "minItems": 9, "maxItems": 9},
        "position_covariance_type": {"type": "integer"}}}
LOG = {
    "title": "foxglove.Log", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                        "nsec": {"type": "integer"}}},
        "level": {"type": "integer", "description": "1 debug 2 info 3 warning 4 error 5 fatal"},
        "message": {"type": "string"}, "name": {"type": "string"},
        "file": {"type": "string"}, "line": {"type": "integer"}}}
_LEVEL = {"warning": 3, "worker_lost": 4, "lease_ended": 3}


@dataclass(frozen=True)
class Record:
    topic: str
    kind: str  # the schema's family (a key of schema_of)
    data: bytes  # JSON
    derived: bool = False


def schema_of(kind: str) -> tuple[str, bytes]:
    """(schema name, JSON Schema text) of a record kind."""
    if kind == "location":
        return "foxglove.LocationFix", json.dumps(LOCATION_FIX).encode()
    if kind == "log":
        return "foxglove.Log", json.dumps(LOG).encode()
    t = _TYPES[kind]
    name = getattr(t, "__name__", kind)
    return f"fleet.{name}" if name != "Union" else f"fleet.{kind}", msgspec.json.encode(
        msgspec.json.schema(t))


def type_of(kind: str) -> Any:
    return _TYPES[kind]


def _stamp(t_s: float) -> dict[str, int]:
    ns = int(t_s * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


class Classifier:
    """Key and payload in, records out (one decoder for the compact states, built once)."""

    def __init__(self, fleet: str, key) -> None:  # one key, or each drone's by uav id
        self.keys = Keys(fleet)
        self._state = StateDecoder(key)

    def classify(self, key: str, payload: bytes, wall_s: float) -> list[Record]:
        parts = self.keys.parse(key)
        topic = "/" + "/".join(parts) if parts else "/undecodable"
        try:
            return self._records(parts, topic, payload, wall_s)
        except (DecodeError, msgspec.DecodeError, msgspec.ValidationError) as exc:
            return [self.raw(key, payload, f"{type(exc).__name__}: {exc}")]

    def raw(self, key: str, payload: bytes, why: str) -> Record:
        rec = RawRecord(key, base64.b64encode(payload).decode(), why[:300])
        return Record("/undecodable", "undecodable", msgspec.json.encode(rec))

    def _records(self, parts: tuple[str, ...], topic: str, payload: bytes, wall_s: float
                 ) -> list[Record]:
        enc = msgspec.json.encode
        if len(parts) == 3 and parts[0] == "uav" and parse_uav(parts[1]) is not None:
            uav, fam = int(parts[1]), parts[2]
            if fam == "state":
                # recorded as it was said; the recording's own checks are the daemons' (a
                # state older than the decoder's window still decodes for the record)
                s = self._state.decode(payload, uav, wall_s)
                rec = StateRecord(s.uav, s.state, m.MissionState.name_of(s.state), s.lat_deg,
                                  s.lon_deg, s.alt_m)
                out = [Record(topic, "state", enc(rec))]
                if s.lat_deg is not None and s.lon_deg is not None:
                    fix = {"timestamp": _stamp(wall_s), "frame_id": f"uav{uav}",
                           "latitude": s.lat_deg, "longitude": s.lon_deg,
                           "altitude": s.alt_m or 0.0, "position_covariance": [0.0] * 9,
                           "position_covariance_type": 0}
                    out.append(Record(f"/uav/{uav}/location", "location", enc(fix), True))
                return out
            if fam in ("telemetry", "event", "ack", "work"):
                msg = msgspec.msgpack.decode(payload, type=_TYPES[fam])
                out = [Record(topic, fam, enc(msg))]
                if fam == "event":
                    log = {"timestamp": _stamp(msg.stamp_s), "level": _LEVEL.get(msg.kind, 2),
                           "message": f"{msg.kind}: {msg.text}" if msg.text else msg.kind,
                           "name": f"uav{msg.uav}", "file": "", "line": 0}
                    out.append(Record("/log", "log", enc(log), True))
                return out
        if len(parts) >= 3 and parts[:2] == ("gcs", "command"):
            if parts[2:] == ("zone", "clear"):
                return [Record(topic, "zone_clear", enc(msgspec.msgpack.decode(
                    payload, type=zm.Clear)))]
            return [Record(topic, "command", enc(msgspec.msgpack.decode(payload,
                                                                         type=m.Command)))]
        if len(parts) == 4 and parts[0] == "zone" and parts[2] in ("lease", "held"):
            return [Record(topic, "lease", enc(msgspec.msgpack.decode(
                payload, type=_TYPES["lease"])))]
        raise DecodeError("bad_key", f"no channel for key {'/'.join(parts) or '?'}")

    def alive(self, key: str, present: bool) -> Record:
        parts = self.keys.parse(key)
        uav = parse_uav(parts[1]) if len(parts) >= 2 else None
        rec = AliveRecord(key, uav, len(parts) == 3 and parts[2] == "worker", present)
        return Record("/alive", "alive", msgspec.json.encode(rec))
