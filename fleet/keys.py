"""Every zenoh key expression the fleet uses, built and parsed in this one module.

Fleet network (between drones and the ground station):

    fleet/<fleet>/alive/<uav>                 liveliness token of the drone's peer daemon
    fleet/<fleet>/alive/<uav>/worker          liveliness token of its worker (mirrored by the daemon)
    fleet/<fleet>/uav/<uav>/state             compact state, signed MAVLink 2 FLEET_STATE, 10 Hz
    fleet/<fleet>/uav/<uav>/telemetry         msgspec Telemetry, 2 Hz
    fleet/<fleet>/uav/<uav>/event             msgspec Event, on event
    fleet/<fleet>/uav/<uav>/view              queryable: the daemon's view of the fleet (msgspec)
    fleet/<fleet>/uav/<uav>/ack               msgspec CommandAck: the daemon's answer to an
                                              operator command (fleet.peer.commands), on command
    fleet/<fleet>/uav/<uav>/work              work sharing: the drone's Progress, Claim, ClaimReply,
                                              Adopt (fleet.mission.sharing_messages), on change
    fleet/<fleet>/zone/<zone>/vote/<uav>      queryable: the drone's drop-zone voter
    fleet/<fleet>/zone/<zone>/lease           lease announcements (grants, renewals, releases)
    fleet/<fleet>/gcs/command/<verb>          operator commands (msgspec Command: start, hold,
                                              resume, go_home, land, abort), answered on uav/*/ack
    fleet/<fleet>/gcs/command/zone/clear      operator zone clear (consensus Clear), answered
                                              on uav/*/ack too

A drone writes only under its own ``uav/<uav>``, ``alive/<uav>`` and ``vote/<uav>`` keys, so
access control can pin each family to one certificate.

Local interface (worker <-> its own daemon, on a separate zenoh session over a Unix socket
that never joins the fleet network):

    local/worker/report        worker -> daemon: mission state, position, telemetry
    local/worker/alive         liveliness token of the worker
    local/daemon/alive         liveliness token of the daemon (the worker fences on its loss)
    local/worker/event         worker -> daemon: an event to publish on the drone's event key
    local/fleet/view           daemon -> worker: the fleet view (also a queryable)
    local/fleet/command        daemon -> worker: operator commands addressed to this drone
    local/worker/ack           worker -> daemon: its answer to one (WorkerAck)
    local/worker/work          worker -> daemon: a work-sharing message to publish (fleet.peer.work)
    local/fleet/work           daemon -> worker: a work-sharing message from a peer
    local/zone/<zone>/...      lease requests and answers (see fleet.consensus)
"""

from __future__ import annotations

from dataclasses import dataclass

ROOT = "fleet"


@dataclass(frozen=True)
class Keys:
    fleet: str

    @property
    def base(self) -> str:
        return f"{ROOT}/{self.fleet}"

    def alive(self, uav: int | str) -> str:
        return f"{self.base}/alive/{uav}"

    def worker_alive(self, uav: int | str) -> str:
        return f"{self.base}/alive/{uav}/worker"

    def alive_all(self) -> str:
        return f"{self.base}/alive/**"

    def uav(self, uav: int | str, topic: str) -> str:
        return f"{self.base}/uav/{uav}/{topic}"

    def uav_all(self, topic: str) -> str:
        return f"{self.base}/uav/*/{topic}"

    def vote(self, zone: str, uav: int | str) -> str:
        return f"{self.base}/zone/{zone}/vote/{uav}"

    def lease(self, zone: str) -> str:
        return f"{self.base}/zone/{zone}/lease"

    def command(self, verb: str) -> str:
        return f"{self.base}/gcs/command/{verb}"

    def ack(self, uav: int | str) -> str:
        """A drone's answers to operator commands (every command family, zone clear too)."""
        return f"{self.base}/uav/{uav}/ack"

    def command_all(self) -> str:
        return f"{self.base}/gcs/command/**"

    def parse(self, key: str) -> tuple[str, ...]:
        """The parts of ``key`` after ``fleet/<fleet>/``; empty when it is not ours."""
        prefix = self.base + "/"
        if not key.startswith(prefix):
            return ()
        return tuple(key[len(prefix):].split("/"))


def parse_uav(part: str) -> int | None:
    """A uav id from a key chunk, or None when the chunk is not a plain positive integer."""
    if not part.isdigit() or len(part) > 5:
        return None
    v = int(part)
    return v if 1 <= v <= 65535 else None


class LocalKeys:
    REPORT = "local/worker/report"
    WORKER_ALIVE = "local/worker/alive"
    EVENT = "local/worker/event"
    DAEMON_ALIVE = "local/daemon/alive"
    VIEW = "local/fleet/view"
    COMMAND = "local/fleet/command"
    ACK = "local/worker/ack"
    WORK_OUT = "local/worker/work"
    WORK_IN = "local/fleet/work"

    @staticmethod
    def zone(zone: str, topic: str) -> str:
        return f"local/zone/{zone}/{topic}"
