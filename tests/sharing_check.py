"""Checks shared by the work-sharing tests."""

from __future__ import annotations


def owners(ws) -> dict[int, list[int]]:
    """lane -> the drones whose sharing glue (``WorkSharing``) owns it now."""
    out: dict[int, list[int]] = {}
    for u, w in ws.items():
        for ln in w.core.own:
            out.setdefault(ln, []).append(u)
    return out
