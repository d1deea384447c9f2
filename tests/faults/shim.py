"""A small seeded UDP shim between zenoh peers: delay, reordering, duplication (and loss).

``tc netem`` is not available on our machines, so this proxy stands in for it.  Each drone
listens on ``udp/127.0.0.1:<real port>``; the shim listens on a port of its own for each drone
and the other drones connect to the shim's port instead.  For every client address the shim
keeps one upstream socket to the real port, so replies find their way back.  Every datagram,
in both directions, is

- delayed by a uniform ``0..delay_ms`` (jitter larger than the gap between packets reorders),
- with probability ``reorder`` held back a further ``reorder_ms`` (so later ones overtake it),
- with probability ``dup`` sent twice (the copy ``dup_ms`` later),
- with probability ``loss`` dropped,

all drawn from one ``random.Random(seed)``: a failing run names its seed, and the same seed
gives the same decisions for the same sequence of datagrams.  One thread does all the I/O
(``selectors`` plus a heap of due sends); :meth:`UdpShim.close` stops it and closes every
socket.  Loopback only: the shim never binds or sends anywhere but 127.0.0.1.
"""

from __future__ import annotations

import heapq
import itertools
import random
import selectors
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass

HOST = "127.0.0.1"


@dataclass(frozen=True)
class Faults:
    delay_ms: float = 0.0
    reorder: float = 0.0
    reorder_ms: float = 40.0
    dup: float = 0.0
    dup_ms: float = 5.0
    loss: float = 0.0


class UdpShim:
    def __init__(self, targets: dict[int, int], faults: Faults, seed: int) -> None:
        """``targets``: drone id -> its real UDP listen port on 127.0.0.1."""
        self.faults, self.seed = faults, seed
        self.rng = random.Random(seed)
        self.stats: Counter[str] = Counter()
        self.sel = selectors.DefaultSelector()
        self.ports: dict[int, int] = {}
        self._front: dict[int, socket.socket] = {}
        self._up: dict[tuple[int, tuple[str, int]], socket.socket] = {}
        self._targets = targets
        self._heap: list[tuple[float, int, socket.socket, bytes, tuple[str, int]]] = []
        self._seq = itertools.count()
        self._stop = threading.Event()
        for uav, _ in targets.items():
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((HOST, 0))
            s.setblocking(False)
            self.ports[uav] = s.getsockname()[1]
            self._front[uav] = s
            self.sel.register(s, selectors.EVENT_READ, ("front", uav, None))
        self._thread = threading.Thread(target=self._run, name="udp-shim", daemon=True)

    def start(self) -> "UdpShim":
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        for s in [*self._front.values(), *self._up.values()]:
            try:
                self.sel.unregister(s)
            except (KeyError, ValueError):
                pass
            s.close()
        self.sel.close()

    def __enter__(self) -> "UdpShim":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def describe(self) -> str:
        return f"udp shim seed={self.seed} {self.faults} stats={dict(self.stats)}"

    # -- the I/O thread -------------------------------------------------------------------------
    def _schedule(self, sock: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
        f, r, now = self.faults, self.rng, time.monotonic()
        self.stats["in"] += 1
        if r.random() < f.loss:
            self.stats["lost"] += 1
            return
        delay = r.uniform(0.0, f.delay_ms) / 1000.0
        if r.random() < f.reorder:
            delay += f.reorder_ms / 1000.0
            self.stats["held_back"] += 1
        heapq.heappush(self._heap, (now + delay, next(self._seq), sock, data, addr))
        if r.random() < f.dup:
            self.stats["duplicated"] += 1
            heapq.heappush(self._heap, (now + delay + f.dup_ms / 1000.0, next(self._seq), sock,
                                        data, addr))

    def _upstream(self, uav: int, client: tuple[str, int]) -> socket.socket:
        key = (uav, client)
        s = self._up.get(key)
        if s is None:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((HOST, 0))
            s.setblocking(False)
            self._up[key] = s
            self.sel.register(s, selectors.EVENT_READ, ("up", uav, client))
        return s

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            while self._heap and self._heap[0][0] <= now:
                _, _, sock, data, addr = heapq.heappop(self._heap)
                try:
                    sock.sendto(data, addr)
                    self.stats["out"] += 1
                except OSError:
                    self.stats["send_error"] += 1
            timeout = 0.05 if not self._heap else max(0.0, min(0.05, self._heap[0][0] - now))
            for key, _ in self.sel.select(timeout):
                kind, uav, client = key.data
                for _ in range(64):
                    try:
                        data, addr = key.fileobj.recvfrom(65536)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        self.stats["recv_error"] += 1
                        break
                    if kind == "front":  # a client -> the drone behind this port
                        up = self._upstream(uav, addr)
                        self._schedule(up, data, (HOST, self._targets[uav]))
                    else:  # the drone's answer -> back to that client through the front
                        self._schedule(self._front[uav], data, client)
