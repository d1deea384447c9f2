"""Operator commands with answers: send one, collect every addressed daemon's acknowledgement.

:func:`send` is the library call (``fleet gcs command``, ``fleet zone clear`` and the live map use
it): it subscribes to the answers first (``fleet/<f>/uav/*/ack``, :class:`~fleet.wire.messages.CommandAck`),
then puts the command on its key under ``fleet/<f>/gcs/command/...`` and puts the same bytes
again every ``resend_s`` while some addressed drone has not answered, until ``deadline_s``.  The
daemons apply one ``cmd_id`` once and answer every copy, so resending is safe (and a put made
before the session has met a daemon is not lost for good).  The result names every addressed
drone with its answer or ``None`` (no answer by the deadline).
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field

import zenoh

from fleet.wire import messages as m
from fleet.keys import Keys, parse_uav


def close_bounded(session: zenoh.Session, timeout_s: float = 0.5) -> bool:
    """Close ``session``, waiting at most ``timeout_s`` (True: closed).  zenoh closes each TCP
    link with SO_LINGER, and a link to a hung drone holds the close about 10 s: a one-shot
    command prints its answer and leaves the rest of the close to a daemon thread."""
    t = threading.Thread(target=session.close, name="gcs-close", daemon=True)
    t.start()
    t.join(timeout_s)
    return not t.is_alive()


def new_cmd_id() -> str:
    return f"{time.time_ns():x}-{os.getpid():x}-{os.urandom(4).hex()}"


@dataclass
class Outcome:
    verb: str
    cmd_id: str
    addressed: list[int]
    answers: dict[int, m.CommandAck] = field(default_factory=dict)
    copies: int = 0  # how many times the command was put
    duplicates: int = 0  # answers marked duplicate (copies the daemons did not apply again)
    elapsed_s: float = 0.0

    @property
    def silent(self) -> list[int]:
        return [u for u in self.addressed if u not in self.answers]

    @property
    def refused(self) -> list[int]:
        return [u for u, a in sorted(self.answers.items()) if a.result == "refused"]

    def exit_code(self) -> int:
        """0: every drone answered and none refused; 3: one refused; 1: one did not answer."""
        return 1 if self.silent else 3 if self.refused else 0

    def lines(self) -> list[str]:
        out = []
        for u in self.addressed:
            a = self.answers.get(u)
            if a is None:
                out.append(f"uav {u}: NO ANSWER within {self.elapsed_s:.1f} s")
            else:
                st = m.MissionState.name_of(a.state)
                out.append(f"uav {u}: {a.result}" + (f" ({a.why})" if a.why else "")
                           + f" [state {st}]")
        return out

    def to_json(self) -> dict:
        return {"verb": self.verb, "cmd_id": self.cmd_id, "addressed": self.addressed,
                "answers": {str(u): {"result": a.result, "why": a.why, "duplicate": a.duplicate,
                                     "state": m.MissionState.name_of(a.state)}
                            for u, a in sorted(self.answers.items())},
                "silent": self.silent, "copies": self.copies, "duplicates": self.duplicates,
                "elapsed_s": round(self.elapsed_s, 3), "exit_code": self.exit_code()}


def send(session: zenoh.Session, keys: Keys, key: str, payload: bytes, verb: str, cmd_id: str,
         addressed: list[int], deadline_s: float = 3.0, resend_s: float = 0.5,
         repeat: int = 1) -> Outcome:
    """Put ``payload`` on ``key`` (``repeat`` copies at once, then again every ``resend_s`` to
    the drones still silent) and wait up to ``deadline_s`` for every addressed drone's answer."""
    out = Outcome(verb, cmd_id, sorted(addressed))
    lock, done = threading.Lock(), threading.Event()

    def on_ack(sample: zenoh.Sample) -> None:  # callback: decode, store, return
        parts = keys.parse(str(sample.key_expr))
        uav = parse_uav(parts[1]) if len(parts) == 3 else None
        try:
            ack = m.decode(sample.payload.to_bytes(), m.CommandAck)
        except Exception:  # noqa: BLE001 (a bad answer is not one: the drone stays silent)
            return
        if uav is None or ack.uav != uav or ack.cmd_id != cmd_id or uav not in out.addressed:
            return
        with lock:
            out.duplicates += ack.duplicate
            out.answers.setdefault(uav, ack)
            if not out.silent:
                done.set()

    sub = session.declare_subscriber(keys.uav_all("ack"), zenoh.handlers.Callback(
        on_ack, indirect=False))
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                    priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
    t0 = time.monotonic()
    try:
        # a fresh session meets the daemons within a few hundred ms: wait (bounded) for one
        while not pub.matching_status.matching and time.monotonic() - t0 < min(1.0, deadline_s):
            time.sleep(0.01)
        for _ in range(max(1, repeat)):
            pub.put(payload)
            out.copies += 1
        while not done.wait(min(resend_s, max(0.0, deadline_s - (time.monotonic() - t0)))):
            if time.monotonic() - t0 >= deadline_s:
                break
            pub.put(payload)
            out.copies += 1
    finally:
        out.elapsed_s = time.monotonic() - t0
        pub.undeclare()
        sub.undeclare()
    with lock:
        out.answers = dict(out.answers)
    return out


def command(session: zenoh.Session, fleet: str, verb: str, uavs: list[int] | None,
            roster: list[int], deadline_s: float = 3.0, operator: str = "",
            repeat: int = 1, cmd_id: str | None = None) -> Outcome:
    """Send mission command ``verb`` to ``uavs`` (None: every roster drone)."""
    keys = Keys(fleet)
    cmd_id = cmd_id or new_cmd_id()
    cmd = m.Command(verb=verb, stamp_s=time.time(), uav=None, operator=operator,
                    cmd_id=cmd_id, uavs=sorted(uavs) if uavs else [])
    return send(session, keys, keys.command(verb), m.encode(cmd), verb, cmd_id,
                list(uavs) if uavs else list(roster), deadline_s, repeat=repeat)
