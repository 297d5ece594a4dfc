"""`reflex campaign run SPEC --out DIR`: many runs of the pipeline over sampled parameters
(docs/campaigns.md), on a local process pool or a Dask cluster, into one results table.

Layout of DIR:
  campaign.json         the spec's hash and path (a different spec in the same DIR is refused)
  spec.yaml             the spec as given
  runs/<id>/            one folder per run: summary.json, result.json, signals.npz (logs with --keep-logs)
  runs/<id>.part-*      a run under way (removed on the next start: that run is done again)
  thresholds.json       the thresholds of the campaign (configured or derived from the contact-free runs)
  results.csv           one row per run and method, rewritten atomically after every finished run

A run is done when runs/<id>/result.json exists: an attempt writes into its own .part folder and
renames it to runs/<id> at its very end, so a kill at any moment leaves either a complete run or
none. Each attempt is its own process (inside its own network namespace for udpm), so parallel
runs never share an LCM group and an interrupted campaign can stop every run it started.
"""
from __future__ import annotations

import csv
import inspect
import io
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np

from . import atomic
from .campaign_spec import FILE_PARAMS, SpecError, load_spec, resolve_file
from .paths import REPO

SKIP_S = 0.2            # [s] start-up left out of contact-free signals (as the thresholds' derivation)
WINDOW_S = 0.25         # [s] contact-run signals kept from the onset on (trade-off recomputation)
DEFAULT_TIMEOUT_S = 900.0
# failures of the machine rather than of the run (a service binary being rebuilt beside the
# campaign, seen): recorded, and done again when the campaign is started again
ENVIRONMENT_ERRORS = ("missing service executables", "reflex-record not found", "Text file busy",
                      "Permission denied: ",   # a binary half-written by its linker (seen)
                      "(build it: make build)")   # a binary removed while the linker replaces it (seen)
INTERRUPTED_RC = (128 + signal.SIGINT, 128 + signal.SIGTERM)   # the launcher's exit status on a signal
CSV_FIXED = ["run_id", "index", "kind", "scenario"]
CSV_TAIL = ["method", "status", "detected", "detection_delay_ms", "threshold", "false_positives",
            "contact_free_s", "onset_s", "peak_force_n", "contact_speed_mps", "contact_body", "expected_body",
            "reaction", "reaction_trigger_s", "stop_ms", "failure_reason"]


def transport_supported() -> list[str]:
    """The transports run_scenario offers: ["udpm"] today, ["udpm", "inproc"] once it takes
    `transport` (scenario.py is another engineer's; looked up, never assumed)."""
    from .scenario import run_scenario

    return ["udpm", "inproc"] if "transport" in inspect.signature(run_scenario).parameters else ["udpm"]


def resolve_transport(want: str) -> str:
    have = transport_supported()
    if want == "auto":
        return "inproc" if "inproc" in have else "udpm"
    if want not in have:
        raise SpecError(f"transport {want!r}: this run_scenario offers {', '.join(have)}")
    return want


# ---------------------------------------------------------------------------------------------
# one run (in its own process)


def _tail(path: Path, n=3) -> str:
    try:
        lines = [l.strip() for l in path.read_text(errors="replace").splitlines() if l.strip()]
    except OSError:
        return ""
    return " | ".join(lines[-n:])


def _failure_reason(d: Path, why: str) -> str:
    """The reason of a failed run: what the runner said, then what the bridge said last (a refused
    trajectory or config names itself there)."""
    for name in ("bridge", "estimator", "detector", "safety"):
        t = _tail(d / f"{name}.log", 2)
        if t and ("error" in t.lower() or "refused" in t.lower() or "expected" in t.lower()):
            return f"{why}; {name}: {t}"[:600]
    return why[:600]


