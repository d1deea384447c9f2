"""Strict TOML: a document read into a msgspec Struct, a bad field named by its path.

Shared by every TOML file fleet reads (fleet files, thresholds, fields), so that each fails the
same way: ``bad config at `$.uav[1].listen`: Expected `array`, got `str```.
"""

from __future__ import annotations

import tomllib
from typing import TypeVar

import msgspec

from fleet.errors import ConfigError

T = TypeVar("T")


def convert_toml(text: str, kind: type[T], source: str | None = None) -> T:
    """A TOML document into the strict Struct ``kind``; a ConfigError names the bad field's path."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("$", f"not valid TOML: {exc}", source) from None
    try:
        return msgspec.convert(raw, kind)
    except msgspec.ValidationError as exc:
        msg = str(exc)
        path = msg.rsplit(" - at ", 1)[1].strip("`") if " - at " in msg else "$"
        raise ConfigError(path, msg.rsplit(" - at ", 1)[0], source) from None
