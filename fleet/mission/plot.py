"""Draw a mission plan: field, drop zone, partitions, coverage paths, waiting spots, homes.

Uses matplotlib's Agg backend (no display needed); writes a PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)

from fleet.mission.plan import Plan  # noqa: E402

COLOURS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#1f78b4"]


def draw(plan: Plan, out: str | Path, title: str | None = None) -> Path:
    fig, ax = plt.subplots(figsize=(9, 7), dpi=110)
    fx, fy = plan.field.area.exterior.xy
    ax.fill(fx, fy, color="#f4f4f0", zorder=0)
    ax.plot(fx, fy, color="black", lw=1.5, zorder=3, label="field")
    for i, u in enumerate(plan.uavs):
        col = COLOURS[i % len(COLOURS)]
        px, py = u.partition.exterior.xy
        ax.fill(px, py, color=col, alpha=0.15, zorder=1)
        ax.plot(px, py, color=col, lw=1.0, zorder=2)
        path = [u.home_xy]
        for ln in u.lanes:
            path += [ln.start, ln.end]
        xs, ys = zip(*path)
        ax.plot(xs, ys, color=col, lw=1.1, zorder=4, label=f"uav {u.uav}: {len(u.lanes)} lanes, "
                f"{u.partition.area:.0f} m²")
        ax.plot(*u.start_xy, marker=">", color=col, ms=8, zorder=6)
        ax.plot(*u.wait_xy, marker="o", mfc="white", mec=col, mew=2, ms=9, zorder=6)
        ax.plot(*u.home_xy, marker="^", color=col, ms=9, zorder=6)
        c = u.partition.representative_point()
        ax.text(c.x, c.y, f"Q{u.uav}", fontsize=14, weight="bold", color=col, ha="center",
                va="center", zorder=7, bbox=dict(fc="white", ec="none", alpha=0.7))
    zx, zy = plan.field.drop_zone.exterior.xy
    ax.fill(zx, zy, color="#d62728", alpha=0.6, zorder=5, label="drop zone")
    ax.plot(*plan.drop_xy, marker="x", color="black", ms=8, zorder=6)
    ax.plot([], [], marker="o", mfc="white", mec="grey", mew=2, ls="none", label="waiting spot")
    ax.plot([], [], marker="^", color="grey", ls="none", label="home")
    ax.plot([], [], marker=">", color="grey", ls="none", label="path start")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    m = plan.field.mission
    ax.set_title(title or f"{plan.field.name}: {len(plan.uavs)} uavs, footprint {plan.footprint_m:.1f} m "
                 f"at {m.search_alt_m:g} m, overlap {m.overlap:.0%}")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
