"""``fleet keys init|issue``: the fleet's certificate authority and its members' keys.

``fleet keys init --config FLEET.toml --out DIR`` makes the CA (``ca.pem``, ``ca.key``);
``fleet keys issue --config FLEET.toml --out DIR --uav N`` a drone's certificate and key
(common name ``uav-N``) and its MAVLink signing key (``uav-N.sign``); ``--operator NAME`` an
operator's (``operator-NAME``, the name must be in ``[security] operators``); ``--all`` every
roster drone and listed operator.  Files are written 0600 and never overwritten without
``--force``.  Keep ``ca.key`` off the drones: each drone needs ``ca.pem``, its own files and the
other drones' ``.sign`` files (to verify their states).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fleet import config as fconfig
from fleet.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("keys", help="make the fleet's CA and its drones' and operators' keys")
    ks = p.add_subparsers(dest="keys_command", metavar="ACTION", required=True)
    i = ks.add_parser("init", help="make the fleet's certificate authority in DIR")
    i.add_argument("-c", "--config", required=True, help="fleet file (TOML)")
    i.add_argument("--out", required=True, help="keys folder")
    i.add_argument("--force", action="store_true", help="replace existing files")
    i.set_defaults(func=init_main)
    s = ks.add_parser("issue", help="a drone's or an operator's certificate and keys")
    s.add_argument("-c", "--config", required=True, help="fleet file (TOML)")
    s.add_argument("--out", required=True, help="keys folder (with the CA)")
    who = s.add_mutually_exclusive_group(required=True)
    who.add_argument("--uav", type=int, help="a roster drone's id")
    who.add_argument("--operator", help="an operator listed in [security] operators")
    who.add_argument("--router", help="a router listed in [security] routers")
    who.add_argument("--all", action="store_true", help="every drone and listed operator")
    s.add_argument("--force", action="store_true", help="replace existing files")
    s.set_defaults(func=issue_main)


def _load(path: str) -> fconfig.FleetConfig:
    """The fleet file, whether or not its keys exist yet (they are what we are making)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError("$", f"cannot read fleet file: {exc.strerror}", str(p)) from None
    raw = fconfig.convert_toml(text, fconfig.FleetConfig, str(p))
    import msgspec

    plain = msgspec.structs.replace(raw.security, mode="plain")
    return fconfig._check(msgspec.structs.replace(raw, security=plain), str(p))


def init_main(args: argparse.Namespace) -> int:
    from fleet.trust import pki

    cfg = _load(args.config)
    cert = pki.make_ca(Path(args.out), cfg.fleet, force=args.force)
    print(f"fleet {cfg.fleet}: CA made: {cert} (keep {Path(args.out) / pki.CA_KEY} off the "
          "drones)")
    return 0


def issue_main(args: argparse.Namespace) -> int:
    from fleet.trust import pki
    from fleet.trust.files import signing_key_path
    from fleet.trust.zsec import Role

    cfg = _load(args.config)
    out = Path(args.out)
    roles: list[Role] = []
    if args.all:
        roles = [Role.uav(u) for u in cfg.roster]
        roles += [Role.operator(o) for o in cfg.security.operators]
        roles += [Role.router(r) for r in cfg.security.routers]
    elif args.uav is not None:
        cfg.member(args.uav)  # an unknown drone id is refused
        roles = [Role.uav(args.uav)]
    elif args.operator is not None:
        if args.operator not in cfg.security.operators:
            raise ConfigError("--operator", f"{args.operator!r} is not in [security] operators "
                              f"of {args.config} ({', '.join(cfg.security.operators) or 'none'})")
        roles = [Role.operator(args.operator)]
    else:
        if args.router not in cfg.security.routers:
            raise ConfigError("--router", f"{args.router!r} is not in [security] routers")
        roles = [Role.router(args.router)]
    for role in roles:
        sign = signing_key_path(out, int(role.name)) if role.kind == "uav" else None
        if sign is not None and sign.exists() and not args.force:
            raise pki.KeyFileError(f"{sign} exists: not overwritten (use --force to replace it)")
        cert, key = pki.issue(out, role.cn, force=args.force)
        line = f"{role.cn}: {cert}, {key}"
        if sign is not None:
            line += f", {pki.write_signing_key(sign, args.force)}"
        print(line)
    return 0
