"""What the replay tests share: a recorder's closing statistics, a channel's sequence as a
replay must reproduce it, and the wait until a replay's recording holds every replayed message."""

from __future__ import annotations

import json
from pathlib import Path

from fleet.gcs import mcapio
from tests.wait import wait_for

NOT_REPLAYED = ("command", "zone_clear", "lease")  # a replay never says these again


def recorder_stats(proc) -> dict:
    """The JSON line ``fleet gcs record`` prints when it stops."""
    lines = [ln for ln in Path(proc.log_path).read_text().splitlines()
             if ln.startswith('{"recording"')]
    assert lines, proc.log()
    return json.loads(lines[-1])


def sequence(msgs, topic: str) -> list:
    """``topic``'s messages as a replay must reproduce them (tokens as (uav, worker, alive); a
    location without the time its state arrived, which is the replay's own)."""
    out = []
    for x in msgs:
        if x.topic == topic:
            d = x.json()
            if x.kind == "alive":
                d = (d["uav"], d["worker"], d["alive"])
            elif x.kind == "location":
                d.pop("timestamp")
            out.append(d)
    return out


def wait_recorded(path: str, rec: mcapio.Recording, timeout_s: float = 15.0) -> None:
    """Until the recording at ``path`` (flushed about every second) holds as many messages on
    every replayed channel as ``rec`` does: the last puts of a replay reached its recorder."""
    kinds = {x.topic: x.kind for x in rec.messages}
    want = {t: n for t, n in rec.topics().items() if kinds[t] not in NOT_REPLAYED}

    def recorded_all() -> bool:
        try:
            have = mcapio.read(path).topics()
        except Exception:  # noqa: BLE001 (nothing flushed yet, or a chunk half written)
            return False
        return all(have.get(t, 0) >= n for t, n in want.items())
    wait_for(recorded_all, timeout_s, f"every replayed message in {path}", 0.2)
