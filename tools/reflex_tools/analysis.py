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
  (`not_evaluated`);
- missed contact: a scenario staging a contact (contact_class collision | clamping) whose truth
  shows none is a failed run (`contact.missed`: the closest body, its clearance to the obstacle
  and when, from the true poses; `reflex scenario run` exits 1, issue 20).
"""
from __future__ import annotations

import numpy as np

from . import body_regions
from . import summary as sections
from .logread import Log, LogError, read_log
from .methods import ORACLE, methods as detector_methods
from .paper import SAFETY_FACTOR
# what callers of the analysis use beside analyse(): the summary's schema check and its text
from .checks import validate_summary  # noqa: F401
from .summary_text import one_screen  # noqa: F401

METHODS = detector_methods()  # from config/detector.yaml (methods.py)


def analyse(log: Log | str, scenario: str = "", seed=None, thresholds: dict | None = None,
            mode: str | None = None, wall_s: float | None = None, scenario_file=None, sets=()) -> dict:
    """summary.json for one run. `thresholds` overrides the thresholds recorded in the log
    (method -> [fx, fy, mz]), e.g. to tune offline. `scenario_file`: the run's scenario YAML,
    whose `contact_class` is the ground-truth class of the contact it stages (without the key, or
    without a file, the class falls back to the scenario's name, deprecated). `sets`: the run's
    --set overrides (an obstacle.body_region among them names the ISO/TS 15066 region)."""
    if isinstance(log, str):
        log = read_log(log)
    thresholds = dict(thresholds or {})
    samples, duration_s = sections.extent(log)
    contact = sections.truth_contact(log.truth)
    onset = contact.onset_us
    staged = sections.staged_contact_class(scenario_file, sets)
    cls_truth, cls_source = sections.truth_class(contact, staged, scenario)
    methods = sections.method_results(log, METHODS, thresholds, onset)
    methods[ORACLE] = sections.oracle_result(log.truth, sections.oracle_threshold(log, thresholds), onset)
    reaction, sf = sections.reaction(log, onset)
    return {
        "scenario": scenario, "seed": seed, "duration_s": sections.finite(duration_s), "samples": samples,
        "contact": {"occurred": onset is not None, "onset_s": sections.to_s(onset), "bodies": contact.bodies,
                    "peak_force_n": sections.finite(contact.peak_n), "staged_class": staged,
                    "class_source": cls_source,
                    "iso": body_regions.region_report(sections.finite(contact.peak_n), scenario_file, sets),
                    # a contact scenario without contact: how far it stayed (None: staged none or touched)
                    "missed": sections.missed_contact(log, staged, contact, scenario, scenario_file, sets)},
        "methods": methods, "estimation": sections.estimation(log), "reaction": reaction,
        "isolation": sections.isolation(log, onset, contact.first_body, cls_truth),
        "pipeline": sections.pipeline(log, sf, mode, wall_s, duration_s),
        "log": sections.integrity(log, sf),
    }


def derive_thresholds(log, factor: float = SAFETY_FACTOR, methods=None, skip_s: float = 0.2) -> dict:
    """Thresholds per method from contact-free log(s) (a path, a Log, or a list of them): the
    largest |estimate| per axis times the safety factor (paper V-C: "a safety factor of 2 to the
    maximum estimated external forces"), the first skip_s of sample time of each log left out.
    Computed by `reflex-calib thresholds` (core::ThresholdAccumulator), the one derivation, so the
    suite, the campaign and the C++ tool give the same numbers. LogError (naming the log) when it
    is not a complete log with finite REFLEX_WRENCH estimates after skip_s (of each method asked
    for): thresholds are never derived from an empty, foreign or cut-short recording."""
    logs = log if isinstance(log, (list, tuple)) else [log]
    paths_ = [str(lg.path) if isinstance(lg, Log) else str(lg) for lg in logs]
    res = threshold_tool(paths_, factor=factor, skip_s=skip_s)
    out = {m: v["thresholds"] for m, v in res["methods"].items() if not methods or m in methods}
    lacking = [m for m in methods if m not in out] if methods else ([] if out else ["any method"])
    if lacking:
        what = ", ".join(lacking)
        raise LogError(f"{','.join(paths_)}: no finite REFLEX_WRENCH estimates of {what} after the first "
                       f"{skip_s:g} s of sample time to derive thresholds from", "foreign")
    return out


def threshold_tool(logs: list, factor: float = SAFETY_FACTOR, skip_s: float = 0.2, config=None,
                   out=None) -> dict:
    """Runs `reflex-calib thresholds --json` on `logs` (and --config/--out when given: a complete
    detector config with the thresholds); returns its JSON: {"methods": {m: {"max_abs", "thresholds",
    "samples"}}, "used", ...}, the numbers exact (17 digits). LogError with the tool's message
    (naming the log) when it refuses the input."""
    import json
    import subprocess
    import tempfile
    from pathlib import Path

    from .paths import service_exe

    exe = service_exe("calib")
    if not exe.exists():
        raise SystemExit(f"reflex: {exe} missing, needed to derive thresholds (build it: make build)")
    with tempfile.TemporaryDirectory(prefix="reflex_thr_") as tmp:
        js = Path(tmp) / "thresholds.json"
        cmd = [str(exe), "thresholds", "--log", ",".join(str(p) for p in logs), "--factor", repr(float(factor)),
               "--skip-s", repr(float(skip_s)), "--json", str(js), "--quiet"]
        if config is not None:
            cmd += ["--config", str(config)]
        if out is not None:
            cmd += ["--out", str(out)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            msg = (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[0]
            msg = msg.removeprefix("reflex-calib thresholds: ").removesuffix("; no output written")
            # the file first, as every LogError (calib words a bad log as its other commands do)
            msg = msg.removeprefix("cannot open LCM log ").removeprefix("bad LCM log ")
            msg = msg.removesuffix(" (--allow-truncated reads the complete events of a cut log)")
            if r.returncode == 1:
                kinds = (("no such file", "missing"), ("empty file", "empty"), ("truncated", "truncated"),
                         ("not an LCM log", "not_lcm"), ("corrupt", "corrupt"))
                raise LogError(msg, next((k for s, k in kinds if s in msg), "foreign"))
            raise SystemExit(f"reflex: {' '.join(cmd)}: {msg}")
        return json.loads(js.read_text())
