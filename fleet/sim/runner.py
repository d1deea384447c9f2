"""One thread steps every simulated vehicle of a process: a selector over their sockets and a
fixed-rate physics tick.  When the loop falls behind it catches up a few steps, then drops the
rest and counts it, so ``statistics()`` says whether the run kept real time."""

from __future__ import annotations

import selectors
import threading
import time
from dataclasses import dataclass

from fleet import log
from fleet.sim.vehicle import SimVehicle

_log = log.get("fleet.sim.runner")
CATCH_UP_TICKS = 25  # at most 0.25 s of physics in one go


@dataclass
class RunnerStats:
    ticks: int = 0
    late_ticks: int = 0  # started more than one period after they were due
    dropped_ticks: int = 0  # skipped to catch up with the wall clock
    max_lag_s: float = 0.0

    def keeps_real_time(self) -> bool:
        """No tick given up, and at most 5 % started more than one period late (a shared
        machine stalls a process now and then; a caught-up stall is not a loss)."""
        return self.ticks > 0 and self.dropped_ticks == 0 and self.late_ticks <= 0.05 * self.ticks


class Runner:
    def __init__(self, vehicles: list[SimVehicle], rate_hz: float = 100.0,
                 clock=time.monotonic) -> None:
        self.vehicles = vehicles
        self.dt = 1.0 / rate_hz
        self.clock = clock
        self.stats = RunnerStats()
        self._sel = selectors.DefaultSelector()
        for v in vehicles:
            if v.sock is not None:  # a recorder stepped with the vehicles has no socket
                self._sel.register(v.sock, selectors.EVENT_READ, v)
            if v.gripper is not None:
                self._sel.register(v.gripper.fd, selectors.EVENT_READ, v.gripper)

    def statistics(self) -> RunnerStats:
        return self.stats

    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Run until ``stop`` is set (or for ``duration_s``)."""
        start = self.clock()
        next_tick = start
        st = self.stats
        while not stop.is_set():
            now = self.clock()
            if duration_s is not None and now - start >= duration_s:
                break
            for key, _ in self._sel.select(max(0.0, next_tick - now)):
                key.data.on_readable(self.clock())
            now = self.clock()
            if now < next_tick:
                continue
            lag = now - next_tick
            if lag > st.max_lag_s:
                st.max_lag_s = lag
            if lag > self.dt:
                st.late_ticks += 1
            for _ in range(CATCH_UP_TICKS):  # catch up a stall, then give up on the rest
                for v in self.vehicles:
                    v.step(next_tick, self.dt)
                st.ticks += 1
                next_tick += self.dt
                if now < next_tick:
                    break
            if now >= next_tick:
                missed = int((now - next_tick) / self.dt) + 1
                st.dropped_ticks += missed
                next_tick += missed * self.dt
            now = self.clock()
            for v in self.vehicles:
                v.send_due(now)

    def run_then_close(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """:meth:`run`, then log the statistics and :meth:`close`, whatever ended the run."""
        try:
            self.run(stop, duration_s)
        finally:
            st = self.stats
            _log.info("stopped: %d ticks, %d late, %d dropped, max lag %.1f ms", st.ticks,
                      st.late_ticks, st.dropped_ticks, st.max_lag_s * 1000)
            self.close()

    def close(self) -> None:
        self._sel.close()
        for v in self.vehicles:
            v.close()
