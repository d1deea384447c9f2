from fleet.mavlink.state import CompactState
from fleet.wire.messages import MemberView
from fleet.peer.view import View


def test_status_life_cycle():
    v = View([1, 2], stale_after_s=1.0)
    assert v.status(1, 0.0) == "unknown"
    v.on_token(1, True, 0.0)
    assert v.status(1, 0.5) == "alive"  # token fresh, no state yet
    assert v.status(1, 1.5) == "stale"
    v.on_state(CompactState(1, 3, 1.0, 2.0, 3.0), 2.0)
    assert v.status(1, 2.9) == "alive"
    assert v.status(1, 3.1) == "stale"
    v.on_token(1, False, 3.2)
    assert v.status(1, 3.2) == "lost"
    v.on_token(1, True, 5.0)
    v.on_state(CompactState(1, 4), 5.0)
    assert v.status(1, 5.1) == "alive"
    assert v.member_view(1, 5.1).state == 4


def test_remote_views_tell_of_drones_lost_before_we_came():
    v = View([1, 2, 3], stale_after_s=1.0)
    v.on_remote_view([MemberView(uav=3, status="lost"), MemberView(uav=2, status="unknown")])
    assert v.status(3, 0) == "lost"
    assert v.status(2, 0) == "unknown"


def test_messages_for_non_members_are_ignored():
    v = View([1], stale_after_s=1.0)
    v.on_state(CompactState(9, 3), 0.0)
    v.on_token(9, True, 0.0)
    assert list(v.members) == [1]