def run_here(task: dict) -> dict:
    """Runs one task in this process (inside a namespace for udpm) into task["attempt_dir"] and
    renames it to task["run_dir"]. Returns the result (also written as result.json)."""
    from .logread import keep_logs, read_log
    from .scenario import run_scenario

    d = Path(task["attempt_dir"])
    d.mkdir(parents=True, exist_ok=True)
    res = {"run_id": task["run_id"], "index": task["index"], "kind": task["kind"], "scenario": task["scenario"],
           "params": task["params"], "seed": task["seed"], "status": "ok", "reason": None,
           "expected_body": task.get("expected_body"), "transport": task["transport"]}
    t0 = time.monotonic()
    try:
        if task.get("geometry_error"):
            raise RuntimeError(task["geometry_error"])
        kw = {"transport": task["transport"]} if len(transport_supported()) > 1 else {}
        with keep_logs() as read:     # the analysis' Log of run.lcmlog, for the signals below
            s = run_scenario(task["scenario"], d, seed=task["seed"], sets=task["sets"], mode=task["mode"],
                             detector_config=task["detector_config_path"],
                             estimator_config=task.get("estimator_config_path"), progress=False,
                             robot=task.get("robot"),
                             max_wall_s=task.get("timeout_s"), **kw)
        res["summary"] = _compact(s)
        if s["run"]["exit_status"] in INTERRUPTED_RC:
            # the runner stopped on our SIGTERM (an interrupted campaign): no result, done again on resume
            raise KeyboardInterrupt
        if s["run"]["exit_status"] != 0:
            res["status"] = "failed"
            res["reason"] = _failure_reason(d, f"run exit status {s['run']['exit_status']}"
                                               + (f" ({s['run']['failure']})" if s["run"].get("failure") else ""))
        elif s["run"].get("status") == "failed":
            # the run ran but failed its scenario (a contact scenario without contact): its reason
            res["status"] = "failed"
            res["reason"] = (s["run"].get("failure") or "run failed")[:600]
        else:
            lg = _log_of(read, d / "run.lcmlog") or read_log(str(d / "run.lcmlog"), allow_truncated=True)
            res.update(_signals(lg, s, task, d))
            if task["kind"] == "free":
                # the run's share of the derivation, while its log exists: reflex-calib thresholds'
                # largest |estimate| per axis and method after SKIP_S (derive() combines the runs)
                from .analysis import threshold_tool

                tool = threshold_tool([d / "run.lcmlog"], factor=1.0, skip_s=SKIP_S)
                res["threshold_max_abs"] = {m: v["max_abs"] for m, v in tool["methods"].items()}
    except (Exception, SystemExit) as e:   # run_scenario ends a refused run with SystemExit
        res["status"] = "failed"
        res["reason"] = _failure_reason(d, f"{type(e).__name__}: {e}")
    if res["status"] != "ok" and any(k in (res["reason"] or "") for k in ENVIRONMENT_ERRORS):
        res["retry"] = True   # the machine's fault, not the run's: done again on the next start
    res["wall_s"] = round(time.monotonic() - t0, 2)
    if not task.get("keep_logs"):
        for f in ("run.lcmlog", "run.lcmlog.stats.json"):
            (d / f).unlink(missing_ok=True)
    atomic.write_text(d / "result.json", json.dumps(res, indent=1, default=str) + "\n")
    final = Path(task["run_dir"])
    if final.exists():
        shutil.rmtree(final)   # an earlier attempt's leftovers without a result
    os.replace(d, final)
    return res


def _log_of(logs: list, path: Path):
    """The Log of `path` among those read (each run's log is read once), or None. A Log read
    without allow_truncated equals one read with it."""
    for lg in logs:
        try:
            if os.path.samefile(lg.path, path):
                return lg
        except OSError:
            continue
    return None


def _compact(s: dict) -> dict:
    """What the table and the report need from summary.json (the summary itself stays in the run folder)."""
    return {"duration_s": s.get("duration_s"), "contact": s.get("contact"),
            "methods": {m: {k: v.get(k) for k in ("detected", "latency_ms", "false_positives", "threshold",
                                                  "peak_abs_estimate", "detect_s")}
                        for m, v in s.get("methods", {}).items()},
            "reaction": {k: s.get("reaction", {}).get(k) for k in ("mode", "trigger_s", "stop_ms", "reason")},
            "isolation": {k: s.get("isolation", {}).get(k) for k in ("truth", "predicted")}}


