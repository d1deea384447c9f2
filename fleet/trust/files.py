"""Where each process's key files are, from the fleet file, checked before use.

In tls mode the fleet file's ``[security] keys_dir`` holds what ``fleet keys`` wrote:
``ca.pem`` (the CA certificate; ``ca.key`` stays with whoever issues keys), and per identity
``<cn>.pem`` / ``<cn>.key`` (``uav-<N>``, ``operator-<name>``, ``router-<name>``) and each
drone's MAVLink signing key ``uav-<N>.sign``.  ``[security] ca`` and ``[[uav]] cert``/``key``
override the default paths.  A private key that others can read is refused
(:func:`check_private`); :func:`write_private` writes 0600 from the start.  No ``cryptography``
import here: the daemons load this module on every start.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import TYPE_CHECKING

from fleet.errors import ConfigError, FleetError

if TYPE_CHECKING:
    from fleet.config import FleetConfig
    from fleet.trust.zsec import Role


CA_CERT, CA_KEY = "ca.pem", "ca.key"


class KeyFileError(FleetError):
    """A key or certificate file is missing, unsafe or would be overwritten."""


def identity_files(out: Path, cn: str) -> tuple[Path, Path]:
    """(certificate, private key) of identity ``cn`` in the keys folder ``out``."""
    return out / f"{cn}.pem", out / f"{cn}.key"


def write_private(path: Path, data: bytes, force: bool) -> None:
    """Write ``data`` to ``path`` readable by its owner only (0600 from the start)."""
    if path.exists() and not force:
        raise KeyFileError(f"{path} exists: not overwritten (use --force to replace it)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, data)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def check_private(path: str | os.PathLike[str]) -> Path:
    """``path`` if it is a regular file that only its owner can read or write."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise KeyFileError(f"key file {p}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise KeyFileError(f"key file {p} is not a regular file")
    if st.st_mode & 0o077:
        raise KeyFileError(f"key file {p} has mode {stat.S_IMODE(st.st_mode):04o}: others can "
                           f"read it; refused (chmod 600 {p})")
    return p


def signing_key_path(keys_dir: str | Path, uav: int) -> Path:
    return Path(keys_dir) / f"uav-{uav}.sign"


def _exists(p: Path, what: str) -> Path:
    if not p.is_file():
        raise KeyFileError(f"{what} {p} is missing (make it with `fleet keys issue`)")
    return p


def identity_paths(cfg: "FleetConfig", role: "Role") -> tuple[Path, Path, Path]:
    """(CA certificate, certificate, private key) of ``role``'s fleet session."""
    sec = cfg.security
    d = Path(sec.keys_dir)
    ca = Path(sec.ca) if sec.ca else d / CA_CERT
    cert, key = d / f"{role.cn}.pem", d / f"{role.cn}.key"
    if role.kind == "uav":
        u = cfg.member(int(role.name))
        cert, key = Path(u.cert) if u.cert else cert, Path(u.key) if u.key else key
    elif role.kind == "operator" and role.name not in sec.operators:
        raise ConfigError("$.security.operators", f"operator {role.name!r} is not listed "
                          f"(operators: {', '.join(sec.operators) or 'none'})")
    elif role.kind == "router" and role.name not in sec.routers:
        raise ConfigError("$.security.routers", f"router {role.name!r} is not listed")
    _exists(ca, "CA certificate")
    _exists(cert, f"certificate of {role.cn}")
    check_private(_exists(key, f"private key of {role.cn}"))
    return ca, cert, key


def default_operator(cfg: "FleetConfig") -> "Role":
    """The role of a ground-station tool: the first operator of the fleet file."""
    from fleet.trust.zsec import Role

    ops = cfg.security.operators
    if cfg.security.mode == "tls" and not ops:
        raise ConfigError("$.security.operators", "no operator: a ground-station tool needs an "
                          "operator certificate (list a name here and run `fleet keys issue "
                          "--operator NAME`)")
    return Role.operator(ops[0] if ops else "plain")


def signing_keys(cfg: "FleetConfig") -> dict[int, bytes]:
    """Each roster drone's MAVLink 2 signing key (plain mode: the fleet's one shared key)."""
    if cfg.security.mode == "plain":
        key = cfg.signing_key()
        return dict.fromkeys(cfg.roster, key)
    out = {}
    for uav in cfg.roster:
        p = check_private(_exists(signing_key_path(cfg.security.keys_dir, uav),
                                  f"signing key of drone {uav}"))
        try:
            key = bytes.fromhex(p.read_text().strip())
        except ValueError:
            raise KeyFileError(f"signing key {p}: expected 64 hex digits") from None
        if len(key) != 32:
            raise KeyFileError(f"signing key {p}: 32 bytes expected, got {len(key)}")
        out[uav] = key
    return out


def private_socket_dir(endpoint: str) -> Path | None:
    """Make sure a ``unixsock-stream/`` endpoint's socket is in a folder that only this user
    can enter: its folder, or one above it, is ours with no access for group and others, and
    every folder between is ours too (so nobody else can swap one).  A missing folder is made
    0700.  Other endpoints: None."""
    if not endpoint.startswith("unixsock-stream/"):
        return None
    sock = Path(endpoint[len("unixsock-stream/"):])
    d = sock.parent
    if not d.exists():
        d.mkdir(mode=0o700, parents=True)
    uid = os.getuid()
    for p in [d, *d.parents]:
        st = p.stat()
        if st.st_uid != uid:
            break
        if not st.st_mode & 0o077:
            return d
    raise KeyFileError(f"local socket folder {d}: others can enter it (no folder of this user's "
                       f"alone on its path): chmod 700 {d}, or name another in [[uav]] local")


class StampFile:
    """The last MAVLink signing timestamp of one drone's stream, kept across restarts (so a
    daemon whose clock went back after a restart does not sign frames its peers take for
    replays).  In tls mode beside the drone's keys, else beside its local socket.  Saved twice a
    second: created once (0600), then rewritten in place, one fixed-width write each (a rename
    per save cost the daemon's owner thread a sixth of its time at 24 drones)."""

    WIDTH = 20  # digits: a 48-bit stamp has at most 15

    def __init__(self, cfg: "FleetConfig", uav: int) -> None:
        d = cfg.security.keys_dir if cfg.security.mode == "tls" else ""
        if not d:
            ep = cfg.local_endpoint(uav)
            d = str(Path(ep.split("/", 1)[1]).parent) if ep.startswith("unixsock") else ""
        self.path = Path(d) / f"uav-{uav}.sigstamp" if d else None
        self._fd: int | None = None

    def load(self) -> int:
        if self.path is None:
            return 0
        try:
            return int(self.path.read_text().strip() or 0)
        except (OSError, ValueError):
            return 0

    def save(self, stamp: int) -> None:
        if self.path is None:
            return
        data = f"{stamp:0{self.WIDTH}d}\n".encode()
        try:
            if self._fd is None:
                write_private(self.path, data, force=True)
                self._fd = os.open(self.path, os.O_WRONLY)
            else:
                os.pwrite(self._fd, data, 0)
        except OSError:
            pass  # read-only keys folder: the clock alone then

    def close(self, stamp: int | None = None) -> None:
        """Save ``stamp`` (when given) a last time and let the file go."""
        if stamp is not None:
            self.save(stamp)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
