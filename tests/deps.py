"""What the test suite needs from the machine, checked (and installed, as root) before it runs.

``python -m tests.deps`` (run by ``make test`` before pytest): every tool a test layer needs is
looked up; missing ones are installed with apt-get when this is a Debian machine and we are root,
otherwise the run stops with the list of what is missing and the command that gets it.  The suite
itself then fails on any skipped test (``tests/conftest.py``), so no layer is ever left out
silently.  ``FLEET_ALLOW_SKIPS=1`` is the escape hatch for a developer's partial run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

# tool on PATH -> (Debian package, the tests that need it)
TOOLS: dict[str, tuple[str, str]] = {
    "spin": ("spin", "the SPIN model checks of the drop-zone lease (tests/unit/test_zone_model.py)"),
    "gcc": ("gcc", "compiling the SPIN verifiers"),
    "ip": ("iproute2", "the fault tests' network namespaces (tests/faults)"),
    "nft": ("nftables", "the fault tests' partitions and loss"),
    "iptables": ("iptables", "the fault tests"),
    "tc": ("iproute2", "the fault tests' bandwidth limits"),
    "chromium": ("chromium", "the live map's browser test (tests/system/test_map_browser.py)"),
    "chromedriver": ("chromium-driver", "driving Chromium from the browser test (Selenium)"),
    "systemd-analyze": ("systemd", "checking the units in deploy/systemd (tests/system/test_systemd_units.py)"),
}
SBIN = ["/usr/sbin", "/sbin"]


def which(tool: str) -> str | None:
    path = os.environ.get("PATH", "") + ":" + ":".join(SBIN)
    return shutil.which(tool, path=path)


def missing() -> dict[str, tuple[str, str]]:
    return {t: v for t, v in TOOLS.items() if which(t) is None}


def problems() -> list[str]:
    out = [f"`{t}` (Debian package {pkg}): needed by {why}" for t, (pkg, why) in missing().items()]
    if os.geteuid() != 0:
        out.append("root: the fault tests make network namespaces (run `make test` as root)")
    return out


def install(packages: list[str]) -> None:
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    print(f"tests.deps: installing {' '.join(packages)} with apt-get", flush=True)
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env, timeout=600)
    subprocess.run(["apt-get", "install", "-y", "-qq", *packages], check=True, env=env,
                   timeout=900, stdout=subprocess.DEVNULL)


def main() -> int:
    need = sorted({pkg for pkg, _ in missing().values()})
    if need and os.geteuid() == 0 and Path("/usr/bin/apt-get").exists():
        install(need)
    left = problems()
    if left:
        print("make test: the suite cannot run every layer on this machine; missing:", file=sys.stderr)
        for line in left:
            print(f"  - {line}", file=sys.stderr)
        pkgs = sorted({TOOLS[t][0] for t in missing()})
        if pkgs:
            print(f"get them with: sudo apt-get install -y {' '.join(pkgs)}", file=sys.stderr)
        print("(FLEET_ALLOW_SKIPS=1 make test runs what it can and skips the rest)", file=sys.stderr)
        return 0 if os.environ.get("FLEET_ALLOW_SKIPS") == "1" else 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