def _signals(lg, s, task, d: Path) -> dict:
    """Keeps what the trade-off needs when the log is gone (signals.npz): |estimate| per axis and
    method, after the first SKIP_S of a contact-free run, or over WINDOW_S from a contact run's
    onset (with the true projected wrench for the oracle). Also the true speed at contact."""
    arrays = {}
    out = {}
    onset = s["contact"]["onset_s"]
    tr = lg.truth
    for name, ser in lg.methods.items():
        u = ser.utime.astype(np.int64)
        if task["kind"] == "free":
            keep = u - u[0] >= SKIP_S * 1e6 if len(u) else np.zeros(0, bool)
        else:
            if onset is None:
                continue
            o = int(round(onset * 1e6))
            keep = (u >= o) & (u < o + WINDOW_S * 1e6)
        arrays[f"u_{name}"] = u[keep]
        arrays[f"w_{name}"] = np.abs(ser.wrench[keep]).astype(np.float32)
    if task["kind"] == "free":
        u = tr["utime"].astype(np.int64)
        out["contact_free_s"] = float((u[-1] - u[0]) / 1e6 + 1e-3 - SKIP_S) if len(u) else 0.0
    elif onset is not None and len(tr["seq"]):
        u = tr["utime"].astype(np.int64)
        o = int(round(onset * 1e6))
        keep = (u >= o) & (u < o + WINDOW_S * 1e6)
        arrays["u_oracle"] = u[keep]
        arrays["w_oracle"] = np.abs(tr["wext"].reshape(-1, 3)[keep]).astype(np.float32)
        i = int(np.searchsorted(u, o))
        if i < len(u):
            xd = tr["xd"].reshape(-1, 3)[i]
            out["contact_speed_mps"] = float(math.hypot(xd[0], xd[1]))
    if task["kind"] == "contact":
        out["onset_us"] = None if onset is None else int(round(onset * 1e6))
    np.savez_compressed(d / "signals.npz", **arrays)
    return out


def run_job_process(job_file: str, fn, refused_rc=None) -> int:
    """The body of a run's own process (a campaign attempt, a suite job): fn(the job read from its
    JSON file), with SIGTERM raised as KeyboardInterrupt so the run stops its services on the way
    out (exit 128 + SIGTERM). With refused_rc, a run that refuses itself (SystemExit) prints its
    reason and exits refused_rc."""
    job = json.loads(Path(job_file).read_text())

    def term(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, term)
    try:
        fn(job)
    except KeyboardInterrupt:
        return 128 + signal.SIGTERM
    except SystemExit as e:
        if refused_rc is None:
            raise
        print(e, file=sys.stderr)
        return refused_rc
    return 0


def main_worker(argv) -> int:
    """python -m reflex_tools.campaign TASK.json (the attempt's own process)."""
    return run_job_process(argv[0], run_here)


_LIVE: dict = {}          # pid -> Popen of the attempts under way in this process (for interrupts)
_LIVE_LOCK = threading.Lock()


def execute_task(task: dict) -> dict:
    """One attempt of one run as its own process group (udpm: inside a fresh network namespace);
    the same function on the local pool and on a Dask worker. Never raises for a failed run."""
    from .netns import netns_cmd

    d = Path(task["attempt_dir"])
    d.mkdir(parents=True, exist_ok=True)
    tf = d / "task.json"
    tf.write_text(json.dumps(task, indent=1))
    cmd = [sys.executable, "-m", "reflex_tools.campaign", str(tf)]
    if task["transport"] == "udpm":
        cmd = netns_cmd(cmd)
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    env.pop("REFLEX_IN_NETNS", None)
    timeout = task.get("timeout_s") or DEFAULT_TIMEOUT_S
    with open(d.parent / f".{d.name}.out", "w") as logf:
        p = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        with _LIVE_LOCK:
            _LIVE[p.pid] = p
        try:
            rc = p.wait(timeout=timeout + 60)
        except subprocess.TimeoutExpired:
            stop_group(p)
            rc = None
        finally:
            with _LIVE_LOCK:
                _LIVE.pop(p.pid, None)
    out_text = _tail(d.parent / f".{d.name}.out", 4)
    (d.parent / f".{d.name}.out").unlink(missing_ok=True)
    final = Path(task["run_dir"])
    if (final / "result.json").exists() and rc is not None:
        return json.loads((final / "result.json").read_text())
    # the attempt's process died before writing its result: record that as the run's failure
    res = {"run_id": task["run_id"], "index": task["index"], "kind": task["kind"], "scenario": task["scenario"],
           "params": task["params"], "seed": task["seed"], "status": "failed",
           "expected_body": task.get("expected_body"), "transport": task["transport"],
           "reason": ("timeout" if rc is None else f"attempt process exit {rc}") + (f": {out_text}" if out_text else "")}
    if rc is not None and (rc in INTERRUPTED_RC or (rc < 0 and -rc in (signal.SIGTERM, signal.SIGINT, signal.SIGKILL))):
        res["interrupted"] = True   # killed by us (an interrupt): not a result, done again on resume
        return res
    if d.exists():
        atomic.write_text(d / "result.json", json.dumps(res, indent=1) + "\n")
        if final.exists():
            shutil.rmtree(final)
        os.replace(d, final)
    return res


