"""Simulated hosts on one Ethernet segment, for running the pipeline across "PCs" on one machine
(docs/security.md, "Two hosts").

Each host is a network namespace of its own (a holder process made with `unshare --net`), joined to
a Linux bridge (the switch, multicast snooping off: every port sees every datagram, as on a dumb
switch) in the current namespace by a veth pair. A host has lo and eth0 with 10.19.0.<i+1>/24 and
the multicast route 224.0.0.0/4 via eth0, so LCM udpm with `?ttl=1` crosses the link and `?ttl=0`
stays on the host. The current namespace (the switch) gets 10.19.0.254 on the bridge and its own
multicast route via the bridge, so a supervisor there (the launcher's StatusWatch, a fault plan)
sees the traffic of every host.

Only inside a private namespace (tools/netns-run, `reflex ... --isolate`): the link is refused in
the machine's own namespace. Works as root (net namespaces) and as an ordinary user inside the
user+net namespace netns-run makes (nested `unshare --net` and `nsenter --net` need only the
capabilities of that user namespace).

    with Link(["robot", "control", "rogue"]) as link:
        subprocess.run(link.prefix("robot") + ["ip", "addr"])
"""
from __future__ import annotations

import os
import subprocess
import time
from contextlib import contextmanager

from .netns import in_netns

SUBNET = "10.19.0"
SWITCH_ADDR = f"{SUBNET}.254"
BRIDGE = "rxbr0"
TWO_HOST_URL = "udpm://239.255.76.67:7667?ttl=1"
MCAST_PROBE = "239.255.76.67"
# Where the scenario runner's processes go for a two-host run: the robot PC runs the bridge (the
# simulated robot, later the hardware driver), the control PC the rest and the recorder.
ROBOT_PROCS = ("bridge",)
CONTROL_PROCS = ("estimator", "detector", "safety", "logger", "spy")


class HostsError(RuntimeError):
    pass


def _ns_inode(pid="self") -> int | None:
    try:
        return os.stat(f"/proc/{pid}/ns/net").st_ino
    except OSError:
        return None


def private_namespace() -> bool:
    """True inside a private network namespace made by the tools, never in the machine's own."""
    if not in_netns():
        return False
    init = _ns_inode(1)   # unreadable without privileges: then the tools' marker decides
    return init is None or init != _ns_inode()


def _ip(*args, ns: list[str] | None = None, check=True) -> str:
    cmd = (ns or []) + ["ip", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=10)
    if check and r.returncode != 0:
        raise HostsError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr.strip()}")
    return r.stdout


