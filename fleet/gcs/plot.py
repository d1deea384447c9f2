"""``fleet gcs plot FILE.mcap --out DIR``: the paper's figures for any recorded mission.

Writes four PNG files into DIR (matplotlib, no display needed):

``picks.png``     for each pick (a drone in ``picking`` until it picked or gave up), its altitude
                  and its horizontal distance to the object over time (the paper's figure)
``field.png``     the field with its partitions, the drop zone, the paths flown, the discs
                  seen and picked, and where each drone delivered
``timeline.png``  every drone's mission states over time
``lease.png``     the drop zone's lease history: who waited (``waiting_to_drop``) and who held
                  it (``drop``), per drone

Positions are the workers' field frame (telemetry ``e_m``/``n_m``/``u_m``); the field comes from
``--field`` or from the recording's ``fleet.field`` metadata (``fleet gcs record --field``).
Prints the files written, one per line.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from fleet.gcs import mcapio

COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def _field(rec: mcapio.Recording, path: str | None):
    from fleet.mission import field as mfield

    if path:
        return mfield.load(path)
    text = rec.metadata.get("fleet.field", {}).get("toml")
    if not text:
        return None
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(text)
    try:
        return mfield.load(fh.name)
    finally:
        Path(fh.name).unlink()


def tracks(rec: mcapio.Recording) -> dict[int, list[tuple[float, float, float, float]]]:
    """Per drone: (t_s, e_m, n_m, u_m) from its telemetry."""
    out: dict[int, list[tuple[float, float, float, float]]] = {}
    for x in rec.of_kind("telemetry"):
        d = x.json()
        if d.get("e_m") is not None:
            out.setdefault(d["uav"], []).append((x.log_ns / 1e9, d["e_m"], d["n_m"], d["u_m"]))
    return out


def state_spans(rec: mcapio.Recording) -> dict[int, list[tuple[float, float, str]]]:
    """Per drone: (start_s, end_s, state name) from its compact states."""
    out: dict[int, list[list[Any]]] = {}
    for x in rec.of_kind("state"):
        d, t = x.json(), x.log_ns / 1e9
        spans = out.setdefault(d["uav"], [])
        if spans and spans[-1][2] == d["state_name"] and t - spans[-1][1] < 2.0:
            spans[-1][1] = t
        else:
            spans.append([t, t, d["state_name"]])
    return {u: [tuple(s) for s in v] for u, v in out.items()}  # type: ignore[misc]


def picks(rec: mcapio.Recording) -> list[dict[str, Any]]:
    """Each pick: uav, start/end time, the object (last detection before it), picked or not."""
    out: list[dict[str, Any]] = []
    last_seen: dict[int, tuple[float, float]] = {}
    open_: dict[int, dict[str, Any]] = {}
    for x in rec.of_kind("event"):
        ev, t = x.json(), x.log_ns / 1e9
        u, data = ev["uav"], ev.get("data") or {}
        if ev["kind"] in ("detection", "picked") and "e_m" in data:
            last_seen[u] = (data["e_m"], data["n_m"])
        if ev["kind"] == "state" and data.get("new") == "picking" and u in last_seen:
            open_[u] = {"uav": u, "t0": t, "object": last_seen[u], "picked": False}
        elif u in open_ and (ev["kind"] == "picked" or (
                ev["kind"] == "state" and data.get("old") == "picking")):
            p = open_.pop(u)
            p.update(t1=t, picked=p["picked"] or ev["kind"] == "picked")
            if ev["kind"] == "picked":
                p["object"] = (data.get("e_m", p["object"][0]), data.get("n_m", p["object"][1]))
            out.append(p)
    return out


def _fig_picks(rec, tr, plt, path: Path) -> None:
    ps = picks(rec)
    n = max(1, len(ps))
    fig, axes = plt.subplots(n, 1, figsize=(7, 2.6 * n), squeeze=False)
    t0 = rec.messages[0].log_ns / 1e9 if rec.messages else 0.0
    for ax, p in zip(axes[:, 0], ps):
        pts = [q for q in tr.get(p["uav"], []) if p["t0"] - 1 <= q[0] <= p["t1"] + 1]
        ts = [q[0] - t0 for q in pts]
        ax.plot(ts, [q[3] for q in pts], color="tab:blue", label="altitude m")
        ax.plot(ts, [math.hypot(q[1] - p["object"][0], q[2] - p["object"][1]) for q in pts],
                color="tab:red", label="distance to object m")
        ax.set_title(f"uav {p['uav']} pick at {p['t0'] - t0:.0f} s: "
                     f"{'picked' if p['picked'] else 'gave up'}")
        ax.set_xlabel("mission time s")
        ax.legend(loc="upper right")
        ax.grid(True, alpha=0.3)
    if not ps:
        axes[0, 0].text(0.5, 0.5, "no pick in this recording", ha="center", va="center")
        axes[0, 0].set_title("picks")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _fig_field(rec, tr, fld, plt, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 6))
    if fld is not None:
        from fleet.mission.partition import equal_area

        x, y = fld.area.exterior.xy
        ax.plot(x, y, color="black", label="field")
        n = len(tr) or 1
        for part in equal_area(fld.area, fld.drop_zone, n)[0]:
            px, py = part.exterior.xy
            ax.fill(px, py, alpha=0.08)
            ax.plot(px, py, color="grey", lw=0.6, ls="--")
        zx, zy = fld.drop_zone.exterior.xy
        ax.fill(zx, zy, color="gold", alpha=0.5, label="drop zone")
    for i, (u, pts) in enumerate(sorted(tr.items())):
        ax.plot([q[1] for q in pts], [q[2] for q in pts], color=COLORS[i % 6], lw=1,
                label=f"uav {u} path")
    seen, got = [], []
    for x in rec.of_kind("event"):
        ev = x.json()
        data = ev.get("data") or {}
        if "e_m" in data:
            (got if ev["kind"] == "picked" else seen).append((data["e_m"], data["n_m"]))
    if seen:
        ax.scatter(*zip(*seen), marker="o", facecolors="none", edgecolors="red", label="seen")
    if got:
        ax.scatter(*zip(*got), marker="x", color="red", s=60, label="picked")
    ax.set_aspect("equal")
    ax.set_xlabel("east m")
    ax.set_ylabel("north m")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7)
    else:
        ax.text(0.5, 0.5, "no position in this recording", transform=ax.transAxes,
                ha="center")
    ax.set_title("field, paths and discs")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _fig_timeline(rec, spans, plt, path: Path, only: set[str] | None = None) -> None:
    fig, ax = plt.subplots(figsize=(9, 1.2 + 0.6 * max(1, len(spans))))
    t0 = rec.messages[0].log_ns / 1e9 if rec.messages else 0.0
    names = sorted({s[2] for v in spans.values() for s in v})
    cmap = {n: COLORS[i % 6] if i < 6 else f"C{i}" for i, n in enumerate(names)}
    for row, (u, v) in enumerate(sorted(spans.items())):
        for a, b, name in v:
            if only is None or name in only:
                ax.barh(row, max(b - a, 0.1), left=a - t0, color=cmap[name], label=name)
    handles = {}
    for h, lab in zip(*ax.get_legend_handles_labels()):
        handles.setdefault(lab, h)
    if handles:
        ax.legend(handles.values(), handles.keys(), fontsize=7, loc="upper right", ncol=3)
    else:
        ax.text(0.5, 0.5, "none in this recording", transform=ax.transAxes, ha="center")
    ax.set_yticks(range(len(spans)), [f"uav {u}" for u in sorted(spans)])
    ax.set_xlabel("mission time s")
    ax.set_title("drop-zone lease: waits and holds" if only else "mission states")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_all(rec: mcapio.Recording, out: Path, field_path: str | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    tr, spans = tracks(rec), state_spans(rec)
    files = [out / "picks.png", out / "field.png", out / "timeline.png", out / "lease.png"]
    _fig_picks(rec, tr, plt, files[0])
    _fig_field(rec, tr, _field(rec, field_path), plt, files[1])
    _fig_timeline(rec, spans, plt, files[2])
    _fig_timeline(rec, spans, plt, files[3], only={"waiting_to_drop", "drop"})
    return files


def main(args: argparse.Namespace) -> int:
    rec = mcapio.read(args.recording)
    for f in write_all(rec, Path(args.out), args.field):
        print(f)
    return 0
