"""The ground station's observer thread is guarded: a bug in it ends the program non-zero,
naming the thread (STYLE.md point 10), instead of leaving a frozen picture on screen."""

from __future__ import annotations

import pytest

from fleet.gcs.observer import Observer, ObserverDied
from tests.conftest import wait_for
from tests.fleetfile import make


def test_a_dead_observer_thread_is_raised_naming_it(tmp_path):
    cfg, _ = make(tmp_path, 2)
    obs = Observer(cfg)
    calls = []

    def broken(now):
        calls.append(now)
        raise ZeroDivisionError("a bug")

    obs._update_alerts = broken
    obs.start()
    try:
        wait_for(lambda: obs.failure is not None, 5, "the observer thread to die")
        with pytest.raises(ObserverDied, match="thread gcs-observer died: ZeroDivisionError: a bug"):
            obs.check()
    finally:
        assert obs.close(timeout_s=2.0)
    assert calls