def stop_group(p, grace_s=5.0):
    """SIGTERM to an attempt's process group (its runner stops the services), SIGKILL after grace_s."""
    try:
        os.killpg(p.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        p.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()


# ---------------------------------------------------------------------------------------------
# the campaign


def detector_thresholds(path) -> dict:
    import yaml

    doc = yaml.safe_load(Path(path).read_text()) or {}
    return {m: [float(x) for x in v] for m, v in (doc.get("thresholds") or {}).items()}


def crossing_count(w: np.ndarray, thr) -> int:
    """Rising edges of any |F_i| > thr_i (metrics.detect's false-positive count)."""
    if len(w) == 0:
        return 0
    ex = np.any(w > np.asarray(thr, dtype=np.float32), axis=1)
    return int(np.count_nonzero(ex[1:] & ~ex[:-1]) + (1 if ex[0] else 0))


def first_crossing_ms(u, w, thr, onset_us):
    ex = np.nonzero(np.any(w > np.asarray(thr, dtype=np.float32), axis=1))[0]
    return None if not len(ex) else (int(u[ex[0]]) - onset_us) / 1e3


def load_signals(run_dir: Path) -> dict:
    f = run_dir / "signals.npz"
    if not f.exists():
        return {}
    with np.load(f) as z:
        return {k: z[k] for k in z.files}


def thresholds_of(task: dict, campaign_thr: dict) -> dict:
    """The thresholds a run's detector used (the campaign's, or its own detector_config's)."""
    if task.get("detector_config"):
        return detector_thresholds(resolve_file(task["detector_config"]))
    return campaign_thr


def _g(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return json.dumps([float(f"{x:.6g}") if isinstance(x, float) else x for x in v])
    return str(v)


def rows_for(res: dict, methods: list, campaign_thr: dict, run_dir: Path, task: dict) -> list[dict]:
    base = {"run_id": res["run_id"], "index": res["index"], "kind": res["kind"], "scenario": res["scenario"]}
    for k, v in res["params"].items():
        base[f"p:{k}"] = _g(v)
    out = []
    summ = res.get("summary") or {}
    sig = load_signals(run_dir) if res["kind"] == "free" and res["status"] == "ok" else {}
    thr_run = thresholds_of(task, campaign_thr)
    for m in methods:
        r = dict(base, method=m, status=res["status"], failure_reason=res.get("reason") or "")
        if res["status"] == "ok":
            mm = summ.get("methods", {}).get(m, {})
            c = summ.get("contact") or {}
            rc = summ.get("reaction") or {}
            if res["kind"] == "free":
                t = thr_run.get(m if m != "oracle" else "direct_ekf")
                w = sig.get(f"w_{m}")
                fp = (crossing_count(w, t) if w is not None and t else (0 if m == "oracle" else None))
                r.update(false_positives=fp, contact_free_s=res.get("contact_free_s"), threshold=t,
                         detected="no", reaction=rc.get("mode") or "none")
            else:
                r.update(detected=mm.get("detected"), detection_delay_ms=mm.get("latency_ms"),
                         threshold=mm.get("threshold"), false_positives=mm.get("false_positives"),
                         onset_s=c.get("onset_s"), peak_force_n=c.get("peak_force_n"),
                         contact_speed_mps=res.get("contact_speed_mps"),
                         contact_body=(c.get("bodies") or [None])[0], expected_body=res.get("expected_body"),
                         reaction=rc.get("mode") or "none", reaction_trigger_s=rc.get("trigger_s"),
                         stop_ms=rc.get("stop_ms"))
        out.append({k: _g(v) for k, v in r.items()})
    return out


def write_table(path: Path, rows: list[dict]):
    """results.csv, atomically; rows ordered by run index and the spec's method order (so the table
    is the same whichever worker finished first)."""
    pcols = sorted({k for r in rows for k in r if k.startswith("p:")})
    cols = CSV_FIXED + pcols + CSV_TAIL
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: r.get(c, "") for c in cols})
    atomic.write_text(path, buf.getvalue())


