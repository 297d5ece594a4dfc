"""Fault drills for `reflex scenario run --fault SPEC` (issue 6, section 7).

SPEC:
  kill:SERVICE[@T]          SIGKILL estimator|detector|safety at sample time T [s] (default 1.0)
  flood:CHANNEL[@T][:RATE]  from T, publish malformed and foreign messages on CHANNEL at RATE [1/s]
                            (default 2000) until the end of the run
  nan:imu|joints[@T]        the bridge publishes its IMU (or joints: angles, rates and torques) sample of
                            sample time T with NaN values
  nan:encoders[@T]          the bridge's joints sample of T with NaN angles and rates but finite torques:
                            a sensor fault that must stop, never look like a contact
  drop:imu[@T][:MS]         asks the bridge to drop MS ms (default 20) of IMU samples from T
                            (bridge keys sim.faults.imu_drop_start_s / imu_drop_ms; repeat the
                            fault for several bursts, sent as lists)
The sample clock is the newest REFLEX_JOINTS utime seen on the bus.
"""
from __future__ import annotations

import math
import os
import struct
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .paths import CH_IMU, CH_JOINTS, CH_SAFETY, CH_STATE, CH_WRENCH, ensure_types

KILLABLE = ("estimator", "detector", "safety", "bridge")


@dataclass
class Fault:
    kind: str
    target: str
    at_s: float = 1.0
    arg: float | None = None
    fired_us: int | None = None
    wall_fired: float | None = None
    sent: int = 0
    notes: list = field(default_factory=list)

    @property
    def spec(self):
        s = f"{self.kind}:{self.target}@{self.at_s:g}"
        return s + (f":{self.arg:g}" if self.arg is not None else "")


def parse_faults(specs) -> list[Fault]:
    out = []
    for spec in specs or ():
        kind, _, rest = spec.partition(":")
        if kind not in ("kill", "flood", "nan", "drop") or not rest:
            raise SystemExit(f"reflex: --fault {spec!r}: expected kill:SERVICE[@T], flood:CHANNEL[@T][:RATE], "
                             "nan:imu|joints|encoders[@T] or drop:imu[@T][:MS]")
        target, at, arg = rest, 1.0, None
        if "@" in rest:
            target, _, tail = rest.partition("@")
            at_s, _, a = tail.partition(":")
            at = float(at_s)
            arg = float(a) if a else None
        elif kind in ("flood", "drop") and rest.count(":") == 1:
            target, _, a = rest.partition(":")
            arg = float(a)
        if kind == "kill" and target not in KILLABLE:
            raise SystemExit(f"reflex: --fault {spec!r}: service must be one of {KILLABLE}")
        if kind == "flood":
            target = target if target.startswith("REFLEX_") else "REFLEX_" + target.upper()
        if kind == "drop" and target != "imu":
            raise SystemExit(f"reflex: --fault {spec!r}: only the imu stream is supported")
        if kind == "nan" and target not in ("imu", "joints", "encoders"):
            raise SystemExit(f"reflex: --fault {spec!r}: nan:imu, nan:joints or nan:encoders")
        out.append(Fault(kind, target, at, arg))
    return out


def bridge_sets(faults: list[Fault]) -> list[str]:
    """Bridge-side faults passed as scenario overrides."""
    out = []
    drops = [f for f in faults if f.kind == "drop"]
    if drops:
        # several drop:imu faults -> one list per key (the bridge takes a number or a list)
        starts = ", ".join(f"{f.at_s:g}" for f in drops)
        lengths = ", ".join(f"{(f.arg if f.arg is not None else 20):g}" for f in drops)
        out += [f"sim.faults.imu_drop_start_s=[{starts}]", f"sim.faults.imu_drop_ms=[{lengths}]"]
    # A NaN sample comes from the robot's own (faulty) sensor: only the bridge can publish it,
    # every other publisher of REFLEX_IMU / REFLEX_JOINTS is rejected by authentication.
    for target in ("imu", "joints", "encoders"):
        ts = [f for f in faults if f.kind == "nan" and f.target == target]
        if ts:
            out.append(f"sim.faults.nan_{target}_s=[{', '.join(f'{f.at_s:g}' for f in ts)}]")
    return out


