"""The project's analysis of a recorded run: every number in summary.json comes from here, computed
from the log alone (ground truth and the services' outputs), never from a service's own claim.

Definitions (design.md "Message conventions", paper Sec. IV-C / V-C):
- contact onset: first ground-truth sample with contact_force_n > 0, or the sample before it when
  a contact begins within that sample's IMU window (contact_force_window_n > 0: the simulated
  IMU averages over [t_k - T/2, t_k + T/2], so its sample t_k already feels it);
- detection of a method: first sample at or after onset whose estimate exceeds the threshold in
  any component (|F_i| > thr_i); latency = detect_s - onset_s ("detection duration" of Table II);
- oracle: the true projected wrench (eq. 2) against the direct_ekf thresholds, the physical limit;
- false positives: threshold crossings (rising edges) before onset, or anywhere in a contact-free run;
- NRMSE = RMSE / range(true), SNR = 10 log10(sum y^2 / sum (y - yhat)^2), per axis (x, y, phi);
- reaction: first non-RUN safety command answering a joints sample of the run; stopped when the
  true platform velocity stays ~0. A STOP the safety sends after the last joints sample (its
  silence deadline: the stream ended) is no reaction of the run: `reaction.after_last_sample`;
- not evaluated: samples whose estimate is non-finite (the detector publishes NaN where the sample
  is no contact measurement: a sensor sample the estimator rejected, or braking on a stop the
  detector did not cause) are neither detections nor false positives; counted per method
  (`not_evaluated`).
"""
from __future__ import annotations

import math

import numpy as np

from .logread import Log, LogError, mode_names, read_log, require_channels

from .methods import ORACLE, methods as detector_methods
from .paths import CH_WRENCH

METHODS = detector_methods()  # from config/detector.yaml (methods.py)
ORACLE_REF = "direct_ekf"
REST_V_MPS = 2e-3        # [m/s] translational speed counted as "at rest"
REST_W_RADPS = 2e-2      # [rad/s] angular speed counted as "at rest"
REST_HOLD_S = 0.02       # [s] must stay at rest this long (or to the end of the log)
FILTER_KINDS = {0: "ekf", 1: "ukf"}  # state_t.filter_kind (EKF, UKF)

SUMMARY_SCHEMA = {
    "scenario": str, "seed": (int, type(None)), "duration_s": float, "samples": int,
    "contact": {"occurred": bool, "onset_s": (float, type(None)), "bodies": list,
                "peak_force_n": float},
    "methods": dict,
    "estimation": {"ekf": {"nrmse": list, "snr_db": list}, "numeric": {"nrmse": list, "snr_db": list}},
    "reaction": {"triggered": bool, "trigger_s": (float, type(None)), "stopped_s": (float, type(None)),
                 "mode": (str, type(None))},
    "isolation": {"predicted": (str, type(None)), "truth": (str, type(None))},
    "pipeline": {"mode": (str, type(None)), "wall_s": (float, type(None)),
                 "realtime_factor": (float, type(None))},
}
METHOD_SCHEMA = {"detected": bool, "detect_s": (float, type(None)), "latency_ms": (float, type(None)),
                 "false_positives": int, "threshold": list}


