"""The sections of summary.json, each from the decoded log (logread.Log) with the metrics of
metrics.py; analysis.analyse puts them together. Definitions in analysis.py's docstring."""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .logread import InputError, Log, mode_names
from .methods import ORACLE
from .metrics import crossings, detect, finite, nrmse_snr, percentiles, rest_time, seq_gaps

ORACLE_REF = "direct_ekf"   # the oracle's thresholds are this method's
FILTER_KINDS = {0: "ekf", 1: "ukf"}  # state_t.filter_kind (EKF, UKF)
CONTACT_CLASSES = ("none", "collision", "clamping")   # a scenario's `contact_class`
SETTLE_US = 0.2e6   # [us] peak estimates are taken after the filters' first 0.2 s


def to_s(us):
    return None if us is None else finite(us / 1e6)


@dataclass
class TruthContact:
    """The contact as the simulator's ground truth shows it."""
    onset_us: int | None = None
    bodies: list = field(default_factory=list)   # every body in contact, in order of first touch
    peak_n: float = 0.0
    first_body: str | None = None                # the body in contact at onset
    n_bodies_max: int = 0                        # most bodies in contact in one sample


def extent(log: Log) -> tuple[int, float]:
    """(samples, duration [s]) of the run: its joint samples, else its truth samples."""
    base = log.joints if len(log.joints["seq"]) else log.truth
    samples = int(len(base["seq"]))
    if not samples:
        return 0, 0.0
    u0, u1 = int(base["utime"][0]), int(base["utime"][-1])
    period_us = float(np.median(np.diff(base["utime"]))) if samples > 1 else 1000.0
    return samples, (u1 - u0 + period_us) / 1e6


def truth_contact(tr: dict) -> TruthContact:
    """Onset: the first sample with contact force, or the one before it whose measurements
    already contain the contact (the simulated IMU window reaches T/2 past its sample)."""
    c = TruthContact()
    if not len(tr["seq"]):
        return c
    force = tr["force"]
    hit = np.nonzero(force > 0)[0]
    c.peak_n = float(np.max(force)) if len(force) else 0.0
    if not len(hit):
        return c
    c.onset_us = int(tr["utime"][hit[0]])
    fw = tr.get("force_window")
    if fw is not None and len(fw) == len(force):
        early = np.nonzero(fw > 0)[0]
        if len(early) and early[0] < hit[0]:
            c.onset_us = int(tr["utime"][early[0]])
    c.first_body = tr["bodies"][hit[0]][0] if tr["bodies"][hit[0]] else None
    for i in hit:
        b = tr["bodies"][i]
        c.n_bodies_max = max(c.n_bodies_max, len(b))
        for name in b:
            if name not in c.bodies:
                c.bodies.append(name)
    return c


def absent_method(thr=None) -> dict:
    return {"detected": False, "detect_s": None, "latency_ms": None, "false_positives": 0,
            "threshold": list(thr) if thr else [None] * 3, "present": False}


def detection(utime, ex, onset_us) -> dict:
    """detected / detect_s / latency_ms / false_positives of one exceedance series."""
    det_us, fp = detect(utime, ex, onset_us)
    return {"detected": det_us is not None, "detect_s": to_s(det_us),
            "latency_ms": finite((det_us - onset_us) / 1e3) if det_us is not None else None,
            "false_positives": fp}


def method_result(ser, thr_override, onset_us) -> dict:
    """One method's detection against its recorded thresholds (or thr_override for all samples)."""
    thr_row = np.asarray(thr_override, dtype=float) if thr_override is not None else ser.threshold[-1]
    thr = np.broadcast_to(thr_row, ser.wrench.shape) if thr_override is not None else ser.threshold
    ex = crossings(ser.wrench, thr)
    pre = ex if onset_us is None else ex & (ser.utime < onset_us)
    settled = ser.utime - ser.utime[0] >= SETTLE_US
    peak_est = np.nanmax(np.abs(ser.wrench[settled]), axis=0) if settled.any() else np.zeros(3)
    r = detection(ser.utime, ex, onset_us)
    r.update({
        "first_fp_s": to_s(int(ser.utime[np.argmax(pre)]) if pre.any() else None),
        "not_evaluated": int(np.count_nonzero(~np.all(np.isfinite(ser.wrench), axis=1))),
        "threshold": [finite(v) for v in thr_row],
        "peak_abs_estimate": [finite(v) for v in peak_est],
        "present": True,
    })
    return r


