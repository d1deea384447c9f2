"""The fleet view: who is alive, stale, lost or unknown, and what each drone last said.

Pure: fed with liveliness changes, decoded messages and ``now`` (monotonic seconds); no I/O.
The peer daemon and the ground station both keep one.

Status of a roster drone:
- ``unknown``: never seen (no token, no message, and nobody reported it);
- ``alive``:   its daemon's liveliness token is present and its last compact state is at most
  ``stale_after_s`` old (or the token appeared less than that ago);
- ``stale``:   the token is present but the state is older (a hung or overloaded drone);
- ``lost``:    it was seen, and its token is gone (crash, power-off, out of range: zenoh drops
  a silent peer's token after the transport lease).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fleet.mavlink.state import CompactState
from fleet.wire.messages import MemberView, MissionState, Telemetry


@dataclass
class Member:
    uav: int
    token: bool = False
    worker_token: bool = False
    seen: bool = False
    token_since: float | None = None
    last_state_t: float | None = None
    state: CompactState | None = None
    telemetry: Telemetry | None = None
    telemetry_t: float | None = None
    reported_seen: bool = False  # another drone's view says it saw this one


@dataclass
class View:
    roster: list[int]
    stale_after_s: float
    members: dict[int, Member] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for uav in self.roster:
            self.members.setdefault(uav, Member(uav))

    def on_token(self, uav: int, present: bool, now: float) -> None:
        m = self.members.get(uav)
        if m is None:
            return
        if present and not m.token:
            m.token_since = now
        m.token = present
        m.seen = m.seen or present

    def on_worker_token(self, uav: int, present: bool) -> None:
        if uav in self.members:
            self.members[uav].worker_token = present

    def on_state(self, s: CompactState, now: float) -> None:
        m = self.members.get(s.uav)
        if m is None:
            return
        m.state, m.last_state_t, m.seen = s, now, True

    def on_telemetry(self, t: Telemetry, now: float) -> None:
        m = self.members.get(t.uav)
        if m is None:
            return
        m.telemetry, m.telemetry_t, m.seen = t, now, True

    def on_remote_view(self, members: list[MemberView]) -> None:
        """Merge what another drone saw: it can tell us that a drone we never met existed."""
        for mv in members:
            m = self.members.get(mv.uav)
            if m is not None and mv.status != "unknown":
                m.reported_seen = True

    def age_s(self, uav: int, now: float) -> float | None:
        m = self.members[uav]
        ref = m.last_state_t if m.last_state_t is not None else m.token_since
        return None if ref is None else max(0.0, now - ref)

    def status(self, uav: int, now: float) -> str:
        m = self.members[uav]
        if m.token:
            age = self.age_s(uav, now)
            return "alive" if age is not None and age <= self.stale_after_s else "stale"
        if m.seen or m.reported_seen:
            return "lost"
        return "unknown"

    def member_view(self, uav: int, now: float) -> MemberView:
        m = self.members[uav]
        s, t = m.state, m.telemetry
        return MemberView(
            uav=uav,
            status=self.status(uav, now),
            age_s=self.age_s(uav, now),
            state=s.state if s else MissionState.NO_WORKER,
            worker_alive=m.worker_token,
            lat_deg=s.lat_deg if s else None,
            lon_deg=s.lon_deg if s else None,
            alt_m=s.alt_m if s else None,
            battery_pct=t.battery_pct if t else None,
            bad_input=dict(t.bad_input) if t else {},
            delivered=t.delivered if t else 0,
        )

    def snapshot(self, now: float) -> list[MemberView]:
        return [self.member_view(uav, now) for uav in self.roster]
