"""The two-host drill behind test_twohost.py (issue 19, item 9). Runs inside a private namespace
(tools/netns-run), writes OUT/drill.json:

1. one host: the contact scenarios, lockstep, every process in this namespace (lo, ?ttl=0);
2. a link (hosts.Link) of robot, control and rogue PCs: multicast probes with ttl 1 and 0;
3. two hosts: the same scenarios, bridge on the robot PC, the other services and the recorder on
   the control PC, udpm ?ttl=1 over the link, one shared deployment key file;
4. the rogue: platform_collision in realtime across the two hosts while a rogue on the third PC,
   with a key file of its own, attacks from the safety's hold on (reflex_tools.rogue).

    tools/netns-run python tests/tools/twohost_drill.py OUT [--scenarios a,b] [--no-rogue]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))

from reflex_tools import analysis, auth, hosts, metrics, rogue, rtprio  # noqa: E402
from reflex_tools.logread import read_log  # noqa: E402
from reflex_tools.paths import ISOLATED_URL  # noqa: E402
from reflex_tools.scenario import CONTACT_SCENARIOS, run_scenario  # noqa: E402

PROBE = r"""
import socket, struct, sys, time
grp, port, mode = "239.255.76.68", 7668, sys.argv[1]
if mode == "recv":   # collects labels until "end" (or a deadline: on a loaded machine, be patient)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("", port))
    s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, struct.pack("4sl", socket.inet_aton(grp), socket.INADDR_ANY))
    s.settimeout(0.2)
    print("ready", flush=True)
    got, end = set(), time.monotonic() + float(sys.argv[2])
    while "end" not in got and time.monotonic() < end:
        try:
            got.add(s.recv(100).decode())
        except socket.timeout:
            pass
    print(" ".join(sorted(got - {"end"})), flush=True)
else:                # sends each label a few times with its ttl, then "end" with ttl 1
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for label in sys.argv[2:] + ["end:1"]:
        text, ttl = label.split(":")
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, int(ttl))
        for _ in range(3):
            s.sendto(text.encode(), (grp, port))
            time.sleep(0.01)
