"""Each drone in its own network namespace, faults injected with nftables on the receiving side.

Layout of one lab (``prefix`` is unique per test: ``fltz`` + the test process's pid in hex +
a tag, for example ``fltz01a2f3a``, see :func:`lab_prefix`)::

    <prefix>br          a namespace holding only the bridge ``br0`` and the host ends of the veths
    <prefix>d<i>        drone i: ``lo`` and ``eth0`` = 10.213.0.<i>/24 (the other veth end)

Nothing is created in the root namespace: the veth pairs are made inside the bridge namespace
and one end is moved straight into the drone's namespace, so the addresses exist only inside
these namespaces and no packet of a lab can reach or leave through the machine's own links.
Deleting the namespaces deletes the veths, the bridge and the nftables tables with them.

Faults (each in drone i's own namespace, table ``inet <prefix>``, chain ``input``):

- :meth:`NetLab.partition` drops everything arriving from the given drones,
- :meth:`NetLab.loss` drops ``numgen random mod 100 < P`` of what arrives on ``eth0``,
- :meth:`NetLab.heal` flushes the chain.

Commands run with a timeout; :meth:`NetLab.close` is idempotent, and :func:`clean_leftovers`
removes any namespace with the common prefix ``fltz`` whose owning test process is gone (a
killed run's leftovers), leaving a concurrent run's labs alone.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.procs import Proc
from tests.wait import wait_for

COMMON = "fltz"  # every lab's prefix starts with this; the leftover cleaner keys on it
SUBNET = "10.213.0"
CMD_TIMEOUT_S = 10.0


class NetError(RuntimeError):
    pass


def sh(*args: str, check: bool = True, input_: str | None = None) -> subprocess.CompletedProcess:
    r = subprocess.run(list(args), capture_output=True, text=True, timeout=CMD_TIMEOUT_S,
                       input=input_)
    if check and r.returncode != 0:
        raise NetError(f"{' '.join(args)} failed ({r.returncode}): {r.stderr.strip()}")
    return r


def list_netns() -> list[str]:
    r = sh("ip", "netns", "list", check=False)
    return [line.split()[0] for line in r.stdout.splitlines() if line.strip()]


def lab_prefix(tag: str) -> str:
    """A lab prefix that names its owner: ``fltz`` + this process's pid (6 hex digits) + tag."""
    return f"{COMMON}{os.getpid():06x}{tag}"


def _owner_alive(ns: str) -> bool:
    try:
        pid = int(ns[len(COMMON):len(COMMON) + 6], 16)
    except ValueError:
        return False
    if pid == os.getpid():
        return False  # ours, from an earlier lab of this run: leftover by definition
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_leftovers(common: str = COMMON) -> list[str]:
    """Delete every namespace named ``common...`` whose owning test process is gone (veths and
    nftables tables go with it).  Labs of another test run still going are left alone."""
    gone = []
    for ns in list_netns():
        if ns.startswith(common) and not _owner_alive(ns):
            _kill_ns_pids(ns)
            sh("ip", "netns", "del", ns, check=False)
            gone.append(ns)
    return gone


def _kill_ns_pids(ns: str) -> None:
    r = sh("ip", "netns", "pids", ns, check=False)
    for pid in r.stdout.split():
        try:
            os.kill(int(pid), 9)
        except (ProcessLookupError, ValueError):
            pass


def available() -> str | None:
    """None when namespaces and nftables work here, else why not."""
    if os.geteuid() != 0:
        return "needs root"
    for tool in ("ip", "nft"):
        if not any((Path(d) / tool).exists() for d in os.environ.get("PATH", "").split(":")
                   + ["/usr/sbin", "/sbin"]):
            return f"`{tool}` not installed"
    return None


