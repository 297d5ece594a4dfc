"""Recording benchmark (a benchmark, not a test): realtime runs of the whole
pipeline over udpm in a private namespace, each log checked against every publisher's seq
(recordcheck): recorded / expected per channel and per service's status, the recorder's kernel
drops. Optionally the recorder is stalled (SIGSTOP ... SIGCONT) now and then, as a host pause or
a slow disk would; REFLEX_RECORDER=lcm-logger (or --recorder) measures lcm-logger instead.

    .venv/bin/python -m reflex_tools.bench_record [--seconds 60] [--runs 2] [--stall-ms MS]
    make bench-record
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from .netns import in_netns
from .paths import REPO


class Staller:
    """SIGSTOPs the recorder for `ms` every `every_s` seconds of wall time, from `first_s` after
    it started, while it runs."""

    def __init__(self, ms: float, every_s: float, first_s: float = 2.0, limit_s: float | None = None):
        self.ms, self.every_s, self.first_s, self.limit_s = ms, every_s, first_s, limit_s
        self.count = 0
        self._stop = threading.Event()
        self.thread = None

    def on_start(self, spec, popen):
        if spec.name != "logger" or self.ms <= 0:
            return
        self.thread = threading.Thread(target=self._run, args=(popen,), daemon=True)
        self.thread.start()

    def _run(self, p):
        t0 = time.monotonic()
        if self._stop.wait(self.first_s):
            return
        while p.poll() is None and not self._stop.is_set():
            if self.limit_s is not None and time.monotonic() - t0 > self.limit_s:
                return
            try:
                os.kill(p.pid, signal.SIGSTOP)
                time.sleep(self.ms / 1000.0)
            finally:
                os.kill(p.pid, signal.SIGCONT)
            self.count += 1
            if self._stop.wait(self.every_s):
                return

    def close(self):
        self._stop.set()
        if self.thread:
            self.thread.join(timeout=5)


class ProcUsage:
    """CPU time and wake-ups (voluntary context switches) of the recorder, all its threads, read
    from /proc while it runs (the last reading before it exits): the same figure for reflex-record
    and lcm-logger."""

    def __init__(self):
        self.cpu_s, self.wakeups, self.threads = 0.0, 0, 0
        self._stop = threading.Event()
        self.thread = None

    def on_start(self, spec, popen):
        if spec.name == "logger":
            self.thread = threading.Thread(target=self._run, args=(popen.pid,), daemon=True)
            self.thread.start()

    def _read(self, pid):
        hz = os.sysconf("SC_CLK_TCK")
        cpu, wake, n = 0, 0, 0
        for t in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{t}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            cpu += int(fields[11]) + int(fields[12])          # utime, stime
            with open(f"/proc/{pid}/task/{t}/status") as f:
                for line in f:
                    if line.startswith("voluntary_ctxt_switches"):
                        wake += int(line.split()[1])
            n += 1
        return cpu / hz, wake, n

    def _run(self, pid):
        while not self._stop.wait(0.2):
            try:
                self.cpu_s, self.wakeups, self.threads = self._read(pid)
            except (OSError, ValueError, IndexError):
                return

    def close(self):
        self._stop.set()
        if self.thread:
            self.thread.join(timeout=2)


def run_once(out: Path, seconds: float, stall_ms: float = 0.0, stall_every_s: float = 1.0,
             scenario: str = "contact_free_rectangle") -> dict:
    """One realtime run of `seconds` sample time; its summary's "record" plus the stalls made."""
    from .scenario import run_scenario

    sets = [f"duration_s={seconds:g}", f"trajectory.laps={int(seconds / 1.8) + 1}"] \
        if scenario == "contact_free_rectangle" else [f"duration_s={seconds:g}"]
    # stalls stop a second before the end: the recorder's last act is draining the socket
    st = Staller(stall_ms, stall_every_s, limit_s=seconds - 1.0)
    use = ProcUsage()

    def on_start(spec, popen):
        st.on_start(spec, popen)
        use.on_start(spec, popen)

    try:
        s = run_scenario(scenario, out, sets=sets, mode="realtime", progress=False, on_start=on_start)
    finally:
        st.close()
        use.close()
    rec = s["record"]
    rec["recorder_usage"] = {"cpu_s": use.cpu_s, "wakeups": use.wakeups, "threads": use.threads}
    rec["stalls"] = {"count": st.count, "ms": stall_ms}
    rec["exit_status"] = s["run"]["exit_status"]
    rec["samples"] = s.get("samples")
    rec["udp_drops"] = s["run"].get("udp_drops")
    bc = s.get("log", {}).get("status", {}).get("bridge", {}).get("counters", {})
    rec["answer_rtt_us"] = {k: bc.get(f"answer_rtt_{k}_us") for k in ("p50", "p99", "max")}
    return rec


