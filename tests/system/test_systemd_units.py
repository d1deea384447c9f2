"""The systemd units of deploy/systemd/ (issue 16): `systemd-analyze verify` accepts them, and
the daemon started the way its unit starts it (the unit's own ExecStart= and Environment=, with
%i and ${...} expanded as systemd does) exits with the codes the restart policy is keyed on:
2 for a bad fleet file (RestartPreventExitStatus: no restart), 3 when its link cannot open,
death by SIGKILL for a killed process (Restart=on-failure restarts both), 0 on SIGTERM.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest

from fleet import config
from tests import fleetfile
from tests.wait import wait_for

pytestmark = pytest.mark.system

UNITS = Path(__file__).resolve().parents[2] / "deploy" / "systemd"
INSTALLED = "/opt/fleet/venv/bin/fleet"  # the path the units name (ExecStart= takes no variable)


def unit(name: str) -> dict[str, list[str]]:
    """The [Service] and [Unit] keys of a unit file, each key's values in order."""
    out: dict[str, list[str]] = {}
    for line in (UNITS / name).read_text().splitlines():
        line = line.strip()
        if line and not line.startswith(("#", "[")):
            key, _, value = line.partition("=")
            out.setdefault(key, []).append(value)
    return out


def wrapper(tmp: Path) -> Path:
    """An executable standing for the installed `fleet`: this test's interpreter and path."""
    exe = tmp / "fleet"
    exe.write_text(f"#!/bin/sh\nexec {sys.executable} -m fleet.cli_main \"$@\"\n")
    exe.chmod(0o755)
    return exe


def test_units_pass_systemd_analyze_verify(tmp_path):
    tool = shutil.which("systemd-analyze")
    assert tool, "systemd-analyze is not installed (`make test` installs it: tests/deps.py)"
    exe = wrapper(tmp_path)
    names = []
    for src in sorted(UNITS.glob("*.service")):
        (tmp_path / src.name).write_text(src.read_text().replace(INSTALLED, str(exe)))
        names.append(str(tmp_path / src.name.replace("@.", "@1.")))
    assert len(names) == 3, names
    r = subprocess.run([tool, "verify", *names], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "SYSTEMD_LOG_LEVEL": "notice"})
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr
    worker = unit("fleet-worker@.service")
    assert worker["BindsTo"] == ["fleet-peer@%i.service"]
    assert "fleet-peer@%i.service" in worker["After"][0].split()
    for name in ("fleet-peer@.service", "fleet-worker@.service", "fleet-router@.service"):
        u = unit(name)
        assert u["Restart"] == ["on-failure"] and u["RestartPreventExitStatus"] == ["2"], name
        assert u["User"] == ["fleet"] and "--log-format json" in u["ExecStart"][0], name


def unit_command(name: str, uav: int, env: dict[str, str], exe: Path) -> tuple[list[str], dict]:
    """ExecStart= of ``name`` for instance ``uav`` as systemd runs it: Environment= lines, then
    ``env`` (what /etc/fleet/fleet.env would set), ``${X}`` as one word, ``%i`` the instance."""
    u = unit(name)
    values = {}
    for line in u.get("Environment", []):
        k, _, v = line.replace("%i", str(uav)).partition("=")
        values[k] = v
    values.update(env)
    words = []
    for word in u["ExecStart"][0].replace("%i", str(uav)).split():
        words.append(re.sub(r"\$\{(\w+)\}", lambda mt: values[mt.group(1)], word))
    words[0] = words[0].replace(INSTALLED, str(exe))
    return words, {**os.environ, **values}


def test_daemon_exit_codes_as_its_unit_runs_it(tmp_path):
    exe = wrapper(tmp_path)
    assert "2" in unit("fleet-peer@.service")["RestartPreventExitStatus"][0].split()
    bad = tmp_path / "bad.toml"
    bad.write_text('fleet = "t"\n[security]\nmode = "plain"\nsigning_key_hex = "' + "ab" * 32
                   + '"\n[[uav]]\nid = 1\nlisten = ["nowhere"]\n')
    run = tmp_path / "run"  # the unit's RuntimeDirectory=, made by systemd before the start
    cmd, env = unit_command("fleet-peer@.service", 1, {"FLEET_CONFIG": str(bad),
                                                      "XDG_RUNTIME_DIR": str(run)}, exe)
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stderr  # a bad config: no restart
    assert "bad config at `$.uav[0]`" in r.stderr and '"level": "error"' in r.stderr

    cfg, _ = fleetfile.make(tmp_path, n=2)
    cfg = msgspec.structs.replace(  # the local socket where the unit puts it
        cfg, uav=[msgspec.structs.replace(u, local="") for u in cfg.uav])
    good = tmp_path / "good.toml"
    good.write_text(config.dumps(cfg))
    cmd, env = unit_command("fleet-peer@.service", 1, {"FLEET_CONFIG": str(good),
                                                      "XDG_RUNTIME_DIR": str(run)}, exe)
    # (exit 3, a failure while running, is tested in tests/unit/test_cli_exit_codes.py: the
    # daemon makes its own private socket folder, so a missing runtime folder is no longer one)
    run.mkdir()
    # killed, then started again as Restart= does (a stale socket file must not stop it), then
    # stopped by systemctl's SIGTERM
    for k, (sig, code) in enumerate(((signal.SIGKILL, -signal.SIGKILL), (signal.SIGTERM, 0))):
        log = tmp_path / f"peer{k}.log"
        with open(log, "wb") as out:
            p = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT,
                                 start_new_session=True)
        try:
            wait_for(lambda: "peer daemon up" in log.read_text() or p.poll() is not None, 20,
                       "the daemon up")
            assert p.poll() is None, log.read_text()
            p.send_signal(sig)
            p.wait(15)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait(5)
        text = log.read_text()
        assert p.returncode == code, (sig, text[-2000:])
    assert '"msg": "peer daemon down"' in text  # JSON lines for the journal
