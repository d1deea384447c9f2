"""Every zenoh key expression the fleet uses, built and parsed here (README, "Key expressions").

Fleet network; a drone writes only under its own ``uav/<uav>``, ``alive/<uav>``, ``vote/<uav>``,
``lease/<uav>`` and ``held/<uav>`` keys, so access control pins each to one certificate:

    fleet/<fleet>/alive/<uav>[/worker]        liveliness tokens of the daemon and its worker
    fleet/<fleet>/uav/<uav>/state             compact state, signed MAVLink 2 FLEET_STATE, 10 Hz
    fleet/<fleet>/uav/<uav>/telemetry|event   msgspec Telemetry (2 Hz), Event (on event)
    fleet/<fleet>/uav/<uav>/view              queryable: the daemon's view of the fleet
    fleet/<fleet>/uav/<uav>/ack               CommandAck: the daemon's answer to a command
    fleet/<fleet>/uav/<uav>/work              work sharing (fleet.wire.work)
    fleet/<fleet>/zone/<zone>/vote/<uav>      queryable: the drone's drop-zone voter
    fleet/<fleet>/zone/<zone>/lease/<uav>     Released / Yielded notes (every daemon listens)
    fleet/<fleet>/zone/<zone>/held/<uav>      Held: grants and renewals, for observers only
    fleet/<fleet>/gcs/command/<verb>          operator commands (start, hold, resume, go_home,
                                              land, abort), answered on uav/*/ack
    fleet/<fleet>/gcs/command/zone/clear      operator zone clear, answered on uav/*/ack too

Local interface (worker <-> its own daemon, over a Unix socket, never on the fleet network):

    local/worker/report|event|ack|work     worker -> daemon: state, events, command answers,
                                           work-sharing messages to publish
    local/worker/alive, local/daemon/alive liveliness of each (the worker fences on the daemon's)
    local/fleet/view|command|work          daemon -> worker: the fleet view (also a queryable),
                                           commands addressed to this drone, peers' work messages
    local/zone/<zone>/...                  lease requests and answers (fleet.peer.zone)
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