def format_run(i: int, rec: dict) -> str:
    from .recordcheck import format_table

    r = rec.get("recorder", {})
    head = (f"run {i}: {rec.get('samples')} samples, stalls {rec['stalls']['count']} x "
            f"{rec['stalls']['ms']:g} ms, recorder {r.get('name', 'reflex-record')}"
            + (f", kernel drops {r['kernel_drops']}, receive buffer {r['rcvbuf_bytes']} bytes, "
               f"largest batch {r['max_batch']}, drain {r.get('drain_ms')} ms" if "kernel_drops" in r else "")
            + f", load {open('/proc/loadavg').read().split()[0]}\n"
            f"  recorder cpu {rec['recorder_usage']['cpu_s']:.2f} s, {rec['recorder_usage']['wakeups']} wake-ups "
            f"({rec['recorder_usage']['threads']} threads)\n"
            f"  bridge publish -> answer p50 {rec['answer_rtt_us']['p50']} us, p99 {rec['answer_rtt_us']['p99']} us, "
            f"max {rec['answer_rtt_us']['max']} us")
    return head + "\n" + format_table(rec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench_record", description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="sample time per run [s] (>= 60)")
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--stall-ms", type=float, default=0.0,
                    help="SIGSTOP the recorder for MS ms every --stall-every s (0: no stalls)")
    ap.add_argument("--stall-every", type=float, default=1.0)
    ap.add_argument("--recorder", choices=["reflex-record", "lcm-logger"],
                    help="default: REFLEX_RECORDER, else reflex-record")
    ap.add_argument("--out", default=str(REPO / "build" / "bench-record"))
    ap.add_argument("--json", action="store_true", help="print the results as JSON (one object)")
    a = ap.parse_args(argv)
    if not (a.seconds > 1.0) or a.runs < 1 or a.stall_ms < 0 or a.stall_every <= 0:
        ap.error("--seconds > 1, --runs >= 1, --stall-ms >= 0, --stall-every > 0")
    if not in_netns():
        cmd = [str(REPO / "tools" / "netns-run"), sys.executable, "-m", "reflex_tools.bench_record"] + \
              (argv if argv is not None else sys.argv[1:])
        os.execv(cmd[0], cmd)
    if a.recorder:
        os.environ["REFLEX_RECORDER"] = a.recorder
    out = Path(a.out)
    runs = []
    for i in range(a.runs):
        rec = run_once(out / f"run{i}", a.seconds, a.stall_ms, a.stall_every)
        runs.append(rec)
        if not a.json:
            print(format_run(i, rec), flush=True)
    res = {"seconds": a.seconds, "runs": runs, "recorder": os.environ.get("REFLEX_RECORDER", "reflex-record"),
           "missing": [r["missing"] for r in runs], "complete": all(r["complete"] for r in runs)}
    out.mkdir(parents=True, exist_ok=True)
    (out / "record.json").write_text(json.dumps(res, indent=2) + "\n")
    if a.json:
        print(json.dumps(res))
    else:
        print(f"recording over {a.runs} x {a.seconds:g} s realtime ({res['recorder']}): missing per run "
              f"{res['missing']}: {'complete' if res['complete'] else 'INCOMPLETE'}; results {out / 'record.json'}")
    return 0 if res["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