def method_results(log: Log, methods: list, thresholds: dict, onset_us) -> dict:
    """Every configured method (absent ones marked present: False), then any other in the log."""
    out = {}
    for name in methods + sorted(set(log.methods) - set(methods)):
        ser = log.methods.get(name)
        if ser is None or len(ser.seq) == 0:
            out[name] = absent_method(thresholds.get(name))
        else:
            out[name] = method_result(ser, thresholds.get(name), onset_us)
    return out


def oracle_result(tr: dict, ref_thr, onset_us) -> dict:
    """The true projected wrench (eq. 2) against the reference method's thresholds."""
    if ref_thr is None or not len(tr["seq"]):
        return absent_method()
    ex = crossings(tr["wext"].reshape(-1, 3), np.broadcast_to(ref_thr, (len(tr["seq"]), 3)))
    r = detection(tr["utime"], ex, onset_us)
    r.update({"threshold": [finite(v) for v in ref_thr], "present": True})
    return r


def oracle_threshold(log: Log, thresholds: dict):
    """The reference method's thresholds: the override, else its last recorded ones; None when
    neither exists."""
    if ORACLE_REF in thresholds:
        return np.asarray(thresholds[ORACLE_REF], dtype=float)
    ser = log.methods.get(ORACLE_REF)
    return ser.threshold[-1] if ser is not None and len(ser.seq) else None


def estimation(log: Log) -> dict:
    """The state's accelerations (answers_seq) paired with the truth (seq): NRMSE and SNR."""
    est = {"ekf": {"nrmse": [None] * 3, "snr_db": [None] * 3},
           "numeric": {"nrmse": [None] * 3, "snr_db": [None] * 3}}
    st, tr = log.state, log.truth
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
    return est


def _mode_name(m) -> str:
    return mode_names().get(int(m), str(int(m)))


def split_after_last_sample(sf: dict, last_joints_seq: int):
    """(commands answering the run's samples, the first command after its last sample or None):
    a STOP on the stream's end (the safety's silence deadline) is no reaction of the run."""
    late = sf["seq"] > last_joints_seq
    if not late.any():
        return sf, None
    i = int(np.nonzero(late)[0][0])
    after = {"answers_seq": int(sf["seq"][i]), "mode": _mode_name(sf["mode"][i]), "reason": sf["reason"][i]}
    keep = ~late
    kept = {k: (v[keep] if isinstance(v, np.ndarray) else [x for x, m in zip(v, keep) if m])
            for k, v in sf.items()}
    return kept, after


def reaction(log: Log, onset_us) -> tuple[dict, dict]:
    """(the reaction section, the safety commands that answer the run's samples)."""
    sf, jt = log.safety, log.joints
    r = {"triggered": False, "trigger_s": None, "stopped_s": None, "mode": None, "reason": None,
         "stop_ms": None, "final_mode": None, "latched": None, "after_last_sample": None}
    if len(sf["seq"]) and len(jt["seq"]):
        sf, r["after_last_sample"] = split_after_last_sample(sf, int(jt["seq"][-1]))
    if not len(sf["seq"]):
        return r, sf
    r["final_mode"] = _mode_name(sf["mode"][-1])
    r["latched"] = bool(sf["latched"][-1])
    nz = np.nonzero(sf["mode"] != 0)[0]
    if len(nz):
        i = nz[0]
        trig_us = int(sf["utime"][i])
        stop_us = rest_time(log.truth, trig_us)
        r.update({"triggered": True, "trigger_s": to_s(trig_us), "stopped_s": to_s(stop_us),
                  "mode": _mode_name(sf["mode"][i]), "reason": sf["reason"][i],
                  "stop_ms": finite((stop_us - trig_us) / 1e3) if stop_us is not None else None})
        if onset_us is not None and trig_us >= onset_us:
            r["after_onset_ms"] = finite((trig_us - onset_us) / 1e3)
    return r, sf


