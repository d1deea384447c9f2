"""The secured fleet with real `fleet peer` processes: who gets through and who does not.

A session with no certificate, or with one from another CA, cannot connect; a certificate of
the fleet's CA that is not on the roster gets nothing through and hears nothing; drone 2's
certificate cannot publish drone 1's state, telemetry, events, work or liveliness, cannot
answer as drone 1's voter or view, cannot send a lease note as drone 1, nor any operator
command or `zone clear`; the daemons' views, counters and zone state stay as they were.  The
controls (junk from drone 2's certificate on drone 2's own key, junk from the operator on a
command key) are counted by the daemons: the forgeries had a working path and were stopped by
the access control, not lost on the way.
"""

from __future__ import annotations

import time

import msgspec
import pytest
import zenoh

from fleet.wire import messages as m
from fleet.wire.zone import Ask, ReqRef, Released, decode as zdecode, encode as zencode
from fleet.keys import Keys
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.trust import pki
from fleet.trust.files import signing_keys
from fleet.trust.zsec import Role
from tests import lease_check as lc
from tests import trust_sessions as ts
from tests.fleetfile import OPERATOR, make
from tests.wait import wait_for

pytestmark = pytest.mark.system


def views(s: zenoh.Session, k: Keys, n: int, strict: bool = True,
          wait_s: float = 5.0) -> dict[int, m.FleetView]:
    out: dict[int, m.FleetView] = {}

    def all_answered() -> bool:
        for r in s.get(k.uav_all("view"), timeout=1.0, target=zenoh.QueryTarget.ALL,
                       consolidation=zenoh.ConsolidationMode.NONE):
            if r.ok is not None:
                v = m.decode(r.ok.payload.to_bytes(), m.FleetView)
                out[v.uav] = v
        return len(out) >= n
    try:
        wait_for(all_answered, wait_s, f"{n} views", every_s=0.0)
    except AssertionError:
        pass  # judged below
    assert len(out) == n or not strict, f"views from {sorted(out)} only"
    return out


def summary(v: m.FleetView) -> dict:
    """What must not change: members' status and worker, every counter, the zones."""
    zs = {k: n for k, n in v.zone_stats.items() if "bad" in k or "spoof" in k or "wrong" in k}
    return {"members": [(mv.uav, mv.status, mv.worker_alive, mv.state) for mv in v.members],
            "bad_input": v.bad_input, "zones": [msgspec.to_builtins(z) for z in v.zones],
            "zone_bad": zs}


