"""Pictures of a simulated mission for its run folder (matplotlib, Agg backend; no display).

* ``field.png``: the field, its partitions and drop zone (the plan), the paths the vehicles
  really flew and the discs where they started and where they ended (the simulator's truth);
* ``picks.png``: for each approach to a disc (the truth's ``approaches``, split where a drone
  left it for more than ``GAP_S``), altitude and horizontal distance to the disc over time.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)

from fleet.mission.plot import COLOURS  # noqa: E402

GAP_S = 3.0
MAX_PANELS = 24


def field_picture(plan, truth: dict, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(9, 7), dpi=100)
    fx, fy = plan.field.area.exterior.xy
    ax.fill(fx, fy, color="#f4f4f0", zorder=0)
    ax.plot(fx, fy, color="black", lw=1.5, zorder=3)
    for i, u in enumerate(plan.uavs):
        col = COLOURS[i % len(COLOURS)]
        px, py = u.partition.exterior.xy
        ax.fill(px, py, color=col, alpha=0.12, zorder=1)
        ax.plot(px, py, color=col, lw=0.8, ls="--", zorder=2)
    zx, zy = plan.field.drop_zone.exterior.xy
    ax.fill(zx, zy, color="#d62728", alpha=0.5, zorder=4, label="drop zone")
    for i, (uav, path) in enumerate(sorted(truth.get("paths", {}).items())):
        if path:
            col = COLOURS[i % len(COLOURS)]
            ax.plot([p[1] for p in path], [p[2] for p in path], color=col, lw=1.0, zorder=5,
                    label=f"uav {uav} flown")
    for d in truth.get("discs_start", []):
        ax.plot(d["e_m"], d["n_m"], marker="o", ms=8, mfc=d["color"], mec="black", ls="none",
                zorder=6)
        ax.text(d["e_m"] + 0.4, d["n_m"] + 0.4, str(d["id"]), fontsize=8, zorder=7)
    for d in truth.get("discs", []):
        ax.plot(d["e_m"], d["n_m"], marker="s" if d["delivered"] else "x", ms=6, color="black",
                ls="none", zorder=7)
    ax.plot([], [], marker="o", mfc="white", mec="black", ls="none", label="disc at start")
    ax.plot([], [], marker="s", color="black", ls="none", label="disc delivered")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{plan.field.name}: partitions, paths flown (truth), discs")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out


def approaches(truth: dict, t0: float) -> list[tuple[str, int, list]]:
    """(uav, disc, [[t_s, u_m, dist_m], ...]) per approach, times from ``t0``."""
    out = []
    for uav, rows in sorted(truth.get("approaches", {}).items()):
        seg: list = []
        disc = None
        for t, d, u, dist in rows:
            if seg and (d != disc or t - seg[-1][0] - t0 > GAP_S):
                out.append((uav, disc, seg))
                seg = []
            disc = d
            seg.append([t - t0, u, dist])
        if seg:
            out.append((uav, disc, seg))
    return [a for a in out if len(a[2]) >= 5 and min(r[1] for r in a[2]) < 1.5]


def picks_picture(truth: dict, t0: float, out: Path) -> Path:
    segs = approaches(truth, t0)[:MAX_PANELS]
    n = max(1, len(segs))
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows), dpi=90,
                             squeeze=False)
    for ax in axes.flat[len(segs):]:
        ax.axis("off")
    for ax, (uav, disc, seg) in zip(axes.flat, segs):
        ts = [r[0] for r in seg]
        ax.plot(ts, [r[1] for r in seg], color="#1f78b4", label="altitude (m)")
        ax.plot(ts, [r[2] for r in seg], color="#d95f02", label="distance to disc (m)")
        ax.set_title(f"uav {uav}, disc {disc}", fontsize=9)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.tick_params(labelsize=7)
    if segs:
        axes.flat[0].legend(fontsize=7)
    else:
        axes.flat[0].text(0.5, 0.5, "no approach to a disc", ha="center", va="center")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