class Progress:
    def __init__(self, total, already, workers, stream=sys.stderr):
        self.total, self.done0, self.workers, self.stream = total, already, workers, stream
        self.done = already
        self.failed = 0
        self.t0 = time.monotonic()

    def update(self, res):
        self.done += 1
        self.failed += res["status"] != "ok"
        n = self.done - self.done0
        el = time.monotonic() - self.t0
        left = self.total - self.done
        eta = el / n * left if n else float("nan")
        what = f"{res['scenario']} #{res['index']} {res['status']}" + (f" ({res['reason'][:120]})" if res.get("reason") else "")
        self.stream.write(f"[campaign] {self.done}/{self.total} done, {self.failed} failed, {left} left, "
                          f"about {_hms(eta)} to go  | {what}\n")
        self.stream.flush()


def _hms(s):
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class _Local:
    """Local pool: threads that each wait for one attempt process (the work is in the processes)."""

    def __init__(self, workers):
        from concurrent.futures import ThreadPoolExecutor

        self.ex = ThreadPoolExecutor(max_workers=workers)

    def submit(self, task):
        return self.ex.submit(execute_task, task)

    def as_completed(self, futs):
        from concurrent.futures import as_completed

        return as_completed(futs)

    def result(self, f):
        return f.result()

    def cancel(self, futs):
        for f in futs:
            f.cancel()
        with _LIVE_LOCK:
            live = list(_LIVE.values())
        for p in live:
            stop_group(p)
        self.ex.shutdown(wait=True, cancel_futures=True)

    def close(self):
        self.ex.shutdown(wait=True)


class _Dask:
    """A Dask distributed cluster (scheduler address): execute_task on its workers. The run
    folders must be on a file system the workers share with this machine."""

    def __init__(self, address):
        from distributed import Client

        self.client = Client(address)
        self.workers = max(1, sum(int(w.get("nthreads", 1)) for w in self.client.scheduler_info()["workers"].values()))

    def submit(self, task):
        return self.client.submit(execute_task, task, pure=False, key=f"reflex-run-{task['run_id']}-{uuid.uuid4().hex[:6]}")

    def as_completed(self, futs):
        from distributed import as_completed

        return as_completed(futs)

    def result(self, f):
        return f.result()

    def cancel(self, futs):
        # the attempts on the workers are interrupted when their futures are cancelled and the
        # workers' processes stop with the client; a killed attempt leaves only a .part folder
        self.client.cancel(list(futs), force=True)
        self.client.close()

    def close(self):
        self.client.close()


