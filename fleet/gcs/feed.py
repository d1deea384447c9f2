"""The fleet's live picture as a stream: what the live map (and any other view) reads.

:func:`pictures` yields :meth:`fleet.gcs.observer.Observer.snapshot` (drones with status,
``age_s``, state, position, battery; zones; the last events; the alerts of
:mod:`fleet.gcs.alerts`) every ``period_s`` until ``stop`` is set, raising if the observer's
thread died.  It never waits on a drone: a snapshot only reads what the observer holds.
Commands with answers are :func:`fleet.gcs.command.command`.
"""

from __future__ import annotations

import threading
from typing import Any, Iterator

from fleet.gcs.observer import Observer


def pictures(obs: Observer, period_s: float, stop: threading.Event,
             events: int = 50) -> Iterator[dict[str, Any]]:
    while not stop.is_set():
        obs.check()
        yield obs.snapshot(events)
        stop.wait(period_s)