def staged_contact_class(scenario_file, sets=()) -> str | None:
    """The scenario's own description of the contact it stages (key `contact_class`: none,
    collision or clamping; a `--set contact_class=...` of the run wins, as it does for the
    bridge), None when the file has no such key (or there is no file)."""
    for kv in reversed(list(sets or ())):
        k, eq, v = str(kv).partition("=")
        if eq and k.strip() == "contact_class":
            v = v.strip()
            if v not in CONTACT_CLASSES:
                raise InputError(f"--set contact_class={v}: expected one of {', '.join(CONTACT_CLASSES)}")
            return v
    if not scenario_file:
        return None
    p = Path(scenario_file)
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as e:
        raise InputError(f"{p}: cannot read the scenario ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict) or "contact_class" not in doc:
        return None
    v = doc["contact_class"]
    if v not in CONTACT_CLASSES:
        raise InputError(f"{p}: key 'contact_class': expected one of {', '.join(CONTACT_CLASSES)}, got {v!r}")
    return v


def truth_class(contact: TruthContact, staged: str | None, scenario: str) -> tuple[str | None, str]:
    """(ground-truth contact class, where it came from). The truth alone does not tell a clamp:
    in chain_clamping (seed 1) only chain2_link1 is in contact (78 samples, then the retract), so
    the scenario's `contact_class` decides. A file without the key falls back to its name."""
    if contact.onset_us is None:
        return None, "no contact"
    if staged in ("collision", "clamping"):
        return staged, "scenario contact_class"
    two_bodies = contact.n_bodies_max >= 2
    if staged == "none":   # a contact the scenario did not stage: the truth's bodies alone
        return ("clamping" if two_bodies else "collision"), "truth (scenario contact_class: none)"
    warnings.warn(f"scenario {scenario or '(unnamed)'}: no contact_class key; the contact class is "
                  "taken from the name ('clamp' in it); deprecated: give the scenario contact_class",
                  DeprecationWarning, stacklevel=3)
    return ("clamping" if (two_bodies or "clamp" in scenario) else "collision"), \
        "scenario name (deprecated: the scenario file has no contact_class)"


def isolation(log: Log, onset_us, truth_body, cls_truth) -> dict:
    """The primary method's first contact event (at or after onset) against the ground truth."""
    ev = [c for c in log.contacts if c["primary"]] or [c for c in log.contacts if c["method"] == ORACLE_REF]
    ev = sorted(ev, key=lambda c: c["seq"])
    first = next((c for c in ev if onset_us is None or c["utime"] >= onset_us), ev[0] if ev else None)
    return {
        "predicted": first["body"] if first else None,
        "truth": truth_body,
        "correct": (first["body"] == truth_body) if (first and truth_body) else None,
        "body_confidence": finite(first["body_confidence"]) if first else None,
        "class_predicted": first["contact_class"] if first else None,
        "class_truth": cls_truth,
        "class_correct": (first["contact_class"] == cls_truth) if (first and cls_truth) else None,
        "event_method": first["method"] if first else None,
        "event_s": to_s(first["utime"]) if first else None,
    }


def pipeline(log: Log, sf: dict, mode, wall_s, duration_s) -> dict:
    """Wall time from the runner, latency from the publish stamps in the log."""
    jt = log.joints
    lat = None
    if len(jt["seq"]) and len(sf["seq"]):
        common, i_j, i_c = np.intersect1d(jt["seq"], sf["seq"], return_indices=True)
        if len(common):
            lat = percentiles(sf["mono"][i_c] - jt["mono"][i_j])
    return {"mode": mode, "wall_s": finite(wall_s),
            "realtime_factor": finite(duration_s / wall_s) if wall_s else None,
            "publish_to_safety_us": lat}


def integrity(log: Log, sf: dict) -> dict:
    return {
        "counts": log.counts, "malformed": log.malformed, "duplicates": log.duplicates,
        "truncated": log.truncated,
        "gaps": {"joints": seq_gaps(log.joints["seq"]), "truth": seq_gaps(log.truth["seq"]),
                 "imu": seq_gaps(log.imu["seq"]), "state": seq_gaps(log.state["seq"]),
                 "safety": seq_gaps(sf["seq"])},
        "status": {k: {"state": v["state"], "detail": v["detail"], "counters": v["counters"],
                       "overruns": v.get("overruns"), "cycle_time_us_max": v.get("cycle_time_us_max")}
                   for k, v in log.status.items()},
    }


def missed_contact(log: Log, staged: str | None, contact: TruthContact, scenario: str, scenario_file,
                   sets=()) -> dict | None:
    """A contact scenario (contact_class collision | clamping) whose truth shows no contact is a
    failed run (issue 20): how far the robot stayed from the obstacle, from the true platform poses
    of the log and the scenario's geometry (its file with the run's --set overrides: obstacle,
    true-robot file, body radii; the bodies' segments by the true robot's IK, campaign_geometry).
    None when the scenario stages no contact or the contact happened."""
    if staged not in ("collision", "clamping") or contact.onset_us is not None:
        return None
    from . import campaign_geometry as geo

    out = {"closest_body": None, "clearance_mm": None, "closest_s": None, "end_s": None,
           "speed_at_end_mps": None, "reason": ""}
    tr = log.truth
    where = ""
    if len(tr.get("seq", [])) and "x" in tr:
        x = np.asarray(tr["x"], float).reshape(-1, 3)
        u = np.asarray(tr["utime"], np.int64)
        out["end_s"] = to_s(int(u[-1]))
        xd = np.asarray(tr["xd"], float).reshape(-1, 3)[-1]
        out["speed_at_end_mps"] = finite(float(np.hypot(xd[0], xd[1])))
        try:
            doc = geo.apply_sets(yaml.safe_load(Path(scenario_file).read_text()) or {}, sets)
            ob = doc.get("obstacle") or {}
            if not ob.get("enabled", False):   # the bridge's default: no obstacle
                raise ValueError("obstacle.enabled is false")
            o = np.array(ob["position_m"], float)
            r_ob = float(ob.get("radius_m", 0.05))
            rad = geo.radii(doc)
            chains, _ = geo.load_robot(doc.get("robot", "config/robots/imes_bench_sim.yaml"))
            best = (np.inf, None, None)
            idx = np.unique(np.r_[np.arange(0, len(x), 5), len(x) - 1])   # every 5th sample and the last
            for i in idx:
                segs = geo.bodies_at(chains, x[i])
                for name, (P0, P1) in (segs or {}).items():
                    gap = geo.closest(P0, P1, o)[1] - r_ob - rad["platform" if name == "platform" else name[-5:]]
                    if gap < best[0]:
                        best = (gap, name, int(u[i]))
            if best[1] is not None:
                out.update(closest_body=best[1], clearance_mm=finite(1e3 * best[0]), closest_s=to_s(best[2]))
                still = (out["speed_at_end_mps"] or 0.0) > 0.01
                where = (f": {best[1]} came no closer than {1e3 * best[0]:.0f} mm to the obstacle "
                         f"(at t = {best[2] / 1e6:.2f} s; the run ended at t = {u[-1] / 1e6:.2f} s with the "
                         + ("platform still moving" if still else "platform at rest") + ")")
        except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as e:
            where = f" (the distance to the obstacle is not known: {e})"
    else:
        where = " (the log has no ground truth)"
    out["reason"] = f"contact scenario {scenario or '(unnamed)'} ({staged}) made no contact{where}"
    return out
