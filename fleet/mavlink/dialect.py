"""Generate and load the Python module of ``fleet.xml`` with pymavlink's mavgen.

The module is generated on first use into a cache folder keyed by the XML's hash
(``$FLEET_CACHE_DIR`` or ``~/.cache/fleet``), written to a temporary name and renamed so that
several processes starting at once never see half a file.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import importlib.util
import os
import tempfile
from functools import cache
from pathlib import Path
from types import ModuleType

XML = Path(__file__).with_name("fleet.xml")


def _cache_dir() -> Path:
    base = os.environ.get("FLEET_CACHE_DIR") or os.path.join(Path.home(), ".cache", "fleet")
    return Path(base) / "mavlink"


def _generate(target: Path) -> None:
    from pymavlink.generator import mavgen

    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        out = Path(tmp) / "fleet_dialect.py"
        opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3", validate=False)
        with contextlib.redirect_stdout(io.StringIO()):  # mavgen narrates on stdout
            ok = mavgen.mavgen(opts, [str(XML)])
        if not ok:
            raise RuntimeError(f"mavgen failed on {XML}")
        os.replace(out, target)


@cache
def load() -> ModuleType:
    """The generated dialect module (MAVLink 2, with FLEET_STATE)."""
    digest = hashlib.sha256(XML.read_bytes()).hexdigest()[:16]
    target = _cache_dir() / f"fleet_dialect_{digest}.py"
    if not target.exists():
        _generate(target)
    spec = importlib.util.spec_from_file_location(f"fleet_dialect_{digest}", target)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
