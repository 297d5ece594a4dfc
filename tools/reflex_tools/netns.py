"""Private network namespaces for local runs (design.md "Transport"): a simulated robot never shares
a network with a real one, and runs side by side cannot disturb each other.

`unshare --net` as root, `unshare --user --map-root-user --net` otherwise (tools/netns-run does it),
then lo up with multicast and the route 224.0.0.0/4 dev lo inside.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from .paths import ISOLATED_URL, REPO

NETNS_RUN = REPO / "tools" / "netns-run"


def in_netns() -> bool:
    return os.environ.get("REFLEX_IN_NETNS") == "1"


def netns_cmd(cmd: list[str]) -> list[str]:
    """The command line that runs cmd inside a fresh private namespace."""
    return [str(NETNS_RUN)] + list(cmd)


def reexec_isolated(argv: list[str] | None = None):
    """Re-executes this `reflex` invocation inside a private namespace (does not return)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    cmd = netns_cmd([sys.executable, "-m", "reflex_tools.cli"] + argv)
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)   # the namespace's own URL, never the host's
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(cmd[0], cmd, env)


def nsenter_prefix(pid: int) -> list[str]:
    """Prefix that runs a command in the network namespace of process `pid` (a run's supervisor)."""
    if os.geteuid() == 0:
        return ["nsenter", f"--net=/proc/{pid}/ns/net", "--"]
    return ["nsenter", "--target", str(pid), "--user", "--net", "--preserve-credentials", "--"]


def multicast_route_ok() -> tuple[bool, str]:
    """Whether udpm can work in this namespace: a route for 224.0.0.0/4 (or a default route) and a
    multicast-capable interface for it."""
    try:
        out = subprocess.run(["ip", "route", "get", "239.255.76.67"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired) as e:
        return False, f"cannot run 'ip route get': {e}"
    if out.returncode != 0:
        return False, out.stderr.strip() or "no route to 239.255.76.67"
    dev = None
    parts = out.stdout.split()
    if "dev" in parts:
        dev = parts[parts.index("dev") + 1]
    if dev:
        link = subprocess.run(["ip", "-o", "link", "show", "dev", dev], capture_output=True, text=True)
        if "MULTICAST" not in link.stdout or "UP" not in link.stdout.split(">")[0]:
            return False, f"route to 239.255.76.67 goes via {dev}, which is down or lacks MULTICAST"
    return True, out.stdout.strip()


MULTICAST_HELP = """LCM udpm needs a multicast route. On a single host (all services on this PC):
    sudo ip link set lo multicast on
    sudo ip route add 224.0.0.0/4 dev lo
and use the URL udpm://239.255.76.67:7667?ttl=0. Across a lab network, route 224.0.0.0/4 via the
robot network's interface instead (sudo ip route add 224.0.0.0/4 dev eth0) and use ?ttl=1.
Or run everything isolated on this machine: reflex up --isolate"""


def isolated_url() -> str:
    return os.environ.get("LCM_DEFAULT_URL", ISOLATED_URL) if in_netns() else ISOLATED_URL


def write_pidfile(path: Path):
    """Lets `reflex spy --attach RUN` enter this run's namespace."""
    path.write_text(f"{os.getpid()}\n")
