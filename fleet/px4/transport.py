"""Byte transports under the PX4 link: UDP (PX4 SITL, `fleet sim`, mavlink-router) and a serial
port (a Pixhawk's TELEM2 wired to the companion computer).  ``recv()`` waits at most 0.1 s;
``send()`` goes to the autopilot once it is known (UDP learns it from the first heartbeat)."""

from __future__ import annotations

import socket


class UdpTransport:
    def __init__(self, host: str, port: int) -> None:
        self.where = f"UDP {host}:{port}"
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._sock.settimeout(0.1)
        self._remote: tuple[str, int] | None = None

    @property
    def ready(self) -> bool:
        return self._remote is not None

    def learn(self, addr) -> None:
        """The autopilot's address, from its first heartbeat (PX4 SITL sends from 14580+i)."""
        if self._remote is None:
            self._remote = addr

    def recv(self) -> tuple[bytes, object] | None:
        try:
            return self._sock.recvfrom(4096)
        except (socket.timeout, BlockingIOError):
            return None

    def send(self, data: bytes) -> None:
        self._sock.sendto(data, self._remote)

    def close(self) -> None:
        self._sock.close()


class SerialTransport:
    def __init__(self, device: str, baudrate: int = 921600) -> None:
        import serial  # pyserial, only needed on a drone wired to its Pixhawk

        self.where = f"serial {device} at {baudrate} baud"
        self._ser = serial.Serial(device, baudrate, timeout=0.1)
        self.ready = True

    def learn(self, addr) -> None:
        pass

    def recv(self) -> tuple[bytes, object] | None:
        data = self._ser.read(max(1, self._ser.in_waiting))
        return (data, None) if data else None

    def send(self, data: bytes) -> None:
        self._ser.write(data)

    def close(self) -> None:
        self._ser.close()
