"""How a worker answers an operator command: accepted, refused (with why) or not applicable.

Pure: the command's verb and the drone's mission state in, ``(result, why)`` out.  The worker
(:mod:`fleet.worker.shell`, and :mod:`fleet.worker.cli` while it waits for ``start``) sends the
answer to its daemon, which publishes it (:mod:`fleet.peer.commands`); only an accepted command
reaches the mission FSM.  The verbs are the ground station's (``fleet gcs command``): ``start``,
``hold``, ``resume``, ``go_home``, ``land``, ``abort``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fleet.mission import fsm

VERBS = ("start", "hold", "resume", "go_home", "land", "abort")
_ENDED = {"done": "landed: mission over", "aborted": "aborted"}


def judge(verb: str, s: "fsm.MissionState | None", offboard: bool = True,
          waiting_start: bool = False) -> tuple[str, str]:
    """``s`` is None before the mission starts (waiting for ``start``, taking off)."""
    if verb not in VERBS:
        return "refused", f"unknown verb {verb!r}"
    if s is None:
        if verb == "start":
            return ("accepted", "arming and taking off") if waiting_start else (
                "not_applicable", "already started")
        if verb == "abort" and not waiting_start:
            return "refused", "taking off: abort once in the air (PX4 can land it)"
        return "not_applicable", "waiting for start" if waiting_start else "taking off"
    mode = s.mode
    if verb == "start":
        return "not_applicable", f"already started ({mode})"
    if mode in _ENDED:
        return "not_applicable", _ENDED[mode]
    if verb == "abort":
        return "accepted", "landing where it is"
    if mode == "land":
        return "not_applicable", "landing"
    if verb == "hold":
        return ("not_applicable", "already holding") if mode == "hold" else ("accepted", "")
    if verb == "resume":
        if mode != "hold" or s.held is None:
            return "not_applicable", f"not holding ({mode})"
        return "accepted", f"back to {s.held}"
    if verb == "go_home":
        if mode == "go_home":
            return "not_applicable", "already going home"
        if mode == "hold" and (not offboard or s.has_lease):
            return "refused", ("holding without OFFBOARD" if not offboard else
                               "holding with the drop-zone lease") + ": resume first"
        if mode == "drop" or s.has_lease:
            return "accepted", "after leaving the drop zone"
        return "accepted", ""
    # land
    if s.has_lease or mode == "drop":
        return "refused", "holding the drop-zone lease: land once out of the zone"
    return "accepted", "landing where it is"