class Link:
    """N hosts on one link (see the module text). Use as a context manager, or call close()."""

    def __init__(self, names, subnet: str = SUBNET):
        names = list(names)
        if not names or len(set(names)) != len(names):
            raise HostsError(f"hosts: expected distinct host names, got {names}")
        if len(names) > 250:
            raise HostsError(f"hosts: at most 250 hosts on one link, got {len(names)}")
        if not private_namespace():
            raise HostsError("hosts: refusing to build a link in the machine's own network namespace: "
                             "run inside tools/netns-run (or a reflex command with --isolate)")
        self.subnet = subnet
        self.names = names
        self.holders: dict[str, subprocess.Popen] = {}
        self._old_route = None
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    # set-up ------------------------------------------------------------------------------------
    def _build(self):
        self._old_route = _ip("route", "show", "224.0.0.0/4").strip()
        _ip("link", "add", BRIDGE, "type", "bridge", "mcast_snooping", "0")
        _ip("addr", "add", f"{SWITCH_ADDR}/24", "dev", BRIDGE)
        _ip("link", "set", BRIDGE, "up")
        me = _ns_inode()
        for n in self.names:
            # a holder dies with the process that made it, also when that one is SIGKILLed
            self.holders[n] = subprocess.Popen(["setpriv", "--pdeathsig", "KILL", "--", "unshare", "--net", "--",
                                                "sleep", "infinity"], stdin=subprocess.DEVNULL)
        for n, p in self.holders.items():   # unshare has switched when the inode differs from ours
            end = time.monotonic() + 5
            while _ns_inode(p.pid) in (None, me):
                if p.poll() is not None or time.monotonic() > end:
                    raise HostsError(f"hosts: {n}: 'unshare --net' did not make a namespace "
                                     f"(exit {p.poll()})")
                time.sleep(0.005)
        for i, n in enumerate(self.names):
            port = f"rx{i}"
            ns = self.prefix(n)
            _ip("link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", str(self.holders[n].pid))
            _ip("link", "set", port, "master", BRIDGE, "up")
            _ip("link", "set", "lo", "up", ns=ns)
            _ip("addr", "add", f"{self.addr(n)}/24", "dev", "eth0", ns=ns)
            _ip("link", "set", "eth0", "multicast", "on", "up", ns=ns)
            _ip("route", "add", "224.0.0.0/4", "dev", "eth0", ns=ns)
        _ip("route", "replace", "224.0.0.0/4", "dev", BRIDGE)
        self._wait_carrier()

    def _wait_carrier(self, timeout_s: float = 5.0):
        """A veth port forwards once both of its ends are up (the bridge runs no STP)."""
        end = time.monotonic() + timeout_s
        while True:
            ports = [_ip("-d", "-o", "link", "show", f"rx{i}") for i in range(len(self.names))]
            if all("LOWER_UP" in p and "state forwarding" in p for p in ports):
                return
            if time.monotonic() > end:
                raise HostsError(f"hosts: link not up within {timeout_s:g} s: " + " | ".join(p.strip() for p in ports))
            time.sleep(0.02)

    # use ---------------------------------------------------------------------------------------
    def addr(self, name: str) -> str:
        return f"{self.subnet}.{self.names.index(name) + 1}"

    def pid(self, name: str) -> int:
        if name not in self.holders:
            raise HostsError(f"hosts: no host {name!r} (have {', '.join(self.names)})")
        return self.holders[name].pid

    def prefix(self, name: str) -> list[str]:
        """Command prefix that runs a command on host `name` (its network namespace)."""
        return ["nsenter", f"--net=/proc/{self.pid(name)}/ns/net", "--"]

    def run(self, name: str, cmd: list[str], **kw) -> subprocess.CompletedProcess:
        return subprocess.run(self.prefix(name) + list(cmd), **kw)

    def popen(self, name: str, cmd: list[str], **kw) -> subprocess.Popen:
        return subprocess.Popen(self.prefix(name) + list(cmd), **kw)

    def iface_stats(self, name: str) -> dict:
        """Packet and byte counters of the host's eth0 (what crossed the link), over netlink: /sys
        shows the namespace that mounted it, not the host's."""
        import json

        link = json.loads(_ip("-j", "-s", "link", "show", "dev", "eth0", ns=self.prefix(name)))[0]
        st = link["stats64"]
        return {f"{d}_{k}": int(st[d][k]) for d in ("rx", "tx") for k in ("packets", "bytes", "dropped")}

    def mcast_route(self, name: str | None = None) -> str:
        """The interface multicast goes out on, on host `name` (None: the switch namespace)."""
        out = _ip("route", "get", MCAST_PROBE, ns=self.prefix(name) if name else None).split()
        return out[out.index("dev") + 1] if "dev" in out else ""

    def process_map(self, robot: str = "robot", control: str = "control") -> dict[str, list[str]]:
        """Command prefix per scenario-runner process (scenario.run_scenario(hosts=...)): the bridge
        on `robot`, the estimator, detector, safety, recorder and spy on `control`."""
        return {**{p: self.prefix(robot) for p in ROBOT_PROCS}, **{p: self.prefix(control) for p in CONTROL_PROCS}}

    # tear-down ---------------------------------------------------------------------------------
    def close(self):
        """Ends the holders (their namespaces and veth ends go with the last process in them),
        removes the bridge and puts the switch namespace's multicast route back."""
        for p in self.holders.values():
            if p.poll() is None:
                p.kill()
            p.wait()
        self.holders = {}
        _ip("link", "del", BRIDGE, check=False)
        for i in range(len(self.names)):
            _ip("link", "del", f"rx{i}", check=False)
        if self._old_route is not None:   # only once the build had saved it
            _ip("route", "del", "224.0.0.0/4", check=False)
            if self._old_route:
                _ip("route", "add", *self._old_route.split(), check=False)
        self._old_route = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


@contextmanager
def pipeline_link(names=("robot", "control")):
    """A link of `names` (the first two: robot and control PC) with LCM_DEFAULT_URL at ?ttl=1 while
    it lasts, for scenario.run_scenario(..., hosts=link.process_map())."""
    old = os.environ.get("LCM_DEFAULT_URL")
    with Link(names) as link:
        os.environ["LCM_DEFAULT_URL"] = TWO_HOST_URL
        try:
            yield link
        finally:
            if old is None:
                os.environ.pop("LCM_DEFAULT_URL", None)
            else:
                os.environ["LCM_DEFAULT_URL"] = old
