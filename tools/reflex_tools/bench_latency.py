"""Pipeline latency benchmark (a benchmark, not a test).

Realtime mode, udpm inside a private namespace: from the bridge's publish of sample k
(joints_t.publish_mono_us) to the safety command answering k arriving back (three hops -
estimator, detector, safety - and the answer). The headline figure is the bridge's own: it times
publish -> answer handled for every sample in a fixed-bin histogram (5 us bins) and reports
p50/p99/max on its status channel (counters answer_rtt_*). A Python listener on the bus gives the
same per sample as a cross-check with --listener (it adds its own wake-ups to the bus: measured
p50 +50 us on the bridge's figure when it ran at real-time priority).
Also from the log: publish-to-publish per hop (joints -> state -> wrench -> safety).
Reports p50 / p99 / max in us over >= --seconds of samples and the share answered within 1 ms.

--hosts two runs the bridge on a "robot PC" and the other services and the logger on a "control
PC": network namespaces on one link (reflex_tools.hosts: veth pairs through a Linux bridge), udpm
?ttl=1 across it; --hosts both alternates runs of each placement (`make bench-twohost`), so that
the link's cost is read against one-host runs under the same load.

    .venv/bin/python -m reflex_tools.bench_latency [--seconds 60] [--hosts one|two|both] [--out DIR]
"""
from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import threading
import time
from pathlib import Path

from .metrics import percentiles
from .netns import in_netns, isolated_url
from . import atomic, latency_cdf, rtprio
from .paths import CH_SAFETY, REPO


class AnswerListener:
    """Receive time of every safety command (answers_seq -> CLOCK_MONOTONIC us at arrival)."""

    def __init__(self, url):
        import lcm

        self.lc = lcm.LCM(url)
        self.recv = {}
        self._stop = False
        self.lc.subscribe(CH_SAFETY, self._on)
        self.th = threading.Thread(target=self._spin, daemon=True)
        self.th.start()

    def _on(self, ch, data):
        now = time.clock_gettime_ns(time.CLOCK_MONOTONIC) // 1000
        if len(data) >= 32:
            _, _, answers = struct.unpack_from(">qqq", data, 8)
            self.recv.setdefault(answers, now)

    def _spin(self):
        while not self._stop:
            self.lc.handle_timeout(20)

    def take(self):
        r, self.recv = self.recv, {}
        return r

    def close(self):
        self._stop = True
        self.th.join(timeout=1)


PLACEMENTS = {
    "one": "one host: every process in one namespace, udpm over lo, ?ttl=0",
    "two": "two hosts: bridge on the robot PC, estimator, detector, safety and logger on the control "
           "PC (network namespaces joined by veth through a Linux bridge), udpm ?ttl=1 over the link",
}


def measure(a, placement: str, out: Path, run_index: int) -> dict:
    """One realtime run of the scenario with the given placement; its latency figures."""
    from .logread import read_log
    from .scenario import run_scenario

    from contextlib import nullcontext

    from .hosts import pipeline_link

    d = out / f"run{run_index}"
    with pipeline_link() if placement == "two" else nullcontext() as link:
        lis = AnswerListener(isolated_url()) if a.listener else None
        s = run_scenario(a.scenario, d, sets=a.set, mode="realtime", progress=False,
                         hosts=link.process_map() if link else None)
        recv = lis.take() if lis else {}
        if lis:
            lis.close()
        link_packets = {n: link.iface_stats(n) for n in link.names} if link else None
    log = read_log(str(d / "run.lcmlog"))
    jm = dict(zip(log.joints["seq"].tolist(), log.joints["mono"].tolist()))
    sm = dict(zip(log.state["seq"].tolist(), log.state["mono"].tolist()))
    wm = dict(zip(log.wrench_mono["seq"].tolist(), log.wrench_mono["mono"].tolist()))
    cm = dict(zip(log.safety["seq"].tolist(), log.safety["mono"].tolist()))
    r = {"rtt": [], "hop_js": [], "hop_sw": [], "hop_wc": [], "p2p": []}
    for k, t_recv in recv.items():
        if k in jm:
            r["rtt"].append(t_recv - jm[k])
    for k, tj in jm.items():
        if k in sm:
            r["hop_js"].append(sm[k] - tj)
        if k in sm and k in wm:
            r["hop_sw"].append(wm[k] - sm[k])
        if k in wm and k in cm:
            r["hop_wc"].append(cm[k] - wm[k])
        if k in cm:
            r["p2p"].append(cm[k] - tj)
    b = s["log"]["status"].get("bridge", {})
    bc = b.get("counters", {})
    r["bridge_rtt"] = None
    if bc.get("answer_rtt_n"):
        r["bridge_rtt"] = {"n": bc["answer_rtt_n"], "p50_us": bc["answer_rtt_p50_us"],
                           "p99_us": bc["answer_rtt_p99_us"], "max_us": bc["answer_rtt_max_us"],
                           "within_1ms": bc["answer_rtt_within_1ms"] / bc["answer_rtt_n"]}
    r["overruns"] = b.get("overruns", bc.get("overruns"))
    r["duration_s"] = s["duration_s"]
    r["link_packets"] = link_packets
    r["exit_status"] = s["run"]["exit_status"]
    # A contact-free run that stops is a false stop: a finding, not a latency figure to pool quietly.
    rx = s.get("reaction") or {}
    r["stop"] = {"trigger_s": rx.get("trigger_s"), "reason": rx.get("reason")} if rx.get("triggered") else None
    print(f"run {run_index} ({placement} host{'s' if placement == 'two' else ''}): {s['duration_s']:.1f} s sample "
          f"time, {len(jm)} joint samples, {len(cm)} answers in the log"
          + (f"; STOPPED at {r['stop']['trigger_s']} s: {r['stop']['reason']}" if r["stop"] else "; no stop"),
          flush=True)
    return r


