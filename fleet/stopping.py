"""How every long-running `fleet` command stops: a signal asks, a deadline makes sure.

``stop = on_stop_signals("worker")`` returns an event that the first SIGTERM, SIGINT or SIGHUP
sets (``action`` instead runs a callback, as the peer daemon's ``stop``).  From that moment the
process has ``grace_s`` for its orderly stop (threads joined, links and sessions closed); a
watchdog then logs that the stop hung and ends the process with ``EXIT_FAILED``, so a hung
close (a zenoh session whose peer is gone, a camera socket nobody writes) can never leave a
process behind its launcher or its service manager.  A second signal ends it at once.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from typing import Callable

from fleet.errors import EXIT_FAILED

_log = logging.getLogger("fleet.stopping")
SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
GRACE_S = 5.0


def _hard_exit(who: str, why: str) -> None:
    _log.error("%s: %s; exiting now", who, why)
    for h in logging.getLogger("fleet").handlers + logging.getLogger().handlers:
        try:
            h.flush()
        except Exception:  # a closed stream must not stop the exit
            pass
    os._exit(EXIT_FAILED)


def on_stop_signals(who: str, action: Callable[[], None] | None = None,
                    grace_s: float = GRACE_S) -> threading.Event:
    """Install the handlers (main thread only); return the event the first signal sets."""
    stop = threading.Event()
    asked: list[int] = []

    def watchdog() -> None:
        _hard_exit(who, f"the orderly stop took longer than {grace_s:g} s")

    def handler(signum: int, _frame: object) -> None:
        if asked:
            _hard_exit(who, f"{signal.Signals(signum).name} again while stopping")
        asked.append(signum)
        timer = threading.Timer(grace_s, watchdog)
        timer.daemon = True
        timer.start()
        stop.set()
        if action is not None:
            action()

    for s in SIGNALS:
        signal.signal(s, handler)
    return stop
