import struct

import pytest

from fleet.errors import DecodeError
from fleet.mavlink.state import UNKNOWN_I32, CompactState, StateDecoder, StateEncoder

KEY = bytes(range(32))
T0 = 1_800_000_000.0


def frame(uav=2, state=3, key=KEY, t=T0, **pos):
    enc = StateEncoder(uav, key, t)
    return enc.encode(CompactState(uav, state, pos.get("lat", 24.1), pos.get("lon", 54.2),
                                   pos.get("alt", 12.5)), t)


def kind_of(data, key_uav=2, t=T0, dec=None):
    with pytest.raises(DecodeError) as e:
        (dec or StateDecoder(KEY)).decode(data, key_uav, t)
    return e.value.kind


def test_round_trip_and_fourteen_byte_payload():
    f = frame()
    assert f[0] == 0xFD and f[1] == 14 and len(f) == 10 + 14 + 2 + 13
    assert struct.unpack("<I", f[7:10] + b"\0")[0] == 50100
    s = StateDecoder(KEY).decode(f, 2, T0)
    assert s.uav == 2 and s.state == 3
    assert s.lat_deg == pytest.approx(24.1, abs=1e-7) and s.alt_m == pytest.approx(12.5)


def test_unknown_position_is_int32_max():
    enc = StateEncoder(1, KEY, T0)
    f = enc.encode(CompactState(1, 0), T0)
    assert struct.unpack("<iii", f[10:22]) == (UNKNOWN_I32,) * 3
    s = StateDecoder(KEY).decode(f, 1, T0)
    assert (s.lat_deg, s.lon_deg, s.alt_m) == (None, None, None)


def test_each_bad_frame_has_its_kind():
    good = frame()
    assert kind_of(b"") == "not_mavlink"
    assert kind_of(b"hello world, this is no mavlink") == "not_mavlink"
    assert kind_of(good[:-5]) == "not_mavlink"
    crc = bytearray(good)
    crc[12] ^= 0xFF  # payload byte: CRC no longer matches
    assert kind_of(bytes(crc)) == "bad_crc"
    assert kind_of(frame(key=b"\x01" * 32)) == "bad_signature"
    assert kind_of(frame(), key_uav=3) == "id_mismatch"
    assert kind_of(frame(t=T0 - 3600)) == "replay"  # a stream that starts an hour ago
    dec = StateDecoder(KEY)
    dec.decode(good, 2, T0)
    assert kind_of(good, dec=dec) == "replay"


def test_signature_covers_the_payload_and_forgery_does_not_block_the_stream():
    dec = StateDecoder(KEY)
    enc = StateEncoder(2, KEY, T0)
    f1 = enc.encode(CompactState(2, 3, 1.0, 2.0, 3.0), T0)
    forged = bytearray(enc.encode(CompactState(2, 3, 1.0, 2.0, 3.0), T0 + 100))
    forged[-1] ^= 1
    assert kind_of(bytes(forged), dec=dec) == "bad_signature"
    assert dec.decode(f1, 2, T0).uav == 2  # the forged, later timestamp did not poison it


def test_unsigned_frames_are_refused():
    from fleet.mavlink import dialect

    d = dialect.load()
    mav = d.MAVLink(None, srcSystem=2, srcComponent=191)
    f = bytes(d.MAVLink_fleet_state_message(2, 1, 0, 0, 0).pack(mav))
    assert kind_of(f) == "unsigned"


def test_encoder_matches_pymavlink_byte_for_byte():
    """Our struct packer against pymavlink's own ``pack`` of the mavgen dialect: same header,
    zero-trimmed payload, CRC and signature, for positions known, unknown, zero and negative."""
    import os

    from pymavlink.mavutil import x25crc as reference_crc

    from fleet.mavlink import dialect
    from fleet.mavlink.state import frame_crc

    for n in range(1, 80):
        data = os.urandom(n)
        ref = reference_crc(data[1:])
        ref.accumulate(b"\x07")
        assert frame_crc(data, b"\x07") == ref.crc
    m = dialect.load()
    mav = m.MAVLink(None, srcSystem=3, srcComponent=191)
    mav.signing.secret_key, mav.signing.link_id, mav.signing.sign_outgoing = KEY, 3, True
    enc = StateEncoder(3, KEY, T0)
    mav.signing.timestamp = enc.timestamp
    for i, st in enumerate([CompactState(3, 0), CompactState(3, 2, 24.1, 54.2, 12.5),
                            CompactState(3, 0, 0.0, 0.0, 0.0), CompactState(3, 5, -1.0, 0.0, None)]
                           * 70):  # past 256 frames: the sequence number wraps
        t = T0 + i * 0.1
        mav.signing.timestamp = max(mav.signing.timestamp + 1, int((t - 1420070400.0) * 1e5))
        fields = [UNKNOWN_I32 if v is None else int(round(v * k))
                  for v, k in ((st.lat_deg, 1e7), (st.lon_deg, 1e7), (st.alt_m, 1e3))]
        mav.seq = i & 0xFF  # pymavlink counts in send(), not pack(); ours counts every frame
        ref = bytes(m.MAVLink_fleet_state_message(st.uav, st.state, *fields).pack(mav))
        assert enc.encode(st, t) == ref, i