class FaultPlan:
    def __init__(self, faults: list[Fault], url: str | None):
        self.faults = faults
        self.url = url
        self.latest_us = None
        self.latest_seq = None
        self._stop = threading.Event()
        self.threads = []
        self.lc = None
        self._launcher = None
        self._fire_lock = threading.Lock()

    # sample clock --------------------------------------------------------------------------
    def start(self, launcher):
        if not self.faults:
            return
        import lcm

        self.lc = lcm.LCM(self.url) if self.url else lcm.LCM()
        # Kills fire from the joints handler itself, on the first sample at or past their time: the
        # launcher's tick comes every 50 ms of wall time, 100-200 ms of sample time in lockstep,
        # enough to move a kill from mid-edge to a corner of the rectangle (seen: 1.208 s for 1.0 s).
        self._launcher = launcher
        # utime and seq are the first fields after the 8-byte fingerprint: no full decode per sample
        self.lc.subscribe(CH_JOINTS, self._on_joints)
        th = threading.Thread(target=self._spin, daemon=True)
        th.start()
        self.threads.append(th)

    def _on_joints(self, ch, data):
        if len(data) >= 24:
            self.latest_us, self.latest_seq = struct.unpack_from(">qq", data, 8)
            self._fire(self._launcher, kinds=("kill",))

    def _spin(self):
        while not self._stop.is_set():
            try:
                self.lc.handle_timeout(50)
            except Exception:
                time.sleep(0.005)

    def sample_time_s(self):
        return None if self.latest_us is None else self.latest_us / 1e6

    # firing ----------------------------------------------------------------------------------
    def tick(self, launcher):
        self._fire(launcher)

    def _fire(self, launcher, kinds=None):
        """Fires the faults due at the newest sample time (kinds: only these), each once."""
        latest = self.latest_us
        if latest is None or launcher is None:
            return
        for f in self.faults:
            if kinds is not None and f.kind not in kinds:
                continue
            with self._fire_lock:
                if f.fired_us is not None or latest < f.at_s * 1e6:
                    continue
                f.fired_us = int(latest)
            self._act(launcher, f)

    def _act(self, launcher, f: Fault):
        f.wall_fired = time.monotonic()
        if f.kind == "kill":
            launcher.say("fault", f"SIGKILL {f.target} at sample time {f.fired_us / 1e6:.3f} s")
            launcher.kill(f.target)
        elif f.kind == "flood":
            launcher.say("fault", f"flooding {f.target} from {f.fired_us / 1e6:.3f} s")
            th = threading.Thread(target=self._flood, args=(f,), daemon=True)
            th.start()
            self.threads.append(th)
        elif f.kind == "nan":
            launcher.say("fault", f"the bridge publishes the {f.target} sample of {f.at_s:.3f} s with NaN values")
        elif f.kind == "drop":
            ms = f.arg if f.arg is not None else 20
            launcher.say("fault", f"bridge drops IMU samples in [{f.at_s:.3f}, {f.at_s + ms / 1e3:.3f}) s")

    def _flood(self, f: Fault):
        """Malformed (random bytes, truncated) and foreign (another type) messages, at a fixed rate."""
        import lcm

        t = ensure_types()
        lc = lcm.LCM(self.url) if self.url else lcm.LCM()
        rng = np.random.default_rng(1234)
        rate = f.arg or 2000.0
        foreign = t.status_t()
        foreign.service = "intruder"
        foreign.detail = "foreign message"
        good = {CH_JOINTS: t.joints_t(), CH_IMU: t.imu_t(), CH_STATE: t.state_t(),
                CH_WRENCH: t.wrench_t(), CH_SAFETY: t.safety_cmd_t()}.get(f.target)
        if good is not None and hasattr(good, "n_states"):
            good.n_states = 0
        period = 1.0 / rate
        nxt = time.monotonic()
        i = 0
        while not self._stop.is_set():
            kind = i % 3
            if kind == 0:
                data = rng.integers(0, 256, int(rng.integers(1, 200)), dtype=np.uint8).tobytes()
            elif kind == 1:
                data = foreign.encode()
            else:
                full = good.encode() if good is not None else foreign.encode()
                data = full[: max(1, len(full) // 2)]
            try:
                lc.publish(f.target, data)
                f.sent += 1
            except Exception:
                pass
            i += 1
            nxt += period
            d = nxt - time.monotonic()
            if d > 0:
                time.sleep(d)
            elif d < -0.1:
                nxt = time.monotonic()

    def stop(self):
        self._stop.set()
        for th in self.threads:
            th.join(timeout=1)

    def report(self):
        return [{"spec": f.spec, "fired_s": None if f.fired_us is None else f.fired_us / 1e6, "sent": f.sent}
                for f in self.faults]

    # evaluation from the log -------------------------------------------------------------------
    def evaluate(self, summary: dict, log_path: str) -> list[dict]:
        from . import metrics
        from .logread import read_log

        log = read_log(log_path, allow_truncated=True)
        out = []
        for f in self.faults:
            r = {"spec": f.spec, "fired_s": None if f.fired_us is None else f.fired_us / 1e6}
            exits = summary["run"]["exits"]
            if f.kind == "kill" and f.fired_us is not None:
                rest = metrics.rest_time(log.truth, f.fired_us)
                tr = log.truth
                i = int(np.searchsorted(tr["utime"], f.fired_us)) if len(tr["seq"]) else 0
                if len(tr["seq"]) and i < len(tr["seq"]):
                    v = tr["xd"].reshape(-1, 3)[i]
                    r["speed_at_kill_mps"] = float(np.hypot(v[0], v[1]))
                r["rest_s"] = None if rest is None else rest / 1e6
                r["rest_after_kill_ms"] = None if rest is None else (rest - f.fired_us) / 1e3
                sf = log.safety
                after = np.nonzero((sf["utime"] >= f.fired_us) & (sf["mode"] != 0))[0] if len(sf["seq"]) else []
                r["safety_stop"] = sf["reason"][after[0]] if len(after) else None
                # who stopped, and when: the safety's first non-RUN answer after the kill, the joints
                # sample that was the newest when it went out (same host: publish clocks compare),
                # counted from the last sample answered RUN
                r["safety_stop_answers_seq"] = int(sf["seq"][after[0]]) if len(after) else None
                if len(after):
                    i = after[0]
                    ran = np.nonzero((sf["mode"] == 0) & (sf["seq"] < sf["seq"][i]))[0]
                    last_run = int(sf["seq"][ran[-1]]) if len(ran) else None
                    jt = log.joints
                    pub = np.nonzero(jt["mono"] <= sf["mono"][i])[0] if len(jt["seq"]) else []
                    at = int(jt["seq"][pub[-1]]) if len(pub) else None
                    r["last_run_answer_seq"] = last_run
                    r["safety_stop_sent_at_joints_seq"] = at
                    r["safety_stop_samples_after_last_run"] = (at - last_run if at is not None and last_run is not None
                                                               else None)
                r["safety_cmds_after_kill"] = int(np.count_nonzero(sf["utime"] >= f.fired_us)) if len(sf["seq"]) else 0
                r["joints_after_kill"] = int(np.count_nonzero(log.joints["utime"] >= f.fired_us))
                bc = log.status.get("bridge", {}).get("counters", {})
                r["bridge_watchdog_stops"] = bc.get("watchdog_stops")
                r["bridge_status"] = [s for s in log.status_states.get("bridge", []) if s[0] >= f.fired_us - 1000]
                r["bridge_status"] = [{"utime": u, "state": st, "detail": d} for u, st, d in r["bridge_status"]]
                r["others_alive_to_end"] = {n: e for n, e in exits.items() if n != f.target}
            elif f.kind == "flood":
                r["sent"] = f.sent
                r["counted_in_status"] = {svc: {k: v for k, v in st["counters"].items()
                                                if any(w in k for w in ("malformed", "drop", "foreign", "bad", "reject", "auth_"))
                                                and k != "auth_ok"}
                                          for svc, st in log.status.items()}
                r["service_exits"] = exits
                r["detected_direct_ekf"] = summary["methods"]["direct_ekf"]["detected"]
            elif f.kind == "nan":
                r["reaction"] = summary["reaction"]
                r["estimator_status"] = log.status.get("estimator", {}).get("counters")
            elif f.kind == "drop":
                ms = f.arg if f.arg is not None else 20
                r["burst_s"] = [f.at_s, f.at_s + ms / 1e3]
                r["bridge_imu_dropped"] = log.status.get("bridge", {}).get("counters", {}).get("imu_dropped")
                r["reaction"] = summary["reaction"]
                st = log.state
                r["imu_gap_samples"] = metrics.seq_gaps(log.imu["seq"])
                r["state_gaps"] = metrics.seq_gaps(st["seq"])
                r["imu_not_fresh_samples"] = int(np.sum(st["imu_fresh"] == 0)) if len(st["seq"]) else None
                r["estimator_status"] = log.status.get("estimator", {}).get("counters")
            r["log_gaps"] = summary["log"]["gaps"]
            out.append(r)
        return out