def cdf_figure(acc: dict, path: Path, goal_us: float = 300.0) -> Path:
    """Empirical CDFs of the recorded hops and of joints publish -> safety publish (log time
    stamps), per placement, with the goal marked; written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {"p2p": "joints -> safety publish", "hop_js": "joints -> state", "hop_sw": "state -> wrench",
             "hop_wc": "wrench -> safety"}
    fig, ax = plt.subplots(figsize=(7, 4))
    for p, c in acc.items():
        for k, lab in names.items():
            x, y = latency_cdf.ecdf(c[k])
            if len(x) == 0:
                continue
            ax.plot(x, y, lw=1.8 if k == "p2p" else 1.0, label=f"{lab} ({p} host{'s' if p == 'two' else ''})")
    ax.axvline(goal_us, color="k", ls="--", lw=0.8, label=f"goal {goal_us:.0f} us (p99)")
    ax.axhline(0.99, color="grey", ls=":", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("latency [us]")
    ax.set_ylabel("fraction of samples")
    ax.set_title("pipeline latency, realtime, udpm")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower right")
    return atomic.finish_figure(fig, path, dpi=120)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench_latency", description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="sample time to pool per placement (>= 60 s)")
    ap.add_argument("--scenario", default="contact_free_rectangle")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", help="results directory (default build/bench-latency, "
                                  "build/bench-twohost with --hosts two|both)")
    ap.add_argument("--hosts", choices=["one", "two", "both"], default="one",
                    help="one: the pipeline on one host; two: bridge and the rest on two hosts joined "
                         "by a link (reflex_tools.hosts, ?ttl=1); both: alternate runs of each")
    ap.add_argument("--rt", type=int, default=None, metavar="PRIO",
                    help="SCHED_FIFO priority PRIO for the services and the listener (root or "
                         "CAP_SYS_NICE); default: REFLEX_RT_PRIORITY, else the tools' realtime default "
                         f"({rtprio.DEFAULT_PRIORITY}) where permitted; 0: normal scheduling")
    ap.add_argument("--listener", action="store_true",
                    help="also time the answers at a Python listener on the bus (a cross-check; it "
                         "loads the bus and the CPUs itself)")
    a = ap.parse_args(argv)
    if not in_netns():
        cmd = [str(REPO / "tools" / "netns-run"), sys.executable, "-m", "reflex_tools.bench_latency"] + \
              (argv if argv is not None else sys.argv[1:])
        os.execv(cmd[0], cmd)

    out = Path(a.out or (REPO / "build" / ("bench-latency" if a.hosts == "one" else "bench-twohost")))
    if a.rt is not None:
        os.environ["REFLEX_RT_PRIORITY"] = str(a.rt)
    prio = rtprio.pipeline_priority(True, "bench_latency", out=sys.stdout)
    print(f"bench_latency: pipeline scheduling: " + (f"SCHED_FIFO {prio}" if prio else "normal"), flush=True)
    if not a.set and a.scenario == "contact_free_rectangle":
        # one long run: the rectangle lapped for the whole benchmark (about 1.9 s per lap)
        a.set = [f"duration_s={a.seconds + 0.5:g}", f"trajectory.laps={int(a.seconds / 1.8) + 1}"]
    placements = ["one", "two"] if a.hosts == "both" else [a.hosts]
    acc = {p: {"rtt": [], "hop_js": [], "hop_sw": [], "hop_wc": [], "p2p": [], "bridge_rtt": [],
               "overruns": [], "total_s": 0.0, "runs": 0, "link_packets": [], "stops": []} for p in placements}
    i = 0
    t0 = time.monotonic()
    # runs of the placements alternate, so that both see the machine's load alike
    while any(acc[p]["total_s"] < a.seconds for p in placements):
        for p in placements:
            if acc[p]["total_s"] >= a.seconds:
                continue
            r = measure(a, p, out, i)
            i += 1
            c = acc[p]
            for k in ("rtt", "hop_js", "hop_sw", "hop_wc", "p2p"):
                c[k] += r[k]
            if r["bridge_rtt"]:
                c["bridge_rtt"].append(r["bridge_rtt"])
            c["overruns"].append(r["overruns"])
            if r["stop"]:
                c["stops"].append(dict(r["stop"], run=i - 1))
            c["total_s"] += r["duration_s"]
            c["runs"] += 1
            if r["link_packets"]:
                c["link_packets"].append(r["link_packets"])
    res = {"wall_s": time.monotonic() - t0, "goal_p99_us": 300.0, "rt_priority": prio,
           "loadavg_at_end": open("/proc/loadavg").read().split()[:3], "placements": {}}
    for p in placements:
        c = acc[p]
        bridge_rtt = c["bridge_rtt"]
        worst = max(bridge_rtt, key=lambda v: v["p99_us"]) if bridge_rtt else None
        res["placements"][p] = {
            "topology": PLACEMENTS[p], "sample_time_s": c["total_s"], "runs": c["runs"],
            # per run (the bridge keeps a histogram per run); the goal is judged on the worst run
            "bridge_publish_to_answer_us": bridge_rtt,
            "listener_publish_to_answer_arrival_us": percentiles(c["rtt"]),
            "publish_to_safety_publish_us": percentiles(c["p2p"]),
            "hop_joints_to_state_us": percentiles(c["hop_js"]),
            "hop_state_to_wrench_us": percentiles(c["hop_sw"]),
            "hop_wrench_to_safety_us": percentiles(c["hop_wc"]),
            "overruns": c["overruns"], "link_packets": c["link_packets"] or None,
            "stops": c["stops"],
            "meets_goal": bool(worst and worst["p99_us"] <= 300.0),
        }
    out.mkdir(parents=True, exist_ok=True)
    (out / "latency.json").write_text(json.dumps(res, indent=2) + "\n")
    try:
        cdf = cdf_figure(acc, out / "latency_cdf.png")
    except Exception as e:  # a figure must never lose the numbers
        cdf = None
        print(f"bench_latency: the CDF figure failed: {e}", flush=True)
    for p in placements:
        v0 = res["placements"][p]
        print(f"pipeline latency over {v0['sample_time_s']:.1f} s of samples, realtime, udpm, isolated; "
              f"{v0['topology']}:")
        for j, v in enumerate(v0["bridge_publish_to_answer_us"]):
            print(f"  {'bridge_publish_to_answer_us run ' + str(j):<32} p50 {v['p50_us']:8.0f}  p99 {v['p99_us']:8.0f}  "
                  f"max {v['max_us']:8.0f} us  within 1 ms {100 * v['within_1ms']:.2f} %  (bridge's own clock, "
                  f"{v['n']} answers)")
        for k in ("listener_publish_to_answer_arrival_us", "publish_to_safety_publish_us", "hop_joints_to_state_us",
                  "hop_state_to_wrench_us", "hop_wrench_to_safety_us"):
            v = v0[k]
            if v:
                print(f"  {k:<32} p50 {v['p50_us']:8.0f}  p99 {v['p99_us']:8.0f}  max {v['max_us']:8.0f} us  "
                      f"within 1 ms {100 * v['within_1ms']:.2f} %")
        print(f"  overruns (bridge, per run): {v0['overruns']}")
        print(f"  stops (false: the run is contact-free): {len(v0['stops'])} in {v0['runs']} run(s)"
              + "".join(f"; run {x['run']} at {x['trigger_s']} s: {x['reason']}" for x in v0["stops"]))
        print(f"  goal p99 <= 300 us (bridge's own round trip, worst run): "
              f"{'met' if v0['meets_goal'] else 'NOT met'}")
    print(f"load average at the end {res['loadavg_at_end']}; results {out / 'latency.json'}"
          + (f", figure {cdf}" if cdf else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
