"""``python -m tests.faults.state_rates FLEET_FILE SECONDS``: join as the fleet file's ground
station joins and print, as JSON, how many compact states per second each drone's key brought
over ``SECONDS`` (run inside a namespace with ``ip netns exec``)."""

from __future__ import annotations

import json
import sys
import time
from collections import Counter


def main(path: str, seconds: float) -> int:
    from fleet import config
    from fleet.keys import Keys
    from fleet.peer import zconf
    from fleet.trust.files import default_operator

    cfg = config.load(path)
    keys = Keys(cfg.fleet)
    session = zconf.open_session(cfg, default_operator(cfg), cfg.gcs_session(), "state rates")
    seen: Counter[int] = Counter()
    on = [False]

    def cb(sample) -> None:
        if on[0]:
            seen[int(keys.parse(str(sample.key_expr))[1])] += 1

    sub = session.declare_subscriber(keys.uav_all("state"), zconf.direct(cb))
    try:
        time.sleep(1.0)  # the subscription reaches the routers
        on[0] = True
        t0 = time.monotonic()
        time.sleep(seconds)
        on[0] = False
        dt = time.monotonic() - t0
    finally:
        sub.undeclare()
        session.close()
    print(json.dumps({str(u): round(seen[u] / dt, 2) for u in cfg.roster}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], float(sys.argv[2])))
