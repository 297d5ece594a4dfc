"""Reads a recorded LCM log (lcm-logger format) into numpy arrays, one table per channel.

Malformed or foreign messages (wrong fingerprint, truncated) are counted per channel and skipped,
as the services do. Messages answering the same sample twice keep the first copy.
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from .paths import ensure_types

MODE_NAMES = {0: "RUN", 1: "STOP", 2: "RETRACT", 3: "RELEASE", 4: "HOLD"}


@dataclass
class MethodSeries:
    seq: np.ndarray         # answered sample k
    utime: np.ndarray       # [us]
    wrench: np.ndarray      # (N, 3) [N, N, Nm]
    threshold: np.ndarray   # (N, 3) [N, N, Nm] as the detector had it


@dataclass
class Log:
    path: str = ""
    counts: dict = field(default_factory=dict)          # channel -> decoded messages
    malformed: dict = field(default_factory=dict)       # channel -> undecodable messages
    duplicates: dict = field(default_factory=dict)      # channel -> repeated answers_seq
    joints: dict = field(default_factory=dict)          # seq, utime, publish_mono_us, tau_m
    imu: dict = field(default_factory=dict)             # seq, utime, publish_mono_us
    truth: dict = field(default_factory=dict)           # seq, utime, xd, xdd, wext, force, bodies
    state: dict = field(default_factory=dict)           # seq(answers), utime, xdd_ekf, xdd_numeric, flags
    methods: dict = field(default_factory=dict)         # method -> MethodSeries
    wrench_mono: dict = field(default_factory=dict)     # seq, publish_mono_us of wrench_t
    safety: dict = field(default_factory=dict)          # seq(answers), utime, mode, reason, latched, mono
    contacts: list = field(default_factory=list)        # contact_t events as dicts
    status: dict = field(default_factory=dict)          # service -> last status as dict
    status_states: dict = field(default_factory=dict)   # service -> list of (utime, state, detail)


def _status_dict(m):
    return {
        "utime": m.utime,
        "state": m.state,
        "detail": m.detail,
        "counters": dict(zip(m.counter_names, m.counter_values)),
        "cycle_time_us_max": m.cycle_time_us_max,
        "overruns": m.overruns,
    }


def _arr(rows, n=None):
    if not rows:
        return np.zeros((0,) if n is None else (0, n))
    return np.asarray(rows, dtype=float)


def read_log(path: str) -> Log:
    import lcm

    t = ensure_types()
    decoders = {
        "REFLEX_JOINTS": t.joints_t,
        "REFLEX_IMU": t.imu_t,
        "REFLEX_STATE": t.state_t,
        "REFLEX_WRENCH": t.wrench_t,
        "REFLEX_CONTACT": t.contact_t,
        "REFLEX_SAFETY": t.safety_cmd_t,
        "REFLEX_TRUTH": t.truth_t,
        "REFLEX_STATUS": t.status_t,
        "REFLEX_RESET": t.reset_t,
    }
    log = Log(path=str(path))
    counts = defaultdict(int)
    bad = defaultdict(int)
    dup = defaultdict(int)
    seen = defaultdict(set)
    J = defaultdict(list)
    I = defaultdict(list)
    T = defaultdict(list)
    S = defaultdict(list)
    W = defaultdict(lambda: defaultdict(list))
    WM = defaultdict(list)
    C = defaultdict(list)

    def first(ch, key):
        if key in seen[ch]:
            dup[ch] += 1
            return False
        seen[ch].add(key)
        return True

    ev_log = lcm.EventLog(str(path), "r")
    for ev in ev_log:
        ch = ev.channel
        dec = decoders.get(ch)
        if dec is None:
            counts[ch] += 1
            continue
        try:
            m = dec.decode(ev.data)
        except Exception:
            bad[ch] += 1
            continue
        counts[ch] += 1
        if ch == "REFLEX_JOINTS":
            if first(ch, m.seq):
                J["seq"].append(m.seq); J["utime"].append(m.utime); J["mono"].append(m.publish_mono_us)
                J["tau_m"].append(list(m.tau_m_Nm)); J["q_a"].append(list(m.q_a_rad))
        elif ch == "REFLEX_IMU":
            if first(ch, m.seq):
                I["seq"].append(m.seq); I["utime"].append(m.utime); I["mono"].append(m.publish_mono_us)
                I["f"].append(list(m.f_S_mps2)); I["omega"].append(list(m.omega_S_radps))
        elif ch == "REFLEX_TRUTH":
            if first(ch, m.seq):
                T["seq"].append(m.seq); T["utime"].append(m.utime)
                T["x"].append(list(m.x_E)); T["xd"].append(list(m.xd_E)); T["xdd"].append(list(m.xdd_E))
                T["wext"].append(list(m.wrench_ext_x)); T["force"].append(m.contact_force_n)
                T["bodies"].append(list(m.bodies)); T["loop_err"].append(m.loop_closure_err_m)
        elif ch == "REFLEX_STATE":
            if first(ch, m.answers_seq):
                S["seq"].append(m.answers_seq); S["utime"].append(m.utime); S["mono"].append(m.publish_mono_us)
                S["xdd_ekf"].append(list(m.xdd_ekf)); S["xdd_numeric"].append(list(m.xdd_numeric))
                S["flags"].append(m.flags); S["imu_fresh"].append(bool(m.imu_fresh))
                S["imu_seq"].append(m.imu_seq)
        elif ch == "REFLEX_WRENCH":
            if first(ch, m.answers_seq):
                WM["seq"].append(m.answers_seq); WM["mono"].append(m.publish_mono_us)
                for e in m.methods:
                    d = W[e.method]
                    d["seq"].append(m.answers_seq); d["utime"].append(m.utime)
                    d["wrench"].append(list(e.wrench)); d["threshold"].append(list(e.threshold))
        elif ch == "REFLEX_SAFETY":
            if first(ch, m.answers_seq):
                C["seq"].append(m.answers_seq); C["utime"].append(m.utime); C["mode"].append(m.mode)
                C["reason"].append(m.reason); C["latched"].append(bool(m.latched))
                C["mono"].append(m.publish_mono_us)
        elif ch == "REFLEX_CONTACT":
            log.contacts.append({
                "utime": m.utime, "seq": m.answers_seq, "method": m.method, "primary": bool(m.primary),
                "axis": m.axis, "wrench": list(m.wrench), "threshold": list(m.threshold),
                "body": m.body, "body_confidence": m.body_confidence,
                "contact_class": m.contact_class, "class_confidence": m.class_confidence,
            })
        elif ch == "REFLEX_STATUS":
            log.status[m.service] = _status_dict(m)
            lst = log.status_states.setdefault(m.service, [])
            if not lst or lst[-1][1] != m.state or lst[-1][2] != m.detail:
                lst.append((m.utime, m.state, m.detail))
    ev_log.close()

    def np_i(lst):
        return np.asarray(lst, dtype=np.int64)

    def sort_by_seq(d, keys_float, keys_obj=()):
        if not d.get("seq"):
            return {"seq": np.zeros(0, dtype=np.int64), "utime": np.zeros(0, dtype=np.int64)}
        seq = np_i(d["seq"])
        order = np.argsort(seq, kind="stable")
        out = {"seq": seq[order], "utime": np_i(d["utime"])[order]}
        for k in keys_float:
            out[k] = np.asarray(d[k], dtype=float)[order]
        for k in keys_obj:
            out[k] = [d[k][i] for i in order]
        return out

    log.joints = sort_by_seq(J, ["mono", "tau_m", "q_a"])
    log.imu = sort_by_seq(I, ["mono", "f", "omega"])
    log.truth = sort_by_seq(T, ["x", "xd", "xdd", "wext", "force", "loop_err"], ["bodies"])
    log.state = sort_by_seq(S, ["xdd_ekf", "xdd_numeric", "flags", "imu_fresh", "imu_seq", "mono"])
    log.safety = sort_by_seq(C, ["mode", "latched", "mono"], ["reason"])
    log.wrench_mono = sort_by_seq({**WM, "utime": WM.get("seq", [])}, ["mono"])
    for name, d in W.items():
        s = sort_by_seq(d, ["wrench", "threshold"])
        log.methods[name] = MethodSeries(s["seq"], s["utime"], s["wrench"].reshape(-1, 3),
                                         s["threshold"].reshape(-1, 3))
    log.counts = dict(counts)
    log.malformed = dict(bad)
    log.duplicates = dict(dup)
    return log
