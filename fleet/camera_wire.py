"""The frame transport between a camera and the worker: one header, then the pixels.

A stream socket (a Unix socket, or TCP on 127.0.0.1) carries frames one after another, each a
fixed 32-byte little-endian header and ``width * height * channels`` bytes of BGR uint8 pixels:

    magic "FLCF", version u16, channels u16, seq u64, capture_s f64, width u16, height u16,
    nbytes u32

``capture_s`` is the instant the frame was exposed, on the host's ``CLOCK_MONOTONIC`` (the
worker's ``time.monotonic()``); ``seq`` grows by one per frame the camera took, so a gap is a
frame the camera dropped.  The same layout serves the simulator's renderer
(:mod:`fleet.sim.camera_server`) and any bridge from a real camera.  Pure packing and one
blocking reader; no threads here.
"""

from __future__ import annotations

import socket
import struct

import numpy as np

from fleet.errors import FleetError

MAGIC = b"FLCF"
VERSION = 1
HEADER = struct.Struct("<4sHHQdHHI")
MAX_BYTES = 4096 * 4096 * 3


class FrameWireError(FleetError):
    """A stream that is not (or no longer) a frame stream: the reader drops the connection."""


def pack_header(seq: int, capture_s: float, image: np.ndarray) -> bytes:
    h, w = image.shape[:2]
    ch = 1 if image.ndim == 2 else image.shape[2]
    return HEADER.pack(MAGIC, VERSION, ch, seq, capture_s, w, h, image.nbytes)


def _recv_exact(sock: socket.socket, view: memoryview) -> bool:
    """Fill ``view``; False when the peer closed the stream before the first byte."""
    got = 0
    while got < len(view):
        n = sock.recv_into(view[got:])
        if n == 0:
            if got == 0:
                return False
            raise FrameWireError(f"stream ended inside a frame ({got} of {len(view)} bytes)")
        got += n
    return True


def read_frame(sock: socket.socket) -> tuple[int, float, np.ndarray] | None:
    """Block for the next frame: (seq, capture_s, image), or None when the peer closed."""
    head = bytearray(HEADER.size)
    if not _recv_exact(sock, memoryview(head)):
        return None
    magic, version, ch, seq, capture_s, w, h, nbytes = HEADER.unpack(head)
    if magic != MAGIC or version != VERSION:
        raise FrameWireError(f"bad frame header: magic {magic!r}, version {version}")
    if ch not in (1, 3) or nbytes != w * h * ch or not 0 < nbytes <= MAX_BYTES:
        raise FrameWireError(f"bad frame size: {w}x{h}x{ch} with {nbytes} bytes")
    buf = bytearray(nbytes)
    if not _recv_exact(sock, memoryview(buf)):
        raise FrameWireError("stream ended after a header")
    shape = (h, w) if ch == 1 else (h, w, ch)
    return seq, capture_s, np.frombuffer(buf, np.uint8).reshape(shape)


def connect(address: str, timeout_s: float = 1.0) -> socket.socket:
    """A connected stream socket: ``address`` is a Unix socket path or a TCP port on 127.0.0.1."""
    if address.isdigit():
        return socket.create_connection(("127.0.0.1", int(address)), timeout_s)
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout_s)
    try:
        sock.connect(address)
    except OSError:
        sock.close()
        raise
    return sock


def listen(address: str) -> socket.socket:
    """The camera's side: a listening socket on a Unix path (replacing a stale one) or port."""
    import os

    if address.isdigit():
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", int(address)))
    else:
        if os.path.exists(address):
            os.unlink(address)
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.bind(address)
    sock.listen(2)
    return sock
