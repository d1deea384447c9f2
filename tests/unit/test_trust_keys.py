"""`fleet keys init|issue`, the key files' permissions, the fleet file's tls mode, the access
control made from the roster, per-drone signing keys and future-stamped frames."""

from __future__ import annotations

import os
import stat
import time

import pytest

from fleet import cli, config
from fleet.errors import ConfigError, DecodeError
from fleet.mavlink.state import CompactState, StateDecoder, StateEncoder
from fleet.trust import pki
from fleet.trust.files import identity_paths, signing_keys
from fleet.trust.zsec import Role, access_control, session_security


def fleet_file(tmp_path, operators=("alice",)):
    cfg = config.local_fleet(3, 9100, fleet="k")
    sec = config.msgspec.structs.replace(cfg.security, operators=list(operators))
    cfg = config.msgspec.structs.replace(cfg, security=sec)
    p = tmp_path / "fleet.toml"
    p.write_text(config.dumps(cfg))
    return cfg, p


def run(*argv: str) -> int:
    return cli.main(list(argv))


def test_init_issue_modes_and_refusals(tmp_path, capsys):
    cfg, p = fleet_file(tmp_path)
    out = tmp_path / "keys"
    assert run("keys", "init", "--config", str(p), "--out", str(out)) == 0
    assert run("keys", "issue", "--config", str(p), "--out", str(out), "--uav", "2") == 0
    assert run("keys", "issue", "--config", str(p), "--out", str(out), "--operator",
               "alice") == 0
    names = sorted(f.name for f in out.iterdir())
    assert names == ["ca.key", "ca.pem", "operator-alice.key", "operator-alice.pem",
                     "uav-2.key", "uav-2.pem", "uav-2.sign"]
    for f in out.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o600, f
    from cryptography import x509

    cert = x509.load_pem_x509_certificate((out / "uav-2.pem").read_bytes())
    assert cert.subject.rfc4514_string().startswith("CN=uav-2")
    capsys.readouterr()
    before = (out / "uav-2.key").read_bytes()
    assert run("keys", "issue", "--config", str(p), "--out", str(out), "--uav", "2") == 2
    assert "exists: not overwritten (use --force" in capsys.readouterr().err
    assert (out / "uav-2.key").read_bytes() == before
    assert run("keys", "init", "--config", str(p), "--out", str(out)) == 2
    assert run("keys", "issue", "--config", str(p), "--out", str(out), "--uav", "7") == 2
    assert "drone 7 is not in the roster (ids: 1, 2, 3)" in capsys.readouterr().err
    assert run("keys", "issue", "--config", str(p), "--out", str(out), "--operator", "eve") == 2
    assert "'eve' is not in [security] operators" in capsys.readouterr().err
    assert run("keys", "issue", "--config", str(p), "--out", str(out), "--uav", "2",
               "--force") == 0
    assert (out / "uav-2.key").read_bytes() != before


def secured_fleet(tmp_path):
    cfg, p = fleet_file(tmp_path)
    out = tmp_path / "keys"
    assert run("keys", "init", "--config", str(p), "--out", str(out)) == 0
    assert run("keys", "issue", "--config", str(p), "--out", str(out), "--all") == 0
    return config.secured(cfg, str(out)), out


def test_key_readable_by_others_is_refused(tmp_path):
    cfg, out = secured_fleet(tmp_path)
    ca, cert, key = identity_paths(cfg, Role.uav(1))
    assert (ca, cert, key) == (out / "ca.pem", out / "uav-1.pem", out / "uav-1.key")
    os.chmod(out / "uav-1.key", 0o644)
    with pytest.raises(pki.KeyFileError, match=r"mode 0644: others can read it; refused"):
        session_security(cfg, Role.uav(1))
    os.chmod(out / "uav-2.sign", 0o640)
    with pytest.raises(pki.KeyFileError, match="uav-2.sign has mode 0640"):
        signing_keys(cfg)
    with pytest.raises(ConfigError, match="operator 'bob' is not listed"):
        session_security(cfg, Role.operator("bob"))


def test_tls_mode_needs_keys_and_tls_endpoints(tmp_path):
    cfg, _ = fleet_file(tmp_path)
    text = config.dumps(cfg).replace('mode = "plain"', 'mode = "tls"')
    with pytest.raises(ConfigError, match=r"\$.security.keys_dir.*fleet keys init"):
        config.parse(text)
    text = text.replace('keys_dir = ""', 'keys_dir = "keys"')
    with pytest.raises(ConfigError, match=r"endpoint 'tcp/127.0.0.1:9100': tls mode needs tls/"):
        config.parse(text)
    secured = config.secured(cfg, "keys")
    assert secured.uav[1].connect == ["tls/127.0.0.1:9100"]


