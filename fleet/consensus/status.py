"""A zone's state as the fleet sees it, merged from the daemons' views (pure)."""

from __future__ import annotations

from typing import Any


def merge_zones(views: list) -> dict[str, dict[str, Any]]:
    """Each zone as the voters see it: the holder most voters promised to, at the top epoch."""
    out: dict[str, dict[str, Any]] = {}
    by_zone: dict[str, list] = {}
    for v in views:
        for z in v.zones:
            by_zone.setdefault(z.zone, []).append((v.uav, z))
    for name, zs in sorted(by_zone.items()):
        holders: dict[int, list[float]] = {}
        for _, z in zs:
            if z.holder is not None:
                holders.setdefault(z.holder, []).append(z.holder_remaining_s or 0.0)
        holder = max(holders, key=lambda h: len(holders[h]), default=None)
        queue: list[int] = []
        for _, z in sorted(zs, key=lambda x: -len(x[1].queue)):
            queue += [u for u in z.queue if u not in queue and u != holder]
        out[name] = {
            "holder": holder,
            "votes_for_holder": len(holders.get(holder, [])) if holder else 0,
            "remaining_s": round(max(holders[holder]), 3) if holder else None,
            "epoch": max(z.epoch for _, z in zs),
            "queue": queue,
            "occupied": sorted({u for _, z in zs for u in z.occupied}),
            "voters": sorted(u for u, _ in zs),
        }
    return out
