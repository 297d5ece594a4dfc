"""Synthetic logs with known answers (a test fixture of the analysis and the report; imported by
the tests of tests/tools, which pytest puts on the path with their conftest)."""
from __future__ import annotations

import math

import numpy as np

from reflex_tools.paths import CH_CONTACT, CH_JOINTS, CH_SAFETY, CH_STATE, CH_TRUTH, CH_WRENCH, ensure_types


def write_step_log(path: str, n: int = 1000, onset_k: int = 500, force_n: float = 50.0,
                   direct_delay_k: int = 3, mo_gain: float = 135.0, fp_numeric_k: int = 100,
                   stop_k: int = 600, seed: int = 0, filter_kind: int = 0) -> dict:
    """A log of a force step of `force_n` in x at sample `onset_k` (1 ms samples, utime = k*1000):
    truth, state (from the filter `filter_kind`, state_t.EKF or UKF), wrench (direct_ekf steps `direct_delay_k` samples late, mo_k135 answers with a
    first-order lag of gain `mo_gain`, eq. (4)), a contact event, and safety commands (STOP at the
    direct_ekf detection, at rest at `stop_k`). Returns the expected answers."""
    import lcm

    t = ensure_types()
    rng = np.random.default_rng(seed)
    log = lcm.EventLog(path, "w", overwrite=True)
    thr = {"direct_ekf": [20.0, 20.0, 2.0], "direct_numeric": [20.0, 20.0, 2.0],
           "mo_k135": [29.0, 29.0, 2.6]}
    tt = np.arange(n) * 1e-3
    xdd = np.stack([np.sin(2 * math.pi * 2 * tt), np.cos(2 * math.pi * 3 * tt), 0.5 * np.sin(2 * math.pi * tt)], 1)
    scale = 0.1      # xdd_ekf = 1.1 * truth -> SNR = 20 dB exactly, NRMSE = 0.1 rms / range
    detect_k = onset_k + direct_delay_k
    # first sample where the first-order MO response 50 (1 - exp(-k t)) exceeds 29 N
    dt_s = np.maximum(np.arange(n) - onset_k, 0) * 1e-3
    mo_w = np.where(np.arange(n) >= onset_k, force_n * (1 - np.exp(-mo_gain * dt_s)), 0.0)
    hits = np.nonzero(mo_w > thr["mo_k135"][0])[0]
    mo_k = int(hits[0]) if len(hits) else None
    for k in range(n):
        u = k * 1000
        mono = 10_000_000 + k * 1000
        j = t.joints_t(); j.utime = u; j.seq = k; j.publish_mono_us = mono
        log.write_event(u, CH_JOINTS, j.encode())
        contact = k >= onset_k and k < stop_k + 50
        tr = t.truth_t(); tr.utime = u; tr.seq = k; tr.publish_mono_us = mono
        tr.xdd_E = list(xdd[k])
        v = 0.3 if k < detect_k else max(0.0, 0.3 * (stop_k - k) / (stop_k - detect_k))
        tr.xd_E = [v, 0.0, 0.0]
        tr.wrench_ext_x = [force_n if contact else 0.0, 0.0, 0.0]
        tr.contact_force_n = force_n if contact else 0.0
        tr.bodies = ["platform"] if contact else []
        tr.n_bodies = len(tr.bodies)
        log.write_event(u, CH_TRUTH, tr.encode())
        st = t.state_t(); st.utime = u; st.seq = k; st.answers_seq = k; st.imu_seq = k
        st.publish_mono_us = mono + 100
        st.xdd_ekf = list(xdd[k] * (1 + scale))
        st.xdd_numeric = list(xdd[k] + rng.normal(0, 0.3, 3))
        st.filter_kind = filter_kind; st.n_states = 0; st.p_diag = []
        log.write_event(u, CH_STATE, st.encode())
        w = t.wrench_t(); w.utime = u; w.seq = k; w.answers_seq = k; w.publish_mono_us = mono + 200
        entries = []
        for name in ("direct_ekf", "direct_numeric", "mo_k135"):
            e = t.wrench_entry_t(); e.method = name; e.threshold = thr[name]
            if name == "direct_ekf":
                val = force_n if k >= detect_k and contact else 1.0
            elif name == "direct_numeric":
                val = 25.0 if fp_numeric_k <= k < fp_numeric_k + 3 else (force_n if k >= detect_k + 5 and contact else 0.0)
            else:
                val = mo_w[k] if contact else 0.0
            e.wrench = [float(val), 0.0, 0.0]
            e.exceeded = [bool(abs(val) > e.threshold[0]), False, False]
            entries.append(e)
        w.methods = entries; w.n_methods = len(entries)
        log.write_event(u, CH_WRENCH, w.encode())
        if k == detect_k:
            c = t.contact_t(); c.utime = u; c.seq = 0; c.answers_seq = k; c.publish_mono_us = mono + 200
            c.method = "direct_ekf"; c.primary = True; c.axis = 0; c.wrench = [force_n, 0, 0]
            c.threshold = thr["direct_ekf"]; c.body = "platform"; c.body_confidence = 0.9
            c.contact_class = "collision"; c.class_confidence = 0.8
            log.write_event(u, CH_CONTACT, c.encode())
        s = t.safety_cmd_t(); s.utime = u; s.seq = k; s.answers_seq = k; s.publish_mono_us = mono + 300
        s.mode = 0 if k < detect_k else (1 if k < stop_k else 4)
        s.reason = "" if k < detect_k else "contact direct_ekf"
        s.latched = k >= detect_k
        log.write_event(u, CH_SAFETY, s.encode())
    # a malformed message, which the reader must count and skip
    log.write_event(n * 1000, CH_STATE, b"\x00garbage")
    log.close()
    return {"onset_s": onset_k / 1000, "direct_ekf_detect_s": detect_k / 1000,
            "direct_ekf_latency_ms": float(direct_delay_k),
            "mo_k135_detect_s": None if mo_k is None else mo_k / 1000,
            "mo_k135_latency_ms": None if mo_k is None else float(mo_k - onset_k), "oracle_latency_ms": 0.0,
            "numeric_false_positives": 1, "ekf_snr_db": 20.0, "stopped_s": stop_k / 1000,
            "trigger_s": detect_k / 1000, "samples": n, "xdd": xdd, "scale": scale}
