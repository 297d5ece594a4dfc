"""Checks of a summary.json: its schema (issue 6, section 2): the keys and types every consumer
(suite, compare, replay, the tests) relies on."""
from __future__ import annotations

from .methods import ORACLE, methods as detector_methods

METHODS = detector_methods()  # from config/detector.yaml (methods.py)

SUMMARY_SCHEMA = {
    "scenario": str, "seed": (int, type(None)), "duration_s": float, "samples": int,
    "contact": {"occurred": bool, "onset_s": (float, type(None)), "bodies": list,
                "peak_force_n": float,
                # a contact scenario without contact (issue 20): closest body, clearance, reason
                "missed": (dict, type(None))},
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
    missed = s.get("contact", {}).get("missed")
    if isinstance(missed, dict) and not (isinstance(missed.get("reason"), str) and missed["reason"]):
        errs.append("contact.missed.reason: expected the reason of the failed run")
    for e in ("ekf", "numeric"):
        est = s.get("estimation", {}).get(e, {})
        for k in ("nrmse", "snr_db"):
            if isinstance(est.get(k), list) and len(est[k]) != 3:
                errs.append(f"estimation.{e}.{k}: expected 3 values")
    return errs