def prepare(sp, out: Path, keep_logs: bool, overrides: dict | None = None) -> tuple[list, dict]:
    """Tasks with their paths, the manifest checked or written. overrides (a caller's, e.g. the
    suite's profile): {"sets": [...] for every run, "estimator_config": file, "robot": file}."""
    out.mkdir(parents=True, exist_ok=True)
    overrides = {k: v for k, v in (overrides or {}).items() if v}   # none given: the spec's own hash
    if overrides:
        import hashlib

        h = hashlib.sha256((sp.hash + json.dumps(overrides, sort_keys=True)).encode())
        for k in ("estimator_config", "robot"):
            if overrides.get(k):
                h.update(Path(overrides[k]).read_bytes())
        sp.hash = h.hexdigest()[:16]
    man = out / "campaign.json"
    if man.exists():
        old = json.loads(man.read_text())
        if old.get("spec_hash") != sp.hash:
            raise SpecError(f"{out}: holds campaign {old.get('name')!r} of spec {old.get('spec')} (hash "
                            f"{old.get('spec_hash')}), not {sp.path} (hash {sp.hash}): use another --out, or "
                            "the same spec to resume")
    else:
        atomic.write_text(man, json.dumps({"name": sp.name, "spec": str(sp.path), "spec_hash": sp.hash,
                                           "runs": len(sp.runs), "created": time.strftime("%Y-%m-%dT%H:%M:%S")},
                                          indent=1) + "\n")
        atomic.write_text(out / "spec.yaml", sp.path.read_text())
    runs_dir = out / "runs"
    runs_dir.mkdir(exist_ok=True)
    for p in runs_dir.glob("*.part-*"):       # attempts of an interrupted campaign
        shutil.rmtree(p, ignore_errors=True)
    for p in runs_dir.glob(".*.out"):
        p.unlink(missing_ok=True)
    transport = resolve_transport(sp.transport)
    tasks = []
    for t in sp.runs:
        t = dict(t)
        t.update(mode=sp.mode, transport=transport, keep_logs=keep_logs, timeout_s=sp.timeout_s,
                 run_dir=str(runs_dir / f"{t['index']:05d}_{t['scenario']}_{t['run_id']}"))
        for k in FILE_PARAMS:
            if t.get(k):
                t[f"{k}_path"] = str(resolve_file(t[k]))
        if overrides:
            t["sets"] = list(overrides.get("sets") or []) + list(t["sets"])
            if overrides.get("estimator_config") and not t.get("estimator_config"):
                t["estimator_config_path"] = str(overrides["estimator_config"])
            if overrides.get("robot"):
                t["robot"] = str(overrides["robot"])
        tasks.append(t)
    return tasks, {"transport": transport}


def derive(free_results: list, factor: float, methods_all) -> dict:
    """Thresholds from the contact-free runs: factor x the largest |estimate| per axis after the
    first SKIP_S (paper V-C). Each run's largest |estimate| is `reflex-calib thresholds`' own
    (threshold_max_abs, 17 digits, computed by run_here while the log existed); the maximum over
    the runs times the factor is exactly what the tool gives for all logs at once (max is exact,
    and x factor > 0 commutes with it in floating point)."""
    thr = {}
    for r in free_results:
        if "threshold_max_abs" not in r:
            raise SystemExit(f"reflex campaign: run {r.get('run_id')} has no threshold_max_abs (a result "
                             "from before the one threshold derivation): remove its folder and resume")
        for m, pk in r["threshold_max_abs"].items():
            if m in methods_all and all(x is not None for x in pk):
                thr[m] = [max(a, b) for a, b in zip(thr.get(m, [0.0, 0.0, 0.0]), pk)]
    return {m: [float(factor) * x for x in v] for m, v in thr.items()}


