"""Free loopback ports for tests, chosen OUTSIDE the kernel's ephemeral range.

A port from ``bind(0)`` comes from the ephemeral range, where the very next outgoing connection
(zenoh opens many) may take it before our daemon binds it: "Address already in use".  Ports
below the ephemeral range are only ever taken by an explicit bind.
"""

from __future__ import annotations

import os
import random
import socket

_rng = random.Random(os.getpid() ^ int.from_bytes(os.urandom(4), "little"))
_given: set[int] = set()


def _ephemeral_low() -> int:
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def _bindable(port: int) -> bool:
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_ports(n: int) -> list[int]:
    """``n`` distinct ports, free for TCP and UDP on 127.0.0.1 now, not handed out before by
    this process."""
    low, high = 12000, max(13000, _ephemeral_low() - 1)
    out: list[int] = []
    for _ in range(20 * n + 200):
        p = _rng.randint(low, high)
        if p not in _given and p not in out and _bindable(p):
            out.append(p)
            if len(out) == n:
                _given.update(out)
                return out
    raise RuntimeError(f"no {n} free ports between {low} and {high}")


def free_port() -> int:
    return free_ports(1)[0]
