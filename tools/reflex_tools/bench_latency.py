"""Pipeline latency benchmark (issue 6, section 8; a benchmark, not a test).

Realtime mode, udpm inside a private namespace: from the bridge's publish of sample k
(joints_t.publish_mono_us) to the safety command answering k arriving back (three hops -
estimator, detector, safety - and the answer). The headline figure is the bridge's own: it times
publish -> answer handled for every sample in a fixed-bin histogram (5 us bins) and reports
p50/p99/max on its status channel (counters answer_rtt_*). A Python listener on the bus gives the
same per sample as a cross-check with --listener (it adds its own wake-ups to the bus: measured
p50 +50 us on the bridge's figure when it ran at real-time priority).
Also from the log: publish-to-publish per hop (joints -> state -> wrench -> safety).
Reports p50 / p99 / max in us over >= --seconds of samples and the share answered within 1 ms.

    .venv/bin/python -m reflex_tools.bench_latency [--seconds 60] [--out DIR]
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

from .analysis import percentiles
from .netns import in_netns, isolated_url
from . import rtprio
from .paths import REPO


class AnswerListener:
    """Receive time of every safety command (answers_seq -> CLOCK_MONOTONIC us at arrival)."""

    def __init__(self, url):
        import lcm

        self.lc = lcm.LCM(url)
        self.recv = {}
        self._stop = False
        self.lc.subscribe("REFLEX_SAFETY", self._on)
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench_latency", description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="sample time to pool (>= 60 s)")
    ap.add_argument("--scenario", default="contact_free_rectangle")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default=str(REPO / "build" / "bench-latency"))
    ap.add_argument("--rt", type=int, default=None, metavar="PRIO",
                    help="SCHED_FIFO priority PRIO for the services and the listener (chrt; root or "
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
    from .logread import read_log
    from .scenario import run_scenario

    out = Path(a.out)
    url = isolated_url()
    if a.rt is not None:
        os.environ["REFLEX_RT_PRIORITY"] = str(a.rt)
    prio = rtprio.pipeline_priority(True, "bench_latency", out=sys.stdout)
    print(f"bench_latency: pipeline scheduling: " + (f"SCHED_FIFO {prio}" if prio else "normal"), flush=True)
    if not a.set and a.scenario == "contact_free_rectangle":
        # one long run: the rectangle lapped for the whole benchmark (about 1.9 s per lap)
        a.set = [f"duration_s={a.seconds + 0.5:g}", f"trajectory.laps={int(a.seconds / 1.8) + 1}"]
    rtt, hop_js, hop_sw, hop_wc, p2p = [], [], [], [], []
    bridge_rtt = []
    overruns = []
    total_s = 0.0
    i = 0
    t0 = time.monotonic()
    while total_s < a.seconds:
        d = out / f"run{i}"
        lis = AnswerListener(url) if a.listener else None
        s = run_scenario(a.scenario, d, sets=a.set, mode="realtime", progress=False)
        recv = lis.take() if lis else {}
        if lis:
            lis.close()
        log = read_log(str(d / "run.lcmlog"))
        jm = dict(zip(log.joints["seq"].tolist(), log.joints["mono"].tolist()))
        sm = dict(zip(log.state["seq"].tolist(), log.state["mono"].tolist()))
        wm = dict(zip(log.wrench_mono["seq"].tolist(), log.wrench_mono["mono"].tolist()))
        cm = dict(zip(log.safety["seq"].tolist(), log.safety["mono"].tolist()))
        for k, t_recv in recv.items():
            if k in jm:
                rtt.append(t_recv - jm[k])
        for k, tj in jm.items():
            if k in sm:
                hop_js.append(sm[k] - tj)
            if k in sm and k in wm:
                hop_sw.append(wm[k] - sm[k])
            if k in wm and k in cm:
                hop_wc.append(cm[k] - wm[k])
            if k in cm:
                p2p.append(cm[k] - tj)
        total_s += s["duration_s"]
        b = s["log"]["status"].get("bridge", {})
        overruns.append(b.get("overruns", b.get("counters", {}).get("overruns")))
        bc = b.get("counters", {})
        if bc.get("answer_rtt_n"):
            bridge_rtt.append({"n": bc["answer_rtt_n"], "p50_us": bc["answer_rtt_p50_us"],
                               "p99_us": bc["answer_rtt_p99_us"], "max_us": bc["answer_rtt_max_us"],
                               "within_1ms": bc["answer_rtt_within_1ms"] / bc["answer_rtt_n"]})
        print(f"run {i}: {s['duration_s']:.1f} s sample time, {len(jm)} joint samples, "
              f"{len(cm)} answers in the log", flush=True)
        i += 1
    res = {
        "sample_time_s": total_s, "runs": i, "wall_s": time.monotonic() - t0,
        # per run (the bridge keeps a histogram per run); the goal is judged on the worst run
        "bridge_publish_to_answer_us": bridge_rtt,
        "listener_publish_to_answer_arrival_us": percentiles(rtt),
        "publish_to_safety_publish_us": percentiles(p2p),
        "hop_joints_to_state_us": percentiles(hop_js),
        "hop_state_to_wrench_us": percentiles(hop_sw),
        "hop_wrench_to_safety_us": percentiles(hop_wc),
        "goal_p99_us": 300.0, "rt_priority": prio,
        "loadavg_at_end": open("/proc/loadavg").read().split()[:3],
    }
    r = res["listener_publish_to_answer_arrival_us"]
    worst = max(bridge_rtt, key=lambda v: v["p99_us"]) if bridge_rtt else None
    res["overruns"] = overruns
    res["meets_goal"] = bool(worst and worst["p99_us"] <= 300.0)
    out.mkdir(parents=True, exist_ok=True)
    (out / "latency.json").write_text(json.dumps(res, indent=2) + "\n")
    print(f"pipeline latency over {total_s:.1f} s of samples, realtime, udpm, isolated:")
    for j, v in enumerate(bridge_rtt):
        print(f"  {'bridge_publish_to_answer_us run ' + str(j):<32} p50 {v['p50_us']:8.0f}  p99 {v['p99_us']:8.0f}  "
              f"max {v['max_us']:8.0f} us  within 1 ms {100 * v['within_1ms']:.2f} %  (bridge's own clock, "
              f"{v['n']} answers)")
    for k in ("listener_publish_to_answer_arrival_us", "publish_to_safety_publish_us", "hop_joints_to_state_us",
              "hop_state_to_wrench_us", "hop_wrench_to_safety_us"):
        v = res[k]
        if v:
            print(f"  {k:<32} p50 {v['p50_us']:8.0f}  p99 {v['p99_us']:8.0f}  max {v['max_us']:8.0f} us  "
                  f"within 1 ms {100 * v['within_1ms']:.2f} %")
    print(f"overruns (bridge, per run): {overruns}; load average at the end {res['loadavg_at_end']}")
    print(f"goal p99 <= 300 us (bridge's own round trip, worst run): "
          f"{'met' if res['meets_goal'] else 'NOT met'}; results {out / 'latency.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
