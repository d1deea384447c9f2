"""``fleet mission ...``: plan a field and look at it; run the strategy simulator.

``fleet mission plan --field FILE --uavs N --out plan.png`` draws the plan and prints a summary
(JSON) of the partitions; ``fleet mission sim`` runs the fast simulator on one layout.
"""

from __future__ import annotations

import argparse
import json
import sys

from fleet import log

_log = log.get("fleet.mission")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("mission", help="plan fields, draw plans, simulate strategies")
    sub = p.add_subparsers(dest="mission_command", metavar="SUBCOMMAND", required=True)
    pl = sub.add_parser("plan", help="partitions, paths and spots for N uavs, drawn to a PNG")
    pl.add_argument("--field", required=True, help="field TOML (see deploy/field-*.toml)")
    pl.add_argument("--uavs", type=int, default=3)
    pl.add_argument("--out", default="plan.png")
    pl.set_defaults(func=main)
    sm = sub.add_parser("sim", help="run the fast strategy simulator once")
    sm.add_argument("--field", required=True)
    sm.add_argument("--uavs", type=int, default=3)
    sm.add_argument("--discs", type=int, default=6)
    sm.add_argument("--strategy", default="shared", choices=["riscuer", "scan-first", "shared", "oracle"])
    sm.add_argument("--seed", type=int, default=1)
    sm.add_argument("--lose-uav", type=int, default=None)
    sm.add_argument("--lose-at-s", type=float, default=None)
    sm.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from fleet.mission.field import load
    from fleet.mission.plan import build_plan

    field = load(args.field)
    plan = build_plan(field, args.uavs)
    if args.mission_command == "plan":
        from fleet.mission.plot import draw

        out = draw(plan, args.out)
        _log.info("plan for %d uavs drawn to %s", args.uavs, out)
        summary = {"field": field.name, "area_m2": round(field.area.area, 1), "png": str(out),
                   "footprint_m": round(plan.footprint_m, 2),
                   "uavs": [{"uav": u.uav, "area_m2": round(u.partition.area, 1), "lanes": len(u.lanes),
                             "wait_enu": [round(v, 2) for v in u.wait_xy],
                             "home_enu": [round(v, 2) for v in u.home_xy]} for u in plan.uavs]}
        print(json.dumps(summary), file=sys.stdout)
        return 0
    from fleet.fastsim.strategy import Sim

    r = Sim(plan, args.strategy, args.seed, n_discs=args.discs, lose_at_s=args.lose_at_s,
            lose_uav=args.lose_uav).run()
    print(json.dumps({"strategy": args.strategy, "seed": args.seed, "time_s": round(r.time_s, 1),
                      "delivered": r.delivered, "discs": r.discs, "completed": r.completed,
                      "zone_overlap_s": r.zone_overlap_s, "steps": r.steps}))
    return 0