"""


def probe(link, sender, receivers):
    """Datagrams sent from `sender` with ttl 1 and 0: which labels each receiver got."""
    procs = {}
    for r in receivers:
        procs[r] = link.popen(r, [sys.executable, "-c", PROBE, "recv", "20"], stdout=subprocess.PIPE, text=True)
        assert procs[r].stdout.readline().strip() == "ready"
    link.run(sender, [sys.executable, "-c", PROBE, "send", "ttl1:1", "ttl0:0"], check=True)
    return {r: p.communicate(timeout=30)[0].split() for r, p in procs.items()}


def fingerprint(summary: dict, log_path: Path) -> dict:
    """What must be the same in a one-host and a two-host lockstep run of one seed."""
    log = read_log(str(log_path))
    sf = log.safety
    h = hashlib.sha256()
    for name in sorted(log.methods):
        h.update(name.encode() + np.ascontiguousarray(log.methods[name].wrench).tobytes())
    cmds = hashlib.sha256(np.ascontiguousarray(sf["seq"]).tobytes() + np.ascontiguousarray(sf["mode"]).tobytes()
                          + "|".join(sf["reason"]).encode()).hexdigest()
    return {
        "samples": summary["samples"],
        "contact": summary["contact"],
        "detect_s": {m: v["detect_s"] for m, v in summary["methods"].items()},
        "reaction": summary["reaction"],
        "isolation": summary["isolation"]["predicted"],
        "wrench_series_sha256": h.hexdigest(),
        "safety_series_sha256": cmds,
        "safety_answers": int(len(sf["seq"])),
    }


def key_subset(src: Path, dst: Path, sources) -> Path:
    """The lines of key file src for `sources` (what one PC needs), mode 0600."""
    lines = [l for l in src.read_text().splitlines() if l.split()[:1] and l.split()[0] in sources]
    fd = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write("\n".join(lines) + "\n")
    return dst


def run_set(out: Path, scenarios, host_map=None):
    res = {}
    for name in scenarios:
        # the comparison needs the whole record; the recorder still loses a few messages now and
        # then (issue 19, finding 8): such a run is repeated (lockstep runs are deterministic)
        incomplete = []
        for attempt in range(3):
            d = out / (name if attempt == 0 else f"{name}_again{attempt}")
            s = run_scenario(name, d, mode="lockstep", progress=False, hosts=host_map)
            counts = s["log"]["counts"]
            if not any(s["log"]["gaps"].values()) and \
                    min(counts.get(c, 0) for c in ("REFLEX_WRENCH", "REFLEX_SAFETY")) >= s["samples"]:
                break
            incomplete.append({"run": str(d), "gaps": s["log"]["gaps"], "counts": counts})
        res[name] = {"exit_status": s["run"]["exit_status"], "failure": s["run"]["failure"],
                     "incomplete_records_repeated": incomplete,
                     "exits": s["run"]["exits"], "udp_drops": s["run"]["udp_drops"],
                     "gaps": s["log"]["gaps"], "commands": {n: list(s["run"].get("hosts", {}).get(n, [])) + c   # as launched: host prefix + own argv
                                  for n, c in s["run"]["commands"].items()},
                     "auth": {svc: {k: v for k, v in st["counters"].items() if k.startswith("auth_")}
                              for svc, st in s["log"]["status"].items()},
                     "fp": fingerprint(s, d / "run.lcmlog")}
    return res


def rogue_run(out: Path, link, host_map, deploy_keys: Path, rogue_keys: Path) -> dict:
    d = out / "rogue_run"
    d.mkdir(parents=True, exist_ok=True)
    report = d / "rogue.json"
    # an attacker has a PC of its own: here it shares the CPUs, so it runs at real-time priority
    # (below the logger and the pipeline) where permitted, ahead of whatever else loads the machine
    prio = rtprio.pipeline_priority(True, "twohost_drill", out=sys.stderr)
    rt = ["chrt", "-f", "5"] if prio else []
    rp = link.popen("rogue", rt + [sys.executable, "-m", "reflex_tools.rogue", "--report", str(report),
                                   "--keys", str(rogue_keys)],
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                    env={**os.environ, "REFLEX_KEYS": "",
                         "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO / "tools"), os.environ.get("PYTHONPATH")]))})
    assert rp.stdout.readline().strip() == "rogue: listening"
    try:
        # a longer hold: the attack runs for more than a second of the safety's latched stop
        s = run_scenario("platform_collision", d, mode="realtime", sets=["duration_s=3"], progress=False,
                         hosts=host_map)
    finally:
        rp.send_signal(signal.SIGINT)
        tail = rp.communicate(timeout=20)[0]
    if not report.exists():
        raise SystemExit(f"twohost_drill: the rogue wrote no report (exit {rp.returncode}):\n{tail}")
    rep = json.loads(report.read_text())
    rep["output"] = tail
    kept = rogue.authentic_copy(d / "run.lcmlog", d / "authentic.lcmlog", deploy_keys)
    sa = analysis.analyse(str(d / "authentic.lcmlog"), scenario="platform_collision", mode="realtime")
    log = read_log(str(d / "authentic.lcmlog"))
    tr, sf = log.truth, log.safety
    r = sa["reaction"]
    res = {"rogue": rep, "run_exit": s["run"]["exit_status"], "failure": s["run"]["failure"],
           "exits": s["run"]["exits"], "authentic_log": kept, "reaction": r, "contact": sa["contact"],
           "detect_s": sa["methods"]["direct_ekf"]["detect_s"],
           "raw_log_counts": s["log"]["counts"],
           "status": {svc: st["counters"] for svc, st in sa["log"]["status"].items()},
           "status_detail": {svc: st["detail"] for svc, st in sa["log"]["status"].items()},
           "bridge_states": [list(x) for x in log.status_states.get("bridge", [])],
           "safety_states": [list(x) for x in log.status_states.get("safety", [])]}
    start_us = (rep.get("start") or {}).get("sample_utime")
    if start_us is not None and len(tr["seq"]) and len(sf["seq"]):
        speed = np.hypot(tr["xd"].reshape(-1, 3)[:, 0], tr["xd"].reshape(-1, 3)[:, 1])
        res["attack_start_s"] = start_us / 1e6
        res["end_s"] = float(tr["utime"][-1]) / 1e6
        # the robot moves only as the safety commands: after its last motion command (RETRACT,
        # RELEASE; else its first hold) it comes to rest and, under STOP / HOLD, stays at rest
        modes = sf["mode"]
        motion = np.nonzero((modes == 2) | (modes == 3))[0]
        i = int(motion[-1]) if len(motion) else int(np.argmax(modes != 0))
        res["last_motion_command"] = {"mode": int(modes[i]), "at_s": float(sf["utime"][i]) / 1e6,
                                      "modes_after": sorted({int(m) for m in modes[i + 1:]})}
        rest_us = metrics.rest_time(tr, int(sf["utime"][i]))
        res["rest_s"] = None if rest_us is None else rest_us / 1e6
        if rest_us is not None:
            after = tr["utime"] >= rest_us
            res["max_speed_after_rest_mps"] = float(speed[after].max())
            res["rest_samples_under_attack"] = int(np.sum(after & (tr["utime"] >= start_us)))
            x = tr["x"].reshape(-1, 3)[after]
            res["drift_after_rest_m"] = float(np.hypot(*(x[-1, :2] - x[0, :2])))
        after_trig = sf["utime"] >= start_us
        res["authentic_run_cmds_after_attack"] = int(np.sum(after_trig & (modes == 0)))
        res["authentic_cmds_after_attack"] = int(np.sum(after_trig))
        res["authentic_cmds_total"] = int(len(modes))
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--scenarios", default=",".join(CONTACT_SCENARIOS))
    ap.add_argument("--no-rogue", action="store_true")
    ap.add_argument("--rogue-has-deployment-keys", action="store_true",
                    help="give the rogue the deployment's key file (shows what the drill catches)")
    a = ap.parse_args(argv)
    if not hosts.private_namespace():
        raise SystemExit("twohost_drill: run inside tools/netns-run")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    scenarios = [s for s in a.scenarios.split(",") if s]
    kd = out / "keys"
    kd.mkdir(mode=0o700, exist_ok=True)
    deploy = auth.write_key_file(kd / "deploy.keys")       # the one file both PCs hold
    own = auth.write_key_file(kd / "rogue.keys")           # the rogue's: same format, other keys
    os.environ["REFLEX_KEYS"] = str(deploy)
    res = {"scenarios": scenarios, "timing_s": {}}
    t0 = time.monotonic()
    os.environ["LCM_DEFAULT_URL"] = ISOLATED_URL
    res["one_host"] = run_set(out / "one_host", scenarios)
    res["timing_s"]["one_host"] = time.monotonic() - t0
    with hosts.Link(["robot", "control", "rogue"]) as link:
        os.environ["LCM_DEFAULT_URL"] = hosts.TWO_HOST_URL
        res["topology"] = {n: {"addr": link.addr(n), "mcast_dev": link.mcast_route(n)} for n in link.names}
        res["topology"]["switch"] = {"addr": hosts.SWITCH_ADDR, "mcast_dev": link.mcast_route()}
        res["probe"] = probe(link, "robot", ["control", "rogue", "robot"])
        t1 = time.monotonic()
        before = {n: link.iface_stats(n) for n in link.names}
        # the robot PC holds only the keys it needs: its own, and the safety's to check commands
        robot_keys = key_subset(deploy, kd / "robot.keys", ("bridge", "safety"))
        host_map = link.process_map()
        host_map["bridge"] = host_map["bridge"] + ["env", f"REFLEX_KEYS={robot_keys}"]
        res["keys"] = {"deployment": str(deploy), "robot": str(robot_keys),
                       "robot_sources": sorted(auth.load_key_file(robot_keys)["keys"])}
        res["two_host"] = run_set(out / "two_host", scenarios, host_map)
        after = {n: link.iface_stats(n) for n in link.names}
        res["link_packets"] = {n: {k: after[n][k] - before[n][k] for k in after[n]} for n in link.names}
        res["timing_s"]["two_host"] = time.monotonic() - t1
        if not a.no_rogue:
            t2 = time.monotonic()
            res["rogue_run"] = rogue_run(out, link, host_map, deploy,
                                         deploy if a.rogue_has_deployment_keys else own)
            res["timing_s"]["rogue"] = time.monotonic() - t2
    res["after_close"] = {"links": subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout,
                          "mcast_dev": subprocess.run(["ip", "route", "show", "224.0.0.0/4"], capture_output=True,
                                                      text=True).stdout.strip()}
    (out / "drill.json").write_text(json.dumps(res, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
