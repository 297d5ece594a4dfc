"""A stand-in pipeline (bridge, estimator, detector, safety) in Python with the services' command-line
and LCM contract, to test the tooling itself (runner, recording, analysis, replay) independently of
the C++ services. Not a model of anything: the "detector" reads the ground truth (with a delay)."""
import argparse
import math
import os
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
from reflex_tools.paths import ensure_types  # noqa: E402

import lcm  # noqa: E402
import yaml  # noqa: E402

t = ensure_types()
role = sys.argv[1]
argv = sys.argv[2:]
ap = argparse.ArgumentParser(prog=f"reflex-{role}")
ap.add_argument("--scenario")
ap.add_argument("--mode", default="lockstep")
ap.add_argument("--set", action="append", default=[])
ap.add_argument("--config")
ap.add_argument("--lcm-url")
a = ap.parse_args(argv)
lc = lcm.LCM(a.lcm_url) if a.lcm_url else lcm.LCM()
stop = {"f": False}
signal.signal(signal.SIGINT, lambda *_: stop.update(f=True))
signal.signal(signal.SIGTERM, lambda *_: stop.update(f=True))


def status(name, utime=0):
    m = t.status_t(); m.service = name; m.utime = utime; m.state = 0; m.detail = "ok"
    m.counter_names = ["malformed"]; m.counter_values = [counters["malformed"]]; m.n_counters = 1
    lc.publish("REFLEX_STATUS", m.encode())


counters = {"malformed": 0}


def dec(cls, data):
    try:
        return cls.decode(data)
    except Exception:
        counters["malformed"] += 1
        return None


def mono():
    return int(time.monotonic() * 1e6)


if role == "bridge":
    doc = yaml.safe_load(open(a.scenario)) if a.scenario else {}
    for s in a.set:
        k, _, v = s.partition("=")
        doc[k] = yaml.safe_load(v)
    dur = float(doc.get("duration_s", 1.0))
    onset = doc.get("contact_s", 0.5)
    n = int(round(dur * 1000))
    answered = {"k": -1, "mode": 0}

    def on_safety(ch, data):
        m = dec(t.safety_cmd_t, data)
        if m:
            answered["k"] = max(answered["k"], m.answers_seq)
            answered["mode"] = m.mode
    lc.subscribe("REFLEX_SAFETY", on_safety)
    status("bridge")
    v = 0.3
    t0 = time.monotonic()
    for k in range(n):
        if stop["f"]:
            break
        u = k * 1000
        j = t.joints_t(); j.utime = u; j.seq = k; j.publish_mono_us = mono()
        j.q_a_rad = [math.sin(k * 1e-3), 0, 0]
        lc.publish("REFLEX_JOINTS", j.encode())
        im = t.imu_t(); im.utime = u; im.seq = k; im.publish_mono_us = mono(); im.f_S_mps2 = [0, 0, 9.81]
        lc.publish("REFLEX_IMU", im.encode())
        contact = onset is not None and u >= onset * 1e6 and v > 0
        if answered["mode"] != 0:
            v = max(0.0, v - 0.01)
        tr = t.truth_t(); tr.utime = u; tr.seq = k; tr.publish_mono_us = mono()
        tr.xd_E = [v, 0, 0]; tr.xdd_E = [math.sin(k * 0.01), math.cos(k * 0.01), 0.1]
        tr.wrench_ext_x = [60.0 if contact else 0.0, 0, 0]; tr.contact_force_n = 60.0 if contact else 0.0
        tr.bodies = ["platform"] if contact else []; tr.n_bodies = len(tr.bodies)
        lc.publish("REFLEX_TRUTH", tr.encode())
        if a.mode == "lockstep":
            end = time.monotonic() + 2.0
            while answered["k"] < k:
                if time.monotonic() > end:
                    print(f"bridge: no safety answer for sample {k}", flush=True)
                    sys.exit(3)
                lc.handle_timeout(100)
        else:
            while lc.handle_timeout(0) > 0:
                pass
            sl = t0 + (k + 1) * 1e-3 - time.monotonic()
            if sl > 0:
                time.sleep(sl)
        if k % 100 == 0:
            status("bridge", u)
    print(f"bridge: {n} samples done", flush=True)
    sys.exit(0)

