"""Wire messages of the lease: round trip, tags, ordering of requests, decode errors."""

from __future__ import annotations

import pytest

from fleet.wire.zone import Ask, Clear, Held, Released, ReqRef, Vote, Yielded, decode, encode
from fleet.errors import DecodeError


@pytest.mark.parametrize("msg", [
    Ask("a", 1, 2, 3, ReqRef(3, 1), 4),
    Vote("a", 2, 2, 5, 1, 4, ReqRef(3, 1), True, "granted", ReqRef(3, 1), 2, ReqRef(3, 1), (1,)),
    Held("a", 1, 2, 6, ReqRef(3, 1), 2.5),
    Released("a", 1, 2, 7, ReqRef(3, 1)),
    Yielded("a", 1, 2, 8, ReqRef(3, 1)),
    Clear("a", 0, 0, 9, 3),
])
def test_round_trip(msg: object) -> None:
    assert decode(encode(msg)) == msg  # type: ignore[arg-type]


def test_requests_order_by_stamp_then_uav() -> None:
    assert ReqRef(5, 9) < ReqRef(6, 1) < ReqRef(6, 2)


def test_garbage_raises_decode_error() -> None:
    with pytest.raises(DecodeError) as exc:
        decode(b"\x01\x02garbage")
    assert exc.value.kind in ("bad_payload", "wrong_schema")  # the one codec's kinds


def test_wrong_schema_raises_decode_error() -> None:
    import msgspec

    with pytest.raises(DecodeError) as exc:
        decode(msgspec.msgpack.encode({"type": "ask", "zone": 5}))
    assert exc.value.kind == "wrong_schema"
