"""The one wait of the test suite: poll a condition until it holds, with a deadline."""

from __future__ import annotations

import time
from typing import Callable


def wait_for(cond: Callable[[], object], timeout_s: float, what: str, every_s: float = 0.02):
    """Poll ``cond`` until it returns something truthy (returned); fail naming ``what`` after
    ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(every_s)
