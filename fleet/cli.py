"""The ``fleet`` command: a thin parser; each command group lives next to its code.

Every group module offers ``register(subparsers)``, which adds its parser and sets
``func=main`` where ``main(args) -> int``.  Zenoh's flag names are shared where they apply
(``-m/--mode``, ``-e/--connect``, ``-l/--listen``, ``-c/--config``).

Exit codes (:mod:`fleet.errors`; the systemd units in ``deploy/systemd/`` rely on them): 2 for
a bad fleet file or command line (never restarted), 3 for a link or device that failed while
running, 70 for an unexpected exception (both restarted), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import os
import importlib
import sys

from fleet import __version__, log
from fleet.errors import EXIT_CRASH, FleetError

# command group -> module that registers it.  Imported lazily so `fleet --help` stays fast.
GROUPS: dict[str, str] = {
    "peer": "fleet.peer.cli",
    "gcs": "fleet.gcs.cli",
    "demo": "fleet.demo",
    "zone": "fleet.consensus.cli",
    "sim": "fleet.sim.cli",
    "vision": "fleet.vision.cli",
    "mission": "fleet.mission.cli",
    "worker": "fleet.worker.cli",
    "router": "fleet.peer.router",
    "keys": "fleet.trust.cli",
}


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fleet", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"fleet {__version__}")
    parser.add_argument("--log-format", choices=["plain", "json"], default="plain")
    parser.add_argument("--log-level", default=os.environ.get("FLEET_LOG_LEVEL", "INFO"),
                        help="DEBUG, INFO, WARNING, ERROR (default: $FLEET_LOG_LEVEL or INFO)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = next((a for a in argv if a in GROUPS), None)
    for name, module in GROUPS.items():
        if wanted is not None and name != wanted:
            sub.add_parser(name, help=f"see `fleet {name} --help`")
            continue
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name and module.startswith(exc.name):
                continue  # this group is not part of this build yet
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    log.setup(args.log_format, args.log_level)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    try:
        return int(func(args) or 0)
    except FleetError as exc:
        log.get("fleet.cli").error("%s", exc)
        print(f"fleet: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # a bug or a dead thread: say so, exit for a restart
        log.get("fleet.cli").critical("crashed: %s: %s", type(exc).__name__, exc, exc_info=exc)
        return EXIT_CRASH


def entry() -> None:
    sys.exit(main())