def validate_summary(s: dict) -> list[str]:
    """Schema check of summary.json (issue 6, section 2); returns the list of problems."""
    errs = []

    def check(obj, schema, where):
        for k, typ in schema.items():
            if k not in obj:
                errs.append(f"{where}{k}: missing")
                continue
            v = obj[k]
            if isinstance(typ, dict):
                if not isinstance(v, dict):
                    errs.append(f"{where}{k}: expected object")
                else:
                    check(v, typ, f"{where}{k}.")
            else:
                if typ is float and isinstance(v, int) and not isinstance(v, bool):
                    continue
                if isinstance(typ, tuple) and float in typ and isinstance(v, int) and not isinstance(v, bool):
                    continue
                if not isinstance(v, typ) or (typ is int and isinstance(v, bool)):
                    errs.append(f"{where}{k}: expected {typ}, got {type(v).__name__}")

    check(s, SUMMARY_SCHEMA, "")
    for m in METHODS + [ORACLE]:
        if m not in s.get("methods", {}):
            errs.append(f"methods.{m}: missing")
            continue
        check(s["methods"][m], METHOD_SCHEMA, f"methods.{m}.")
        thr = s["methods"][m].get("threshold")
        if isinstance(thr, list) and len(thr) != 3:
            errs.append(f"methods.{m}.threshold: expected 3 values")
    for e in ("ekf", "numeric"):
        est = s.get("estimation", {}).get(e, {})
        for k in ("nrmse", "snr_db"):
            if isinstance(est.get(k), list) and len(est[k]) != 3:
                errs.append(f"estimation.{e}.{k}: expected 3 values")
    return errs


