"""The one encoding path of every fleet message: tagged, frozen msgspec Structs as msgpack.

:func:`decode` takes the type (a Struct or a union of tagged Structs) and raises
:class:`fleet.errors.DecodeError` of kind ``bad_payload`` (not msgpack, truncated) or
``wrong_schema`` (msgpack of the wrong shape or type); decoders are built once per type.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgspec

from fleet.errors import DecodeError

T = TypeVar("T")

_ENCODER = msgspec.msgpack.Encoder()
_DECODERS: dict[Any, msgspec.msgpack.Decoder[Any]] = {}


def encode(msg: Any) -> bytes:
    return _ENCODER.encode(msg)


def decode(payload: bytes, kind: type[T]) -> T:
    dec = _DECODERS.get(kind)
    if dec is None:
        dec = _DECODERS[kind] = msgspec.msgpack.Decoder(kind)
    try:
        return dec.decode(payload)
    except msgspec.ValidationError as exc:
        raise DecodeError("wrong_schema", str(exc)) from None
    except msgspec.DecodeError as exc:
        raise DecodeError("bad_payload", str(exc)) from None


def to_builtins(msg: Any) -> Any:
    return msgspec.to_builtins(msg)
