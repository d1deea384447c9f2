"""The ground station's terminal table, built from an observer snapshot (pure: dict in, table out)."""

from __future__ import annotations

from typing import Any

from rich.table import Table

_STYLE = {"alive": "green", "stale": "yellow", "lost": "bold red", "unknown": "dim"}


def _f(v: Any, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def fleet_table(snap: dict[str, Any]) -> Table:
    t = Table(title=f"fleet {snap['fleet']}", expand=False)
    right = ("uav", "age s", "alt m", "batt %")
    for col, width in (("uav", 3), ("status", 7), ("age s", 5), ("worker", 3), ("state", 15),
                       ("lat", 10), ("lon", 10), ("alt m", 5), ("batt %", 3), ("bad input", 9)):
        t.add_column(col, justify="right" if col in right else "left", min_width=width,
                     no_wrap=col != "bad input")
    for d in snap["drones"]:
        st = d["status"]
        bad = d.get("bad_input") or {}
        bad_txt = ", ".join(f"{k} {v}" for k, v in sorted(bad.items())) or "0"
        t.add_row(str(d["uav"]), f"[{_STYLE.get(st, '')}]{st}[/]", _f(d.get("age_s"), ".2f"),
                  "yes" if d.get("worker_alive") else "no", d.get("state", ""),
                  _f(d.get("lat_deg"), ".6f"), _f(d.get("lon_deg"), ".6f"),
                  _f(d.get("alt_m"), ".2f"), _f(d.get("battery_pct"), ".0f"), bad_txt)
    zones = snap.get("zones") or {}
    for name, z in zones.items():
        queue = " ".join(str(u) for u in z.get("queue", [])) or "-"
        t.caption = (t.caption or "") + (
            f"zone {name}: holder {z.get('holder') or '-'}, epoch {z.get('epoch', '-')}, "
            f"queue {queue}   ")
    gbad = snap.get("gcs_bad_input") or {}
    if gbad:
        t.caption = (t.caption or "") + "gcs dropped: " + ", ".join(
            f"{k} {v}" for k, v in sorted(gbad.items()))
    return t


_LEVEL = {"error": "bold red", "warning": "yellow", "info": "cyan"}


def alerts_table(snap: dict[str, Any], n: int = 8) -> Table:
    """The latest ``n`` alerts of a snapshot, newest last."""
    import time

    t = Table(title="alerts", expand=False)
    for col in ("time", "uav", "kind", "what"):
        t.add_column(col, no_wrap=col != "what")
    for a in (snap.get("alerts") or [])[-n:]:
        style = _LEVEL.get(a.get("level", ""), "")
        t.add_row(time.strftime("%H:%M:%S", time.localtime(a["stamp_s"])),
                  "-" if a.get("uav") is None else str(a["uav"]),
                  f"[{style}]{a['kind']}[/]", a.get("text", ""))
    if not snap.get("alerts"):
        t.add_row("-", "-", "none", "")
    return t