def test_access_control_pins_each_family_to_its_drone():
    acl = access_control("f", [1, 2], ["alice"])
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    pol = {p["id"]: p for p in acl["policies"]}
    subj = {s["id"]: s["cert_common_names"] for s in acl["subjects"]}
    assert subj == {"uav1": ["uav-1"], "uav2": ["uav-2"], "operators": ["operator-alice"]}
    puts = [k for r in pol["uav2"]["rules"] if "put" in rules[r]["messages"]
            and "ingress" in rules[r]["flows"] for k in rules[r]["key_exprs"]]
    assert sorted(puts) == sorted([f"fleet/f/uav/2/{t}" for t in
                                   ("state", "telemetry", "event", "work", "ack")] +
                                  ["fleet/f/zone/*/lease/2", "fleet/f/zone/*/held/2"])
    cmd = [r for r in pol["operators"]["rules"] if "fleet/f/gcs/command/**"
           in rules[r]["key_exprs"]]
    assert cmd == ["command"] and "command" not in pol["uav1"]["rules"]
    for p in pol.values():  # everyone on the roster hears (egress) and may subscribe
        assert {"listen", "send"} <= set(p["rules"])


def test_state_signed_per_drone_and_future_stamps_bounded(tmp_path):
    cfg, _ = secured_fleet(tmp_path)
    keys = signing_keys(cfg)
    assert len(set(keys.values())) == 3
    now = time.time()
    dec = StateDecoder(keys, max_ahead_s=0.5)
    good = StateEncoder(1, keys[1], now).encode(CompactState(1, 3), now)
    assert dec.decode(good, 1, now).uav == 1
    # drone 2's key signing a frame for drone 1 (a drone 2 key holder posing as drone 1)
    as_1 = StateEncoder(1, keys[2], now).encode(CompactState(1, 3), now + 0.1)
    with pytest.raises(DecodeError) as e:
        dec.decode(as_1, 1, now + 0.1)
    assert e.value.kind == "bad_signature"
    ahead = StateEncoder(2, keys[2], now).encode(CompactState(2, 3), now + 3600)
    with pytest.raises(DecodeError) as e:
        dec.decode(ahead, 2, now)
    assert e.value.kind == "future" and "3600" in e.value.detail
    # the stamp an hour ahead was not taken as the stream's last: a fresh frame still passes
    fresh = StateEncoder(2, keys[2], now).encode(CompactState(2, 3), now + 0.2)
    assert dec.decode(fresh, 2, now + 0.2).uav == 2


def test_replayed_frames_of_a_restarted_sender_are_refused_and_its_stamp_survives(tmp_path):
    from fleet.trust.files import StampFile

    cfg, _ = secured_fleet(tmp_path)
    keys = signing_keys(cfg)
    now = time.time()
    dec = StateDecoder(keys)
    enc = StateEncoder(2, keys[2], now)
    old = [enc.encode(CompactState(2, 3), now + i * 0.1) for i in range(5)]
    for i, f in enumerate(old):
        dec.decode(f, 2, now + i * 0.1)
    stamps = StampFile(cfg, 2)
    stamps.save(enc.timestamp)
    assert stat.S_IMODE(stamps.path.stat().st_mode) == 0o600
    # drone 2 restarts with its wall clock 10 s behind: it goes on after its saved stamp
    back = now - 10
    enc2 = StateEncoder(2, keys[2], back, StampFile(cfg, 2).load())
    fresh = enc2.encode(CompactState(2, 4), back)
    assert dec.decode(fresh, 2, now + 0.5).state == 4
    for f in old:  # its frames from before the restart, sent again
        with pytest.raises(DecodeError) as e:
            dec.decode(f, 2, now + 0.6)
        assert e.value.kind == "replay"
    # without the saved stamp, the restarted drone's frames would all be taken for replays
    enc3 = StateEncoder(2, keys[2], back)
    with pytest.raises(DecodeError) as e:
        dec.decode(enc3.encode(CompactState(2, 4), back), 2, now + 0.7)
    assert e.value.kind == "replay"


def test_the_stamp_is_rewritten_in_place_and_saved_at_close(tmp_path):
    from fleet.trust.files import StampFile

    cfg, _ = secured_fleet(tmp_path)
    stamps = StampFile(cfg, 2)
    stamps.save(1_000)
    inode = stamps.path.stat().st_ino
    for stamp in (123_456_789_012_345, 123_456_789_012_999):
        stamps.save(stamp)
        assert StampFile(cfg, 2).load() == stamp  # what a restart reads, after every save
    assert stamps.path.stat().st_ino == inode  # no new file per save: one write in place
    assert stat.S_IMODE(stamps.path.stat().st_mode) == 0o600
    stamps.close(123_456_789_013_000)
    assert StampFile(cfg, 2).load() == 123_456_789_013_000
    stamps.close()  # twice: nothing left to let go
