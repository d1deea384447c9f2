"""Logging for every fleet process: one logger tree (``fleet.*``), plain or JSON lines.

Call :func:`setup` once in ``main`` before heavy imports.  :class:`OnceLogger` logs a repeated
condition once per key (for example once per bad-input kind and sender) and counts the rest.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from typing import Any

_STD_ATTRS = set(vars(logging.makeLogRecord({})).keys()) | {"message", "asctime"}


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "t": round(record.created, 3),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        for k, v in vars(record).items():
            if k not in _STD_ATTRS and not k.startswith("_"):
                out[k] = v
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, default=str)


class PlainFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        base = time.strftime("%H:%M:%S", time.localtime(record.created))
        ms = int(record.msecs)
        uav = getattr(record, "uav", None)
        who = f" uav={uav}" if uav is not None else ""
        line = f"{base}.{ms:03d} {record.levelname[0]} {record.name}{who}: {record.getMessage()}"
        if record.exc_info:
            line += "\n" + self.formatException(record.exc_info)
        return line


def setup(fmt: str = "plain", level: str | int = "INFO", stream: Any = None) -> None:
    """Configure the ``fleet`` logger tree; ``fmt`` is ``plain`` or ``json``."""
    handler = logging.StreamHandler(stream or sys.stderr)
    handler.setFormatter(JsonFormatter() if fmt == "json" else PlainFormatter())
    root = logging.getLogger("fleet")
    root.handlers[:] = [handler]
    root.setLevel(level if isinstance(level, int) else level.upper())
    root.propagate = False


def get(name: str) -> logging.Logger:
    return logging.getLogger(name if name.startswith("fleet") else f"fleet.{name}")


class OnceLogger:
    """Log the first occurrence of each key at WARNING, count all of them.  At most
    ``max_keys`` keys are remembered (and logged): past that one line says so and the rest is
    only counted, so a stranger inventing senders cannot grow memory or the log."""

    def __init__(self, logger: logging.Logger, max_keys: int = 256) -> None:
        self._logger = logger
        self._seen: set[tuple[Any, ...]] = set()
        self.max_keys = max_keys
        self.unlogged = 0  # occurrences of new keys once the set was full

    def warn_once(self, key: tuple[Any, ...], msg: str, *args: Any, **extra: Any) -> bool:
        if key in self._seen:
            return False
        if len(self._seen) >= self.max_keys:
            if self.unlogged == 0:
                self._logger.warning("%d kinds of bad input logged: further new ones are "
                                     "counted, not logged", self.max_keys, extra=extra)
            self.unlogged += 1
            return False
        self._seen.add(key)
        self._logger.warning(msg + " (further ones are counted, not logged)", *args, extra=extra)
        return True