if role == "estimator":
    def on_j(ch, data):
        m = dec(t.joints_t, data)
        if not m:
            return
        s = t.state_t(); s.utime = m.utime; s.seq = m.seq; s.answers_seq = m.seq; s.imu_seq = m.seq
        s.xdd_ekf = [math.sin(m.seq * 0.01) * 1.01, math.cos(m.seq * 0.01) * 1.01, 0.1]
        s.xdd_numeric = [math.sin(m.seq * 0.01) * 1.2, math.cos(m.seq * 0.01), 0.1]
        s.n_states = 0; s.p_diag = []; s.imu_fresh = True; s.publish_mono_us = mono()
        lc.publish("REFLEX_STATE", s.encode())
    lc.subscribe("REFLEX_JOINTS", on_j)
elif role == "detector":
    thr = {"direct_ekf": [20.0, 20.0, 2.0], "mo_k135": [29.0, 29.0, 2.6]}
    if a.config:
        thr.update((yaml.safe_load(open(a.config)) or {}).get("thresholds", {}))
    truth = {}
    mo = {"w": 0.0}
    fired = set()

    def on_t(ch, data):
        m = dec(t.truth_t, data)
        if m:
            truth[m.seq] = m.wrench_ext_x[0]

    def on_s(ch, data):
        m = dec(t.state_t, data)
        if not m:
            return
        k = m.answers_seq
        w_true = truth.get(k - 2, 0.0)
        mo["w"] += 0.135 * (truth.get(k, 0.0) - mo["w"])
        w = t.wrench_t(); w.utime = m.utime; w.seq = k; w.answers_seq = k; w.publish_mono_us = mono()
        ents = []
        for name, val in (("direct_ekf", w_true + 0.5 * math.sin(k)), ("mo_k135", mo["w"])):
            e = t.wrench_entry_t(); e.method = name; e.wrench = [val, 0.0, 0.0]; e.threshold = list(thr.get(name, [20, 20, 2]))
            e.exceeded = [abs(val) > e.threshold[0], False, False]
            ents.append(e)
            if e.exceeded[0] and name not in fired:
                fired.add(name)
                c = t.contact_t(); c.utime = m.utime; c.answers_seq = k; c.method = name
                c.primary = name == "direct_ekf"; c.wrench = e.wrench; c.threshold = e.threshold
                c.body = "platform"; c.contact_class = "collision"; c.body_confidence = 1.0
                lc.publish("REFLEX_CONTACT", c.encode())
        w.methods = ents; w.n_methods = len(ents)
        lc.publish("REFLEX_WRENCH", w.encode())
    lc.subscribe("REFLEX_TRUTH", on_t)
    lc.subscribe("REFLEX_STATE", on_s)
elif role == "safety":
    st = {"mode": 0}

    def on_c(ch, data):
        m = dec(t.contact_t, data)
        if m and m.primary:
            st["mode"] = 1

    def on_w(ch, data):
        m = dec(t.wrench_t, data)
        if not m:
            return
        c = t.safety_cmd_t(); c.utime = m.utime; c.seq = m.answers_seq; c.answers_seq = m.answers_seq
        c.mode = st["mode"]; c.reason = "contact" if st["mode"] else ""; c.latched = bool(st["mode"])
        c.publish_mono_us = mono()
        lc.publish("REFLEX_SAFETY", c.encode())
    lc.subscribe("REFLEX_CONTACT", on_c)
    lc.subscribe("REFLEX_WRENCH", on_w)
last = 0.0
while not stop["f"]:
    lc.handle_timeout(50)
    if time.monotonic() - last > 0.1:
        status(role)
        last = time.monotonic()
