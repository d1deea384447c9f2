"""Fresh keys for one run on this machine: how ``fleet demo`` and ``fleet sim mission`` fly
the secured fleet from a plain loopback fleet file such as ``deploy/local.toml``.

:func:`secure_run` makes a CA, every drone's certificate and signing key and one operator's
(``sim``) in ``<run>/keys`` and writes ``<run>/fleet.toml``: the same fleet in tls mode
(``tls/`` endpoints, the roster's access control).  A fleet file already in tls mode is used
as it is; ``plain=True`` keeps plain mode and says so in the log.
"""

from __future__ import annotations

from pathlib import Path

from fleet import config as fconfig, log

_log = log.get("fleet.trust")
RUN_OPERATOR = "sim"


def make_keys(keys: Path, cfg: fconfig.FleetConfig, operators: list[str]) -> Path:
    """A fresh CA in ``keys`` and every roster drone's and ``operators``' keys (what ``fleet
    keys init`` and ``fleet keys issue --all`` write)."""
    from fleet.trust import pki
    from fleet.trust.files import signing_key_path
    from fleet.trust.zsec import Role

    pki.make_ca(keys, cfg.fleet)
    for u in cfg.roster:
        pki.issue(keys, Role.uav(u).cn)
        pki.write_signing_key(signing_key_path(keys, u))
    for o in operators:
        pki.issue(keys, Role.operator(o).cn)
    return keys


def secure_run(config_path: str, run: Path, plain: bool = False
               ) -> tuple[fconfig.FleetConfig, str]:
    """(fleet config, path of the fleet file every process of the run is given)."""
    cfg = fconfig.load(config_path)
    if cfg.security.mode == "tls":
        return cfg, config_path
    if plain:
        _log.warning("PLAIN mode asked for (--plain): no TLS, no access control, one shared "
                     "signing key; for tests only")
        return cfg, config_path
    operators = [*cfg.security.operators, RUN_OPERATOR]
    keys = make_keys((run / "keys").resolve(), cfg, operators)
    secured = fconfig.secured(cfg, str(keys), operators=operators)
    path = run / "fleet.toml"
    path.write_text(fconfig.dumps(secured))
    _log.info("secured fleet for this run: fresh keys in %s, fleet file %s (mutual TLS, "
              "access control)", keys, path)
    return fconfig.load(path), str(path)
