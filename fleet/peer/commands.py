"""The daemon's command desk: operator commands in, each answered once per id, applied once.

The ground station puts a :class:`~fleet.wire.messages.Command` on ``fleet/<f>/gcs/command/<verb>``
and resends it (same ``cmd_id``) until the addressed drones answer.  For a command addressed to
this drone the desk:

* answers a copy of an id it has already answered with the same answer, ``duplicate=True``
  (never forwarding it again: a command is applied once however often it arrives);
* ignores a copy of an id still waiting for the worker's answer;
* answers ``not_applicable`` itself when no worker is attached;
* otherwise forwards it to the worker (``local/fleet/command``), which judges it in its own
  state (:mod:`fleet.worker.operator`) and answers on ``local/worker/ack``; the desk publishes
  that answer on ``fleet/<f>/uav/<uav>/ack``, this drone's own key.  A worker that does not
  answer within :data:`WORKER_ANSWER_S` gets a ``refused`` "worker did not answer" for it.

A command without a ``cmd_id`` (an older ground station, ``fleet sim mission``'s go-home) is
forwarded every time and not answered.  Owner thread only (the daemon's inbox handlers and
timer); pure apart from the two put functions it is given.
"""

from __future__ import annotations

import collections
from typing import Callable

from fleet import log
from fleet.wire import messages as m
from fleet.errors import DecodeError

_log = log.get("fleet.peer")
WORKER_ANSWER_S = 2.0
REMEMBERED = 512  # answered command ids kept for duplicates (a few a minute come)


class CommandDesk:
    def __init__(self, uav: int, publish_ack: Callable[[m.CommandAck], None],
                 forward: Callable[[bytes], None], wall: Callable[[], float]) -> None:
        self.uav = uav
        self._publish, self._forward, self._wall = publish_ack, forward, wall
        self.answered: collections.OrderedDict[str, m.CommandAck] = collections.OrderedDict()
        self.pending: dict[str, tuple[m.Command, float]] = {}
        self.counts: collections.Counter[str] = collections.Counter()
        self._about: dict[str, tuple[list[int], str]] = {}  # cmd_id -> (addressed, operator)

    def on_command(self, cmd: m.Command, payload: bytes, worker_alive: bool, state: int,
                   now: float) -> None:
        """An accepted command from the fleet network (any address)."""
        if not cmd.addressed_to(self.uav):
            return
        if not cmd.cmd_id:
            self.counts["forwarded"] += 1
            self._forward(payload)
            return
        done = self.answered.get(cmd.cmd_id)
        if done is not None:
            self.counts["duplicates"] += 1
            self._publish(m.CommandAck(**{**_fields(done), "duplicate": True,
                                          "stamp_s": self._wall()}))
            return
        if cmd.cmd_id in self.pending:
            self.counts["duplicates"] += 1
            return
        _log.info("operator command %s (%s)", cmd.verb, cmd.cmd_id, extra={"uav": self.uav})
        self._about[cmd.cmd_id] = ([cmd.uav] if cmd.uav is not None else list(cmd.uavs),
                                   cmd.operator)
        if not worker_alive:
            self._answer(cmd.cmd_id, cmd.verb, "not_applicable", "no worker attached", state)
            return
        self.pending[cmd.cmd_id] = (cmd, now)
        self.counts["forwarded"] += 1
        self._forward(payload)

    def on_worker_ack(self, payload: bytes, intake_drop) -> None:
        """The worker's answer on ``local/worker/ack``."""
        try:
            wa = m.decode(payload, m.WorkerAck)
        except DecodeError as exc:
            intake_drop("local", exc.kind, "worker", exc.detail)
            return
        if wa.result not in m.ACK_RESULTS:
            intake_drop("local", "wrong_schema", "worker", f"ack result {wa.result!r}")
            return
        if self.pending.pop(wa.cmd_id, None) is None:
            self.counts["late_worker_acks"] += 1  # answered already (timed out or worker lost)
            return
        self._answer(wa.cmd_id, wa.verb, wa.result, wa.why, wa.state)

    def tick(self, now: float, state: int) -> None:
        for cid, (cmd, t) in list(self.pending.items()):
            if now - t >= WORKER_ANSWER_S:
                del self.pending[cid]
                self._answer(cid, cmd.verb, "refused",
                             f"worker did not answer in {WORKER_ANSWER_S:g} s", state)

    def worker_lost(self, state: int) -> None:
        for cid, (cmd, _) in list(self.pending.items()):
            del self.pending[cid]
            self._answer(cid, cmd.verb, "not_applicable", "worker lost", state)

    def _answer(self, cmd_id: str, verb: str, result: str, why: str, state: int) -> None:
        addressed, operator = self._about.pop(cmd_id, ([], ""))
        ack = m.CommandAck(uav=self.uav, cmd_id=cmd_id, verb=verb, result=result,
                           stamp_s=self._wall(), why=why, state=state, addressed=addressed,
                           operator=operator)
        self.answered[cmd_id] = ack
        while len(self.answered) > REMEMBERED:
            self.answered.popitem(last=False)
        self.counts[result] += 1
        self._publish(ack)

    def statistics(self) -> dict[str, int]:
        return {f"commands.{k}": v for k, v in self.counts.items()}


def _fields(msg: m.CommandAck) -> dict:
    return {f: getattr(msg, f) for f in msg.__struct_fields__}