def run_campaign(spec_path, out, scheduler=None, workers=None, keep_logs=False, log=None,
                 overrides: dict | None = None) -> dict:
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    from .methods import methods as all_methods
    from .run_configs import write_detector_config

    sp = load_spec(spec_path)
    out = Path(out)
    tasks, info = prepare(sp, out, keep_logs, overrides)
    done = {}
    for t in tasks:
        f = Path(t["run_dir"]) / "result.json"
        if f.exists():
            r = json.loads(f.read_text())
            if r.get("retry"):
                shutil.rmtree(f.parent, ignore_errors=True)
                continue
            done[t["index"]] = r
    free = [t for t in tasks if t["kind"] == "free"]
    contact = [t for t in tasks if t["kind"] == "contact"]
    no_reaction = out / "detector_no_reaction.yaml"
    write_detector_config({m: [1e8, 1e8, 1e8] for m in all_methods()}, no_reaction)
    cfg_thr = detector_thresholds(REPO / "config" / "detector.yaml")
    for t in free:   # contact-free runs never react: their whole motion is measured
        t["detector_config_path"] = str(no_reaction)
    derived = sp.thresholds["source"] == "contact_free"
    det_cfg = out / "detector_thresholds.yaml"
    for t in contact:
        t.setdefault("detector_config_path", None)
        if derived and not t.get("detector_config"):
            t["detector_config_path"] = str(det_cfg)
    ex = _Dask(scheduler) if scheduler else _Local(workers or os.cpu_count() or 1)
    nworkers = ex.workers if scheduler else (workers or os.cpu_count() or 1)
    log(f"[campaign] {sp.name}: {len(tasks)} runs ({len(free)} contact-free, {len(contact)} contact), "
        f"{len(done)} already done; transport {info['transport']}; "
        + (f"Dask scheduler {scheduler} ({nworkers} worker threads)" if scheduler else f"local pool of {nworkers}"))
    prog = Progress(len(tasks), len(done), nworkers)
    prog.failed = sum(r["status"] != "ok" for r in done.values())
    rows_cache = {}
    campaign_thr = {"thr": cfg_thr}

    def table():
        for i, res in done.items():
            if i not in rows_cache:
                rows_cache[i] = rows_for(res, sp.methods, campaign_thr["thr"], Path(tasks[i]["run_dir"]), tasks[i])
        rows = [r for i in sorted(rows_cache) for r in rows_cache[i]]
        write_table(out / "results.csv", rows)

    def run_batch(batch):
        todo = [t for t in batch if t["index"] not in done]
        futs = {}
        for t in todo:
            t["attempt_dir"] = t["run_dir"] + f".part-{uuid.uuid4().hex[:8]}"
            futs[ex.submit(t)] = t
        try:
            for f in ex.as_completed(list(futs)):
                res = ex.result(f)
                if res.get("interrupted"):
                    continue
                done[res["index"]] = res
                prog.update(res)
                table()
        except BaseException:
            ex.cancel(list(futs))
            raise

    interrupted = {}

    def on_term(signum, frame):
        interrupted["sig"] = signum
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, on_term)
    try:
        if derived:
            run_batch(free)
            ok = [done[t["index"]] for t in free if done[t["index"]]["status"] == "ok"]
            if not ok:
                raise SystemExit(f"reflex campaign: no contact-free run succeeded: no thresholds to derive "
                                 f"(see {out / 'runs'})")
            thr = derive(ok, sp.thresholds["factor"], all_methods())
            write_detector_config(thr, det_cfg)
            campaign_thr["thr"] = thr
            rows_cache.clear()
            table()
            run_batch(contact)
        else:
            run_batch(free + contact)
        table()
    except KeyboardInterrupt:
        log(f"[campaign] interrupted: {len(done)} of {len(tasks)} runs done and in {out / 'results.csv'}; "
            "start the same command again to resume")
        raise
    finally:
        signal.signal(signal.SIGTERM, old)
        try:
            ex.close()
        except Exception:
            pass
    atomic.write_text(out / "thresholds.json", json.dumps(
        {"source": sp.thresholds["source"], "factor": sp.thresholds["factor"] if derived else None,
         "contact_free_runs": len([1 for t in free if done.get(t["index"], {}).get("status") == "ok"]),
         "thresholds": campaign_thr["thr"]}, indent=1) + "\n")
    failed = [r for r in done.values() if r["status"] != "ok"]
    env = [r for r in failed if r.get("retry")]
    log(f"[campaign] finished: {len(done)} runs, {len(failed)} failed; table {out / 'results.csv'}"
        + (f"; {len(env)} of them for the machine's reasons (e.g. a service binary missing): start the same "
           "command again to do them again" if env else ""))
    return {"done": len(done), "failed": len(failed), "runs": len(tasks), "table": out / "results.csv",
            "thresholds": campaign_thr["thr"], "results": [done[i] for i in sorted(done)],
            "tasks": tasks}


if __name__ == "__main__":
    sys.exit(main_worker(sys.argv[1:]))