def _f(x):
    """JSON-friendly float (None for NaN/inf)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def crossings(wrench: np.ndarray, thr: np.ndarray) -> np.ndarray:
    """Per-sample exceedance: any |F_i| > thr_i (non-finite estimates do not count as crossings)."""
    with np.errstate(invalid="ignore"):
        ex = np.abs(wrench) > thr
    return np.any(ex & np.isfinite(wrench), axis=1)


def detect(utime: np.ndarray, exceeded: np.ndarray, onset_us):
    """(detect_us or None, false_positive_count) for one method."""
    if onset_us is None:
        before = exceeded
        detect_us = None
    else:
        before = exceeded[utime < onset_us]
        after = np.nonzero(exceeded & (utime >= onset_us))[0]
        detect_us = int(utime[after[0]]) if len(after) else None
    rising = int(np.count_nonzero(before[1:] & ~before[:-1]) + (1 if len(before) and before[0] else 0))
    return detect_us, rising


def nrmse_snr(y: np.ndarray, yhat: np.ndarray):
    """Per-column NRMSE (RMSE / range of y) and SNR [dB] (10 log10(sum y^2 / sum (y - yhat)^2))."""
    ok = np.all(np.isfinite(yhat), axis=1) & np.all(np.isfinite(y), axis=1)
    y, yhat = y[ok], yhat[ok]
    if len(y) < 2:
        return [None] * 3, [None] * 3
    err = y - yhat
    rmse = np.sqrt(np.mean(err ** 2, axis=0))
    rng = np.ptp(y, axis=0)
    nrmse = [(_f(r / g) if g > 0 else None) for r, g in zip(rmse, rng)]
    se = np.sum(err ** 2, axis=0)
    sy = np.sum(y ** 2, axis=0)
    snr = [(_f(10 * math.log10(a / b)) if b > 0 and a > 0 else None) for a, b in zip(sy, se)]
    return nrmse, snr


def percentiles(x):
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return None
    return {"p50_us": _f(np.percentile(x, 50)), "p99_us": _f(np.percentile(x, 99)),
            "max_us": _f(np.max(x)), "within_1ms": _f(np.mean(x <= 1000.0)), "n": int(len(x))}


def rest_time(truth: dict, from_us):
    """First sample time >= from_us after which the true platform stays at rest for REST_HOLD_S
    (or to the end of the log). None if it never comes to rest."""
    if from_us is None or len(truth["seq"]) == 0:
        return None
    u = truth["utime"]
    xd = truth["xd"].reshape(-1, 3)
    rest = (np.hypot(xd[:, 0], xd[:, 1]) < REST_V_MPS) & (np.abs(xd[:, 2]) < REST_W_RADPS)
    idx = np.nonzero(u >= from_us)[0]
    if not len(idx):
        return None
    hold_us = REST_HOLD_S * 1e6
    i0 = idx[0]
    # run-length scan: a rest segment starting at i that lasts hold_us or reaches the end
    n = len(u)
    i = i0
    while i < n:
        if rest[i]:
            j = i
            while j + 1 < n and rest[j + 1]:
                j += 1
            if u[j] - u[i] >= hold_us or j == n - 1:
                return int(u[i])
            i = j + 1
        else:
            i += 1
    return None


def seq_gaps(seq: np.ndarray) -> int:
    if len(seq) < 2:
        return 0
    d = np.diff(seq)
    return int(np.sum(d[d > 1] - 1))


def analyse(log: Log | str, scenario: str = "", seed=None, thresholds: dict | None = None,
            mode: str | None = None, wall_s: float | None = None) -> dict:
    """summary.json for one run. `thresholds` overrides the thresholds recorded in the log
    (method -> [fx, fy, mz]), e.g. to tune offline."""
    if isinstance(log, str):
        log = read_log(log)
    tr = log.truth
    jt = log.joints
    base = jt if len(jt["seq"]) else tr
    samples = int(len(base["seq"]))
    if samples:
        u0, u1 = int(base["utime"][0]), int(base["utime"][-1])
        period_us = float(np.median(np.diff(base["utime"]))) if samples > 1 else 1000.0
        duration_s = (u1 - u0 + period_us) / 1e6
    else:
        u0 = 0
        duration_s = 0.0

    # contact from ground truth
    onset_us = None
    bodies = []
    peak = 0.0
    truth_body = None
    n_bodies_max = 0
    if len(tr["seq"]):
        force = tr["force"]
        hit = np.nonzero(force > 0)[0]
        peak = float(np.max(force)) if len(force) else 0.0
        if len(hit):
            onset_us = int(tr["utime"][hit[0]])
            # The sample whose measurements first contain the contact: the simulated IMU window
            # reaches T/2 past its sample, so a contact beginning there shows one sample early.
            fw = tr.get("force_window")
            if fw is not None and len(fw) == len(force):
                early = np.nonzero(fw > 0)[0]
                if len(early) and early[0] < hit[0]:
                    onset_us = int(tr["utime"][early[0]])
            truth_body = tr["bodies"][hit[0]][0] if tr["bodies"][hit[0]] else None
            for i in hit:
                b = tr["bodies"][i]
                n_bodies_max = max(n_bodies_max, len(b))
                for name in b:
                    if name not in bodies:
                        bodies.append(name)

    def to_s(us):
        return None if us is None else _f(us / 1e6)

    # methods
    thresholds = dict(thresholds or {})
    methods = {}
    ref_thr = None
    for name in METHODS + sorted(set(log.methods) - set(METHODS)):
        ser = log.methods.get(name)
        if ser is None or len(ser.seq) == 0:
            thr = thresholds.get(name)
            methods[name] = {"detected": False, "detect_s": None, "latency_ms": None,
                             "false_positives": 0, "threshold": list(thr) if thr else [None] * 3,
                             "present": False}
            continue
        if name in thresholds:
            thr_row = np.asarray(thresholds[name], dtype=float)
        else:
            thr_row = ser.threshold[-1]
        thr = np.broadcast_to(thr_row, ser.wrench.shape) if name in thresholds else ser.threshold
        ex = crossings(ser.wrench, thr)
        det_us, fp = detect(ser.utime, ex, onset_us)
        pre = ex if onset_us is None else ex & (ser.utime < onset_us)
        first_fp = int(ser.utime[np.argmax(pre)]) if pre.any() else None
        settled = ser.utime - ser.utime[0] >= 0.2e6
        peak_est = np.nanmax(np.abs(ser.wrench[settled]), axis=0) if settled.any() else np.zeros(3)
        methods[name] = {
            "detected": det_us is not None,
            "detect_s": to_s(det_us),
            "latency_ms": _f((det_us - onset_us) / 1e3) if det_us is not None else None,
            "false_positives": fp,
            "first_fp_s": to_s(first_fp),
            "not_evaluated": int(np.count_nonzero(~np.all(np.isfinite(ser.wrench), axis=1))),
            "threshold": [_f(v) for v in thr_row],
            "peak_abs_estimate": [_f(v) for v in peak_est],
            "present": True,
        }
        if name == ORACLE_REF:
            ref_thr = thr_row
    # oracle: true projected wrench against the direct_ekf threshold
    if ref_thr is None and ORACLE_REF in thresholds:
        ref_thr = np.asarray(thresholds[ORACLE_REF], dtype=float)
    if ref_thr is not None and len(tr["seq"]):
        ex = crossings(tr["wext"].reshape(-1, 3), np.broadcast_to(ref_thr, (len(tr["seq"]), 3)))
        det_us, fp = detect(tr["utime"], ex, onset_us)
        methods[ORACLE] = {"detected": det_us is not None, "detect_s": to_s(det_us),
                           "latency_ms": _f((det_us - onset_us) / 1e3) if det_us is not None else None,
                           "false_positives": fp, "threshold": [_f(v) for v in ref_thr],
                           "present": True}
    else:
        methods[ORACLE] = {"detected": False, "detect_s": None, "latency_ms": None,
                           "false_positives": 0, "threshold": [None] * 3, "present": False}

    # estimation: state (answers_seq) paired with truth (seq)
    est = {"ekf": {"nrmse": [None] * 3, "snr_db": [None] * 3},
           "numeric": {"nrmse": [None] * 3, "snr_db": [None] * 3}}
    st = log.state
    if len(st["seq"]) and len(tr["seq"]):
        common, i_s, i_t = np.intersect1d(st["seq"], tr["seq"], return_indices=True)
        if len(common) > 1:
            y = tr["xdd"].reshape(-1, 3)[i_t]
            for key, col in (("ekf", "xdd_ekf"), ("numeric", "xdd_numeric")):
                n, s = nrmse_snr(y, st[col].reshape(-1, 3)[i_s])
                est[key] = {"nrmse": n, "snr_db": s}
        est["paired_samples"] = int(len(common))
    if len(st["seq"]):
        # which filter produced xdd_ekf (state_t.filter_kind, n_states); "mixed" if it changed
        kinds = {FILTER_KINDS.get(int(k), str(int(k))) for k in st["filter_kind"]}
        dims = {int(n) for n in st["n_states"]}
        est["filter"] = {"kind": kinds.pop() if len(kinds) == 1 else "mixed",
                         "n_states": dims.pop() if len(dims) == 1 else None}

    # reaction
    sf = log.safety
    reaction = {"triggered": False, "trigger_s": None, "stopped_s": None, "mode": None,
                "reason": None, "stop_ms": None, "final_mode": None, "latched": None,
                "after_last_sample": None}
    if len(sf["seq"]) and len(jt["seq"]):
        # commands answering samples the run never published (the STOP on the stream's end)
        late = sf["seq"] > int(jt["seq"][-1])
        if late.any():
            i = int(np.nonzero(late)[0][0])
            reaction["after_last_sample"] = {
                "answers_seq": int(sf["seq"][i]), "mode": mode_names().get(int(sf["mode"][i]), str(int(sf["mode"][i]))),
                "reason": sf["reason"][i]}
            keep = ~late
            sf = {k: (v[keep] if isinstance(v, np.ndarray) else [x for x, m in zip(v, keep) if m])
                  for k, v in sf.items()}
    if len(sf["seq"]):
        nz = np.nonzero(sf["mode"] != 0)[0]
        reaction["final_mode"] = mode_names().get(int(sf["mode"][-1]), str(int(sf["mode"][-1])))
        reaction["latched"] = bool(sf["latched"][-1])
        if len(nz):
            i = nz[0]
            trig_us = int(sf["utime"][i])
            stop_us = rest_time(tr, trig_us)
            reaction.update({
                "triggered": True, "trigger_s": to_s(trig_us), "stopped_s": to_s(stop_us),
                "mode": mode_names().get(int(sf["mode"][i]), str(int(sf["mode"][i]))),
                "reason": sf["reason"][i],
                "stop_ms": _f((stop_us - trig_us) / 1e3) if stop_us is not None else None,
            })
            if onset_us is not None and trig_us >= onset_us:
                reaction["after_onset_ms"] = _f((trig_us - onset_us) / 1e3)

    # isolation / classification: primary method's first contact event vs ground truth
    ev = [c for c in log.contacts if c["primary"]] or [c for c in log.contacts if c["method"] == ORACLE_REF]
    ev = sorted(ev, key=lambda c: c["seq"])
    first_ev = next((c for c in ev if onset_us is None or c["utime"] >= onset_us), ev[0] if ev else None)
    truth_class = None
    if onset_us is not None:
        # The truth alone does not tell a clamp: in chain_clamping (seed 1) only chain2_link1 is in
        # contact (78 samples, then the retract), so n_bodies_max is 1 there as in the collisions;
        # the scenario's name decides (a scenario file cannot carry the class: the bridge rejects
        # unknown keys).
        truth_class = "clamping" if (n_bodies_max >= 2 or "clamp" in scenario) else "collision"
    isolation = {
        "predicted": first_ev["body"] if first_ev else None,
        "truth": truth_body,
        "correct": (first_ev["body"] == truth_body) if (first_ev and truth_body) else None,
        "body_confidence": _f(first_ev["body_confidence"]) if first_ev else None,
        "class_predicted": first_ev["contact_class"] if first_ev else None,
        "class_truth": truth_class,
        "class_correct": (first_ev["contact_class"] == truth_class) if (first_ev and truth_class) else None,
        "event_method": first_ev["method"] if first_ev else None,
        "event_s": to_s(first_ev["utime"]) if first_ev else None,
    }

    # pipeline: wall time from the runner, latency from the publish stamps in the log
    lat = None
    if len(jt["seq"]) and len(sf["seq"]):
        common, i_j, i_c = np.intersect1d(jt["seq"], sf["seq"], return_indices=True)
        if len(common):
            lat = percentiles(sf["mono"][i_c] - jt["mono"][i_j])
    pipeline = {"mode": mode, "wall_s": _f(wall_s),
                "realtime_factor": _f(duration_s / wall_s) if wall_s else None,
                "publish_to_safety_us": lat}

    integrity = {
        "counts": log.counts, "malformed": log.malformed, "duplicates": log.duplicates,
        "truncated": log.truncated,
        "gaps": {"joints": seq_gaps(jt["seq"]), "truth": seq_gaps(tr["seq"]),
                 "imu": seq_gaps(log.imu["seq"]), "state": seq_gaps(st["seq"]),
                 "safety": seq_gaps(sf["seq"])},
        "status": {k: {"state": v["state"], "detail": v["detail"], "counters": v["counters"],
                       "overruns": v.get("overruns"), "cycle_time_us_max": v.get("cycle_time_us_max")}
                   for k, v in log.status.items()},
    }
    return {
        "scenario": scenario, "seed": seed, "duration_s": _f(duration_s), "samples": samples,
        "contact": {"occurred": onset_us is not None, "onset_s": to_s(onset_us), "bodies": bodies,
                    "peak_force_n": _f(peak)},
        "methods": methods, "estimation": est, "reaction": reaction, "isolation": isolation,
        "pipeline": pipeline, "log": integrity,
    }


def derive_thresholds(log: Log | str, factor: float = 2.0, methods=None, skip_s: float = 0.2) -> dict:
    """Thresholds per method from a contact-free log: the largest |estimate| per axis times the
    safety factor (paper V-C: "a safety factor of 2 to the maximum estimated external forces").
    The first skip_s of sample time (start-up, filters settling at rest) is left out, as
    `reflex-detector derive-thresholds --skip-s` does. LogError (naming the log) when it is not a
    complete log with finite REFLEX_WRENCH estimates after skip_s (of each method asked for):
    thresholds are never derived from an empty, foreign or cut-short recording."""
    if isinstance(log, str):
        log = read_log(log)
    require_channels(log, [CH_WRENCH], "deriving thresholds (the detector's estimates)")
    out = {}
    for name, ser in log.methods.items():
        if methods and name not in methods:
            continue
        u0 = ser.utime[0] if len(ser.utime) else 0
        keep = (ser.utime - u0 >= skip_s * 1e6) & np.all(np.isfinite(ser.wrench), axis=1)
        w = ser.wrench[keep]
        if len(w):
            out[name] = [float(factor * v) for v in np.max(np.abs(w), axis=0)]
    lacking = [m for m in methods if m not in out] if methods else ([] if out else ["any method"])
    if lacking:
        what = ", ".join(lacking)
        raise LogError(f"{log.path}: no finite REFLEX_WRENCH estimates of {what} after the first "
                       f"{skip_s:g} s of sample time to derive thresholds from", "foreign")
    return out


def one_screen(s: dict) -> str:
    """The one-screen summary printed after a run."""
    c = s["contact"]
    lines = [f"scenario {s['scenario']}  seed {s['seed']}  {s['duration_s']:.3f} s sample time, "
             f"{s['samples']} samples"]
    if c["occurred"]:
        lines.append(f"contact   onset {c['onset_s']:.3f} s  bodies {', '.join(c['bodies'])}  "
                     f"peak {c['peak_force_n']:.1f} N")
    else:
        lines.append("contact   none")
    lines.append(f"{'method':<15}{'threshold [N,N,Nm]':<24}{'detected':>9}{'latency ms':>12}{'FP':>5}")
    for m, r in s["methods"].items():
        if not r.get("present", True):
            continue
        thr = "/".join("-" if v is None else f"{v:.2f}" for v in r["threshold"])
        lat = "-" if r["latency_ms"] is None else f"{r['latency_ms']:.0f}"
        lines.append(f"{m:<15}{thr:<24}{str(r['detected']):>9}{lat:>12}{r['false_positives']:>5}")
    e = s["estimation"]

    def fmt(v, p):
        return "/".join("-" if x is None else f"{x:{p}}" for x in v)

    f = e.get("filter") or {}
    name = f"{f.get('kind', 'ekf').upper()}{f.get('n_states') or ''}"
    lines.append(f"estimation {name:<5} NRMSE {fmt(e['ekf']['nrmse'], '.4f')}  SNR {fmt(e['ekf']['snr_db'], '.1f')} dB")
    lines.append(f"           num   NRMSE {fmt(e['numeric']['nrmse'], '.4f')}  SNR "
                 f"{fmt(e['numeric']['snr_db'], '.1f')} dB")
    r = s["reaction"]
    if r["triggered"]:
        stop = "not at rest" if r["stopped_s"] is None else f"at rest {r['stopped_s']:.3f} s"
        lines.append(f"reaction  {r['mode']} at {r['trigger_s']:.3f} s ({r.get('reason') or ''}), {stop}")
    else:
        lines.append("reaction  none")
    i = s["isolation"]
    if i["predicted"] or i["truth"]:
        lines.append(f"isolation predicted {i['predicted']} / truth {i['truth']}   "
                     f"class {i.get('class_predicted')} / {i.get('class_truth')}")
    p = s["pipeline"]
    if p.get("wall_s"):
        tr = (s.get("run") or {}).get("transport")
        lines.append(f"pipeline  {p['mode']}{' ' + tr if tr else ''}  wall {p['wall_s']:.1f} s  real-time factor "
                     f"{p['realtime_factor']:.1f}x")
    lat = p.get("publish_to_safety_us")
    if lat:
        lines.append(f"latency   joints publish -> safety publish p50 {lat['p50_us']:.0f} us  "
                     f"p99 {lat['p99_us']:.0f} us  max {lat['max_us']:.0f} us")
    return "\n".join(lines)
