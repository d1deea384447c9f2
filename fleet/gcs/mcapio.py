"""Reading a fleet recording back: every message with its channel, from a whole file or from one
cut off (SIGKILL, power loss) before its summary was written.

A complete file is read through its index (``mcap``'s seeking reader).  One without a summary is
read record by record until the data stops making sense (a chunk half written), keeping every
message of the chunks before it; :attr:`Recording.complete` says which it was.  Used by replay,
plots and the tests.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Metadata
from mcap.stream_reader import StreamReader
from mcap.reader import NonSeekingReader, SeekingReader

from fleet.errors import FleetError


class RecordingError(FleetError):
    pass


@dataclass(frozen=True)
class Msg:
    topic: str
    kind: str
    derived: bool
    log_ns: int
    data: bytes
    schema: str

    def json(self) -> Any:
        return json.loads(self.data)


@dataclass
class Recording:
    path: str
    messages: list[Msg] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = True

    @property
    def fleet(self) -> str:
        return self.metadata.get("fleet.recording", {}).get("fleet", "")

    def topics(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in self.messages:
            out[m.topic] = out.get(m.topic, 0) + 1
        return out

    def of_kind(self, kind: str) -> list[Msg]:
        return [m for m in self.messages if m.kind == kind]


def _msg(schema, channel, message) -> Msg:
    meta = channel.metadata or {}
    return Msg(channel.topic, meta.get("kind", ""), meta.get("derived") == "true",
               message.log_time, message.data, schema.name if schema else "")


def read(path: str) -> Recording:
    rec = Recording(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise RecordingError(f"cannot read recording {path}: {exc}") from None
    with fh:
        try:
            reader = SeekingReader(fh)
            if reader.get_summary() is None:
                raise McapError("no summary")
            rec.messages = [_msg(*t) for t in reader.iter_messages(log_time_order=True)]
            rec.metadata = {md.name: dict(md.metadata) for md in reader.iter_metadata()}
            return rec
        except Exception:  # noqa: BLE001 (no footer or summary: read it record by record)
            pass
        fh.seek(0)
        rec.complete = False
        try:
            for t in NonSeekingReader(fh).iter_messages(log_time_order=False):
                rec.messages.append(_msg(*t))
        except Exception:  # noqa: BLE001 (the cut-off end of the file: keep what came before)
            pass
        if not rec.messages and fh.seek(0, 2) < 8:
            raise RecordingError(f"{path} is not an MCAP recording (empty)")
        rec.messages.sort(key=lambda m: m.log_ns)
        fh.seek(0)
        try:
            for r in StreamReader(fh).records:
                if isinstance(r, Metadata):
                    rec.metadata[r.name] = dict(r.metadata)
        except Exception:  # noqa: BLE001 (same cut-off end)
            pass
    return rec
