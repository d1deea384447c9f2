"""Two field networks joined by zenoh routers, each node in its own network namespace.

Layout (``prefix`` from :func:`tests.faults.netns.lab_prefix`)::

    site a: <prefix>A holds bridge br0; drones 1..k on 10.214.1.<i>, router <prefix>ra on
            10.214.1.254, the ground station <prefix>g on 10.214.1.100
    site b: <prefix>B holds bridge br0; drones k+1..2k on 10.214.2.<i>, router <prefix>rb on
            10.214.2.254
    the router link: a veth pair straight between <prefix>ra (10.214.9.1) and <prefix>rb
            (10.214.9.2); nothing routes IP between the sites, so every message from one
            site to the other goes through the two zenoh routers

:meth:`SiteLab.cut` drops everything each router receives from the other (nftables on the
receiving side, as in netns.py), :meth:`SiteLab.heal` flushes it.  Nothing is made in the root
namespace; :meth:`SiteLab.close` removes it all (the session fixture's leftover cleaner knows
the ``fltz`` prefix).
"""

from __future__ import annotations

from pathlib import Path

from tests.faults.netns import COMMON, NetError, NsProc, _kill_ns_pids, list_netns, sh

NET = {"a": "10.214.1", "b": "10.214.2"}
LINK = {"a": "10.214.9.1", "b": "10.214.9.2"}
GCS_HOST = 100
ROUTER_HOST = 254


class SiteLab:
    def __init__(self, prefix: str, per_site: int) -> None:
        if not prefix.startswith(COMMON) or len(prefix) > 13:
            raise ValueError(f"prefix {prefix!r} must start with {COMMON!r}, at most 13 chars")
        self.prefix, self.k = prefix, per_site
        self.made: list[str] = []

    # -- names and addresses ------------------------------------------------------------------
    def site_of(self, uav: int) -> str:
        return "a" if uav <= self.k else "b"

    def drone_ns(self, uav: int) -> str:
        return f"{self.prefix}d{uav}"

    def router_ns(self, site: str) -> str:
        return f"{self.prefix}r{site}"

    def gcs_ns(self) -> str:
        return f"{self.prefix}g"

    def drone_addr(self, uav: int) -> str:
        return f"{NET[self.site_of(uav)]}.{uav}"

    def router_addr(self, site: str) -> str:
        return f"{NET[site]}.{ROUTER_HOST}"

    # -- life cycle -------------------------------------------------------------------------
    def open(self) -> "SiteLab":
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def _ns(self, name: str) -> str:
        sh("ip", "netns", "add", name)
        self.made.append(name)
        sh("ip", "-n", name, "link", "set", "lo", "up")
        return name

    def _attach(self, br: str, port: str, ns: str, addr: str) -> None:
        """A veth from bridge namespace ``br`` (end ``port``) to ``ns`` (end eth0 = addr)."""
        sh("ip", "-n", br, "link", "add", port, "type", "veth", "peer", "name", "eth0",
           "netns", ns)
        sh("ip", "-n", br, "link", "set", port, "master", "br0", "up")
        sh("ip", "-n", ns, "addr", "add", f"{addr}/24", "dev", "eth0")
        sh("ip", "-n", ns, "link", "set", "eth0", "up")

    def _open(self) -> None:
        for site in ("a", "b"):
            br = self._ns(f"{self.prefix}{site.upper()}")
            sh("ip", "-n", br, "link", "add", "br0", "type", "bridge")
            sh("ip", "-n", br, "link", "set", "br0", "up")
            r = self._ns(self.router_ns(site))
            self._attach(br, "vr", r, self.router_addr(site))
            sh("ip", "netns", "exec", r, "nft", "-f", "-", input_=(
                f"add table inet {self.prefix}\nadd chain inet {self.prefix} input "
                "{ type filter hook input priority 0; policy accept; }\n"))
        ra, rb = self.router_ns("a"), self.router_ns("b")
        sh("ip", "-n", ra, "link", "add", "bb0", "type", "veth", "peer", "name", "bb0",
           "netns", rb)
        for site, ns in (("a", ra), ("b", rb)):
            sh("ip", "-n", ns, "addr", "add", f"{LINK[site]}/30", "dev", "bb0")
            sh("ip", "-n", ns, "link", "set", "bb0", "up")
        for uav in range(1, 2 * self.k + 1):
            br = f"{self.prefix}{self.site_of(uav).upper()}"
            self._attach(br, f"v{uav}", self._ns(self.drone_ns(uav)), self.drone_addr(uav))
        self._attach(f"{self.prefix}A", "vg", self._ns(self.gcs_ns()), f"{NET['a']}.{GCS_HOST}")

    def close(self) -> None:
        for ns in reversed(self.made):
            _kill_ns_pids(ns)
        for ns in reversed(self.made):
            sh("ip", "netns", "del", ns, check=False)
        self.made.clear()
        left = [ns for ns in list_netns() if ns.startswith(self.prefix)]
        if left:
            raise NetError(f"namespaces left after close: {left}")

    # -- the router link ----------------------------------------------------------------------
    def cut(self) -> None:
        for site, other in (("a", "b"), ("b", "a")):
            sh("ip", "netns", "exec", self.router_ns(site), "nft", "-f", "-", input_=(
                f"add rule inet {self.prefix} input ip saddr {LINK[other]} counter drop\n"))

    def heal(self) -> None:
        for site in ("a", "b"):
            sh("ip", "netns", "exec", self.router_ns(site), "nft", "-f", "-",
               input_=f"flush chain inet {self.prefix} input\n")

    def dropped(self, site: str) -> int:
        r = sh("ip", "netns", "exec", self.router_ns(site), "nft", "list", "chain", "inet",
               self.prefix, "input")
        return sum(int(line.split("packets", 1)[1].split()[0])
                   for line in r.stdout.splitlines() if "packets" in line)

    # -- processes --------------------------------------------------------------------------
    def start(self, ns: str, name: str, fleet_args: list[str], logdir: Path) -> NsProc:
        return NsProc(ns, name, fleet_args, logdir)


def two_site_fleet(lab: SiteLab, tmp: Path, fleet: str = "two", remote_state_hz: float = 2.0,
                   **overrides: object):
    """The fleet file of ``lab``: drones as clients of their site's router, the routers linked
    (rb connects to ra over the router link) and passing the far site's states at
    ``remote_state_hz`` (their telemetry at a quarter of it), the ground station a client of
    ra."""
    import msgspec

    from fleet import config

    port = 7447
    cfg = config.local_fleet(2 * lab.k, port, fleet=fleet, sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(u, listen=[], connect=[], site=lab.site_of(u.id))
            for u in cfg.uav]
    sites = [config.Site(name=s, connect=[f"tcp/{lab.router_addr(s)}:{port}"]) for s in "ab"]
    routers = [
        config.Router(name="ra", listen=[f"tcp/{lab.router_addr('a')}:{port}",
                                         f"tcp/{LINK['a']}:{port}"],
                      remote_state_hz=remote_state_hz, remote_telemetry_hz=remote_state_hz / 4),
        config.Router(name="rb", listen=[f"tcp/{lab.router_addr('b')}:{port}"],
                      connect=[f"tcp/{LINK['a']}:{port}"], remote_state_hz=remote_state_hz,
                      remote_telemetry_hz=remote_state_hz / 4),
    ]
    cfg = msgspec.structs.replace(cfg, uav=uavs, site=sites, router=routers,
                                  gcs=config.Gcs(site="a"), **overrides)
    path = tmp / f"{fleet}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path