class NetLab:
    def __init__(self, prefix: str, n: int) -> None:
        if not prefix.startswith(COMMON) or len(prefix) > 16:
            raise ValueError(f"prefix {prefix!r} must start with {COMMON!r}, at most 16 chars")
        self.prefix, self.n = prefix, n
        self.bridge_ns = f"{prefix}br"
        self.made: list[str] = []
        self.rules: dict[int, list[str]] = {}

    def ns(self, i: int) -> str:
        return f"{self.prefix}d{i}"

    def addr(self, i: int) -> str:
        return f"{SUBNET}.{i}"

    # -- life cycle -------------------------------------------------------------------------
    def open(self) -> "NetLab":
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def _open(self) -> None:
        br = self.bridge_ns
        sh("ip", "netns", "add", br)
        self.made.append(br)
        sh("ip", "-n", br, "link", "set", "lo", "up")
        sh("ip", "-n", br, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", br, "link", "set", "br0", "up")
        for i in range(1, self.n + 1):
            ns = self.ns(i)
            sh("ip", "netns", "add", ns)
            self.made.append(ns)
            sh("ip", "-n", br, "link", "add", f"v{i}", "type", "veth", "peer", "name", "eth0",
               "netns", ns)
            sh("ip", "-n", br, "link", "set", f"v{i}", "master", "br0", "up")
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "addr", "add", f"{self.addr(i)}/24", "dev", "eth0")
            sh("ip", "-n", ns, "link", "set", "eth0", "up")
            self._nft(i, f"add table inet {self.prefix}\n"
                         f"add chain inet {self.prefix} input "
                         "{ type filter hook input priority 0; policy accept; }\n")

    def close(self) -> None:
        for ns in reversed(self.made):
            _kill_ns_pids(ns)
            if ns.endswith("br"):
                continue
            sh("ip", "netns", "exec", ns, "nft", "delete", "table", "inet", self.prefix,
               check=False)
        for ns in reversed(self.made):
            sh("ip", "netns", "del", ns, check=False)
        self.made.clear()
        left = [ns for ns in list_netns() if ns.startswith(self.prefix)]
        if left:
            raise NetError(f"namespaces left after close: {left}")

    def __enter__(self) -> "NetLab":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- faults -----------------------------------------------------------------------------
    def _nft(self, i: int, script: str) -> None:
        sh("ip", "netns", "exec", self.ns(i), "nft", "-f", "-", input_=script)

    def _rule(self, i: int, rule: str) -> None:
        self._nft(i, f"add rule inet {self.prefix} input {rule}\n")
        self.rules.setdefault(i, []).append(rule)

    def partition(self, *sides: list[int]) -> None:
        """Cut the fleet into ``sides``: every drone drops what arrives from any other side."""
        for side in sides:
            others = [j for s in sides if s is not side for j in s]
            for i in side:
                if others:
                    addrs = ", ".join(self.addr(j) for j in others)
                    self._rule(i, f"ip saddr {{ {addrs} }} counter drop")

    def drop_from(self, i: int, sources: list[int]) -> None:
        """One way: drone i drops what arrives from ``sources`` (they still hear i)."""
        if sources:
            addrs = ", ".join(self.addr(j) for j in sources)
            self._rule(i, f"ip saddr {{ {addrs} }} counter drop")

    def limit_rate(self, kbit: int, drones: list[int] | None = None) -> None:
        """A bandwidth limit on what each drone sends (``tc ... tbf``: netem is not here)."""
        for i in drones or range(1, self.n + 1):
            sh("ip", "netns", "exec", self.ns(i), "tc", "qdisc", "replace", "dev", "eth0",
               "root", "tbf", "rate", f"{int(kbit)}kbit", "burst", "4kb", "latency", "200ms")

    def unlimit_rate(self, drones: list[int] | None = None) -> None:
        for i in drones or range(1, self.n + 1):
            sh("ip", "netns", "exec", self.ns(i), "tc", "qdisc", "del", "dev", "eth0", "root",
               check=False)

    def loss(self, percent: int, drones: list[int] | None = None) -> None:
        """Each drone drops ``percent`` % of the packets it receives from the others."""
        for i in drones or range(1, self.n + 1):
            self._rule(i, f'iifname "eth0" numgen random mod 100 < {int(percent)} counter drop')

    def heal(self, drones: list[int] | None = None) -> None:
        for i in drones or range(1, self.n + 1):
            self._nft(i, f"flush chain inet {self.prefix} input\n")
            self.rules.pop(i, None)

    def dropped(self, i: int) -> int:
        """Packets dropped so far by drone i's rules (from the nft counters)."""
        r = sh("ip", "netns", "exec", self.ns(i), "nft", "list", "chain", "inet", self.prefix,
               "input")
        total = 0
        for line in r.stdout.splitlines():
            if "packets" in line:
                total += int(line.split("packets", 1)[1].split()[0])
        return total

    # -- processes --------------------------------------------------------------------------
    def start(self, i: int, name: str, fleet_args: list[str], logdir: Path) -> Proc:
        """A `fleet` command inside drone i's namespace, in its own process group."""
        return NsProc(self.ns(i), name, fleet_args, logdir)


class NsProc(Proc):
    """A :class:`tests.procs.Proc` run through ``ip netns exec`` (which execs, same pid)."""

    def __init__(self, ns: str, name: str, args: list[str], logdir: Path) -> None:
        self.name = name
        self.ns = ns
        self.log_path = logdir / f"{name}.log"
        self._log = open(self.log_path, "wb")
        self.p = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, "-m",
                                   "fleet.cli_main", *args], stdout=self._log,
                                  stderr=subprocess.STDOUT, start_new_session=True)


def wait_gone(prefix: str, timeout_s: float = 5.0) -> None:
    wait_for(lambda: not any(ns.startswith(prefix) for ns in list_netns()), timeout_s,
             f"the namespaces with prefix {prefix} to be gone", every_s=0.05)
