"""Checks a run of the lease: physical inside-intervals, FCFS order, liveness, minority entries.

A drone is inside from its Entered effect until it physically leaves (on its worker's own
timer, on MustExit, or at its deadline after a crash).  The checker is fed by the simulator and
later by the process-level tests' enter/exit logs; it holds no protocol knowledge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fleet.wire.zone import ReqRef


@dataclass
class Checker:
    n: int
    lease_s: float
    quiet_from: float = 0.0
    inside: dict[int, float] = field(default_factory=dict)
    pending: dict[int, tuple[float, ReqRef | None]] = field(default_factory=dict)
    intervals: list[tuple[float, float, int]] = field(default_factory=list)
    overlaps: list[str] = field(default_factory=list)
    late_exits: list[str] = field(default_factory=list)
    minority_entries: list[str] = field(default_factory=list)
    starved: list[str] = field(default_factory=list)
    inversions: int = 0  # entered while an earlier request (by HLC, uav) was still waiting
    real_time_inversions: int = 0  # the same, by true request time
    entries: int = 0
    quiet_entries: dict[int, int] = field(default_factory=dict)
    waits: list[float] = field(default_factory=list)
    messages: dict[str, int] = field(default_factory=dict)

    def request(self, uav: int, t: float, req: ReqRef | None) -> None:
        self.pending[uav] = (t, req)

    def enter(self, uav: int, t: float, epoch: int, req: ReqRef | None, minority: bool,
              faulty: bool) -> None:
        self.entries += 1
        if self.inside:
            self.overlaps.append(f"t={t:.3f}: uav {uav} (epoch {epoch}) entered while "
                                 f"{sorted(self.inside)} inside")
        if minority:
            self.minority_entries.append(f"t={t:.3f}: uav {uav} entered from a minority side")
        self.inside[uav] = t
        mine = self.pending.pop(uav, None)
        if mine is not None:
            self.waits.append(t - mine[0])
            for other_t, other_req in self.pending.values():
                if req is not None and other_req is not None and other_req < req:
                    self.inversions += 1
                if other_t < mine[0]:
                    self.real_time_inversions += 1
        if t >= self.quiet_from:
            self.quiet_entries[uav] = self.quiet_entries.get(uav, 0) + 1

    def exit(self, uav: int, t: float, deadline_t: float) -> None:
        start = self.inside.pop(uav, None)
        if start is None:
            return
        self.intervals.append((start, t, uav))
        if t > deadline_t + 1e-9:
            self.late_exits.append(f"t={t:.3f}: uav {uav} left {t - deadline_t:.3f} s late")

    def crash(self, uav: int) -> None:
        self.pending.pop(uav, None)

    def finish(self, t: float, waiting: dict[int, float | None], max_wait_s: float | None = None
               ) -> None:
        limit = max_wait_s if max_wait_s is not None else self.n * 2.0 * self.lease_s
        for uav, since in waiting.items():
            if since is not None and t - max(since, self.quiet_from) > limit:
                self.starved.append(f"uav {uav} waiting since t={since:.3f} at end t={t:.3f}")
        for uav in waiting:
            if not self.quiet_entries.get(uav):
                self.starved.append(f"uav {uav} never entered in the fault-free tail")

    def problems(self) -> list[str]:
        return self.overlaps + self.late_exits + self.minority_entries + self.starved

    def summary(self) -> dict[str, object]:
        waits = sorted(self.waits) or [0.0]
        return {
            "entries": self.entries, "overlaps": len(self.overlaps),
            "inversions": self.inversions, "real_time_inversions": self.real_time_inversions,
            "minority_entries": len(self.minority_entries), "starved": len(self.starved),
            "wait_p50_s": round(waits[len(waits) // 2], 3), "wait_max_s": round(waits[-1], 3),
            "messages": dict(self.messages),
        }