def test_only_the_roster_gets_through(tmp_path, fleet):
    cfg, path = make(tmp_path, 3)
    keys_dir, k = tmp_path / "keys", Keys(cfg.fleet)
    for u in cfg.roster:
        fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
    gcs = ts.member(cfg, Role.operator(OPERATOR))
    heard: list[tuple[str, bytes]] = []
    sessions = [gcs]
    try:
        gcs_sub = gcs.declare_subscriber(f"{k.base}/**", lambda s: heard.append(
            (str(s.key_expr), s.payload.to_bytes())))
        # the secured fleet hears itself: all alive, states flowing, views answered
        wait_for(lambda: len(vs := views(gcs, k, 3, strict=False, wait_s=1.0)) == 3 and all(
            mv.status == "alive" for v in vs.values() for mv in v.members), 40,
            "every daemon sees every drone alive")
        wait_for(lambda: any(key.endswith("/uav/2/state") for key, _ in heard), 3,
                   "the ground station hears the states")
        before = {u: summary(v) for u, v in views(gcs, k, 3).items()}
        assert all(not s["bad_input"] for s in before.values()), before

        # 1. strangers that cannot connect: no certificate; a certificate of another CA
        other = tmp_path / "other"
        pki.make_ca(other, cfg.fleet)
        pki.issue(other, Role.uav(1).cn)
        nocert = ts.stranger(cfg, keys_dir / "ca.pem")
        foreign = ts.stranger(cfg, other / "ca.pem", other / "uav-1.pem", other / "uav-1.key")
        # 2. same CA, not on the roster; 3. drone 2's certificate in a rogue process
        pki.issue(keys_dir, Role.uav(9).cn)
        offroster = ts.stranger(cfg, keys_dir / "ca.pem", keys_dir / "uav-9.pem",
                                keys_dir / "uav-9.key")
        rogue = ts.stranger(cfg, keys_dir / "ca.pem", keys_dir / "uav-2.pem",
                            keys_dir / "uav-2.key")
        sessions += [nocert, foreign, offroster, rogue]
        stranger_heard: list[str] = []  # from the fleet (the strangers' own forgeries aside)
        for s in (nocert, foreign, offroster):
            s.declare_subscriber(f"{k.base}/**", lambda smp: None if smp.payload.to_bytes(
            ).startswith(b"FORGED") or smp.payload.to_bytes() in forged.values() else
                stranger_heard.append(str(smp.key_expr)))
        wait_for(lambda: list(rogue.info.peers_zid()), 10, "the rogue (drone 2's cert) joins")
        wait_for(lambda: list(offroster.info.peers_zid()), 10, "the same-CA stranger joins")
        assert not list(nocert.info.peers_zid()) and not list(foreign.info.peers_zid())

        asked: list[str] = []

        asks: list[Ask] = []  # what drone 2's certificate hears of the others' asks

        def forged_answer(q: zenoh.Query) -> None:
            asked.append(str(q.key_expr))
            msg = zdecode(q.payload.to_bytes()) if q.payload is not None else None
            if isinstance(msg, Ask):
                asks.append(msg)
            q.reply(k.vote("drop", 1), b"FORGED vote")  # drone 2's cert answering as drone 1

        def forged_view(q: zenoh.Query) -> None:
            asked.append(str(q.key_expr))
            q.reply(k.uav(1, "view"), b"FORGED view")

        decls = [rogue.declare_queryable(k.vote("drop", 1), forged_answer),
                 rogue.declare_queryable(k.uav(1, "view"), forged_view),
                 rogue.declare_queryable(k.vote("drop", 2), forged_answer),
                 rogue.liveliness().declare_token(k.alive(1) + "/worker"),
                 rogue.liveliness().declare_token(k.alive(9)),
                 offroster.liveliness().declare_token(k.alive(1) + "/worker")]
        forged: dict[str, bytes] = {}
        # a genuine-looking state of drone 1, even signed with drone 1's own key
        frame = StateEncoder(1, signing_keys(cfg)[1], time.time()).encode(
            CompactState(1, int(m.MissionState.DROP), 22.3, 39.1, 3.0), time.time())
        ref = ReqRef(stamp=int(time.time() * 1000) << 16, uav=1)
        forged |= {
            k.uav(1, "state"): frame,
            k.uav(1, "telemetry"): m.encode(m.Telemetry(uav=1, stamp_s=time.time(), state=7)),
            k.uav(1, "event"): m.encode(m.Event(uav=1, stamp_s=time.time(), kind="FORGED")),
            k.uav(1, "work"): b"FORGED work",
            f"{k.base}/zone/drop/lease/1": zencode(Released(zone="drop", uav=1, epoch=99,
                                                            stamp=ref.stamp, req=ref)),
            f"{k.base}/zone/drop/held/1": b"FORGED held",
            k.command("hold"): m.encode(m.Command(verb="hold", stamp_s=time.time())),
            k.command("zone/clear"): b"FORGED clear",
            f"{k.base}/uav/77/state": b"FORGED junk key",
        }
        for _ in range(3):
            for key, payload in forged.items():
                for s in (rogue, offroster, nocert, foreign):
                    s.put(key, payload)
            offroster.put(k.uav(9, "telemetry"), b"FORGED own key, not on the roster")
            time.sleep(0.1)
        # controls: junk from drone 2's certificate on its own key, and from the operator
        rogue.put(k.uav(2, "telemetry"), b"control: junk on drone 2's own key")
        gcs.put(k.command("resume"), b"control: junk command from the operator")
        wait_for(lambda: all(v.bad_input.get("telemetry/spoofed" if u == 2 else
                                               "telemetry/wrong_schema") and
                               v.bad_input.get("command/wrong_schema")
                               for u, v in views(gcs, k, 3).items()), 5,
                   "the controls are counted by every drone")
        # a lease cycle of drone 3 with the rogue's forged voters up
        hold = fleet.start("hold3", ["zone", "hold", "--config", str(path), "--uav", "3",
                                     "--seconds", "0.3", "--json"])
        assert hold.p.wait(20) == 0, hold.log()
        assert '"event": "enter"' in hold.log() and '"event": "exit"' in hold.log()
        after = views(gcs, k, 3)

        assert not stranger_heard, stranger_heard[:5]  # strangers hear nothing
        leaked = [key for key, p in heard if p.startswith(b"FORGED")]
        assert not leaked, leaked  # the ground station got no forgery either
        assert k.vote("drop", 1) not in asked and k.uav(1, "view") not in asked, asked
        for u, v in after.items():
            s = summary(v)
            control = {"telemetry/spoofed" if u == 2 else "telemetry/wrong_schema",
                       "command/wrong_schema"}
            assert set(s["bad_input"]) <= control, (u, s["bad_input"])
            assert s["members"] == before[u]["members"], (u, s["members"], before[u]["members"])
            assert s["zone_bad"] == before[u]["zone_bad"], (u, s["zone_bad"])
            # the zone: free again after drone 3's cycle, no trace of the forged Released
            assert [z["holder"] for z in s["zones"]] == [None], s["zones"]
            assert all(z["epoch"] < 99 for z in s["zones"]), s["zones"]
        # drone 1 holds the lease; a Released "from drone 1" made from its own Ask (drone 2's
        # voter heard it) must not free the voters' promises while it is inside
        hold = fleet.start("hold1", ["zone", "hold", "--config", str(path), "--uav", "1",
                                     "--seconds", "2.5", "--json"])
        wait_for(lambda: all(z.holder == 1 for v in views(gcs, k, 3).values()
                               for z in v.zones), 10, "drone 1 holds the zone")
        a1 = [a for a in asks if a.uav == 1][-1]
        rogue.put(f"{k.base}/zone/drop/lease/1", zencode(Released(
            zone="drop", uav=1, epoch=a1.epoch, stamp=a1.stamp + 1, req=a1.req)))
        def held_until_its_exit() -> bool:  # held by 1 in every view until it leaves ("exit"
            # is printed before its release is sent): a forgery that got through frees it sooner
            held = all(z.holder == 1 for v in views(gcs, k, 3).values() for z in v.zones)
            left = any(e["event"] == "exit" for e in lc.events_of(hold))
            assert held or left, "the forged Released freed the zone while drone 1 held it"
            return left
        wait_for(held_until_its_exit, 10, "drone 1 to leave the zone after its hold")
        assert hold.p.wait(20) == 0, hold.log()
        # last (it takes promises, as drone 2 may): the rogue's asks are drone 2's to make (allowed), its answers as drone 1 are not (its
        # own session hears its own queryables too: those answers are filtered out below)
        ask = Ask(zone="drop", uav=2, epoch=9, stamp=ref.stamp, req=ReqRef(ref.stamp, 2), round=1)
        forged_votes = [r for r in rogue.get(f"{k.base}/zone/drop/vote/*", payload=zencode(ask),
                                             target=zenoh.QueryTarget.ALL, timeout=1.0,
                                             consolidation=zenoh.ConsolidationMode.NONE)
                        if r.ok is not None]
        # drone 2's certificate may ask (as drone 2): the real voters answered it
        assert {str(r.ok.key_expr) for r in forged_votes
                if not r.ok.payload.to_bytes().startswith(b"FORGED")} == {
            k.vote("drop", u) for u in cfg.roster}, forged_votes
        for d in decls:
            d.undeclare()
        gcs_sub.undeclare()
    finally:
        for s in sessions:
            s.close()
