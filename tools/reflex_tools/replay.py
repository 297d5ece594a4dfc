"""`reflex replay LOG`: plays the measurement channels of a recorded log (REFLEX_JOINTS, REFLEX_IMU, and
REFLEX_TRUTH for the analysis) with lcm-logplayer into freshly started estimator, detector and safety
services inside a private namespace, records their outputs and compares them with the recorded ones:
same detection events at the same sample times, wrenches within 1e-9.

The player (reflex_tools.player: lcm-logplayer's pacing, with each message re-signed for the replay's
keys, docs/security.md) has no lockstep: it plays at the recorded pace times --speed (a lockstep run was
recorded faster than real time, so speed 1 already replays it at that pace). Equality needs
event-driven services that pair inputs by utime; the speeds at which it holds are reported.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from . import analysis, atomic, rtprio
from .launch import Launcher, ProcSpec
from .logread import InputError, check_input_file, read_log, require_channels, scan_log
from .netns import in_netns, isolated_url, write_pidfile
from .paths import CH_IMU, CH_JOINTS, CH_SAFETY, CH_TRUTH, CH_WRENCH, have_services, service_exe
from .scenario import LOGGER_URL_OPTS, logger_spec, with_url_opts

# the channels played (the measurements, and the truth for the analysis), as a regex
INPUTS = "^(" + "|".join((CH_JOINTS, CH_IMU, CH_TRUTH)) + ")$"
TOL = 1e-9


def recorded_run(log_path: Path) -> dict:
    """summary.json's "run" section beside the log ({} without one)."""
    s = log_path.parent / "summary.json"
    if s.exists():
        try:
            return json.loads(s.read_text()).get("run", {}) or {}
        except Exception:
            return {}
    return {}


def recorded_commands(log_path: Path) -> dict:
    """Each recorded service's own argv and its real-time placement: (commands, placement). A run
    recorded before the placement was kept apart has `taskset`/`chrt` in front of its commands:
    they are taken off here and their priority and CPU become the placement."""
    run = recorded_run(log_path)
    cmds, place = {}, dict(run.get("placement") or {})
    for name, argv in (run.get("commands") or {}).items():
        own, legacy = rtprio.own_argv(argv)
        cmds[name] = own
        if name not in place and (legacy["priority"] is not None or legacy["cpu"] is not None):
            place[name] = legacy
    return cmds, place


def replay_placement(specs, place: dict, who: str = "reflex replay", out=sys.stderr) -> dict:
    """The recorded real-time placement on the replay's services where SCHED_FIFO is permitted
    here; otherwise (or with REFLEX_RT_PRIORITY=0) normal scheduling and a note. Returns what was
    applied per service."""
    wanted = {sp.name: place[sp.name] for sp in specs if sp.name in place}
    prios = [v.get("priority") for v in wanted.values() if v.get("priority")]
    if not wanted:
        return {}
    env = os.environ.get("REFLEX_RT_PRIORITY", "").strip()
    ok, why = (False, "REFLEX_RT_PRIORITY=0") if env == "0" else (
        rtprio.sched_fifo_allowed(max(prios)) if prios else (True, ""))
    if not ok:
        listed = ", ".join(f"{n} {v.get('priority')}" for n, v in wanted.items())
        print(f"{who}: note: the recorded run's real-time priorities ({listed}) not applied ({why}); "
              "replaying at normal priority", file=out, flush=True)
        return {}
    allowed = os.sched_getaffinity(0)
    applied = {}
    for sp in specs:
        v = wanted.get(sp.name)
        if not v:
            continue
        cpu = v.get("cpu")
        sp.rt_priority = v.get("priority")
        sp.cpu = cpu if cpu in allowed else None   # another machine may not have that CPU
        applied[sp.name] = {"priority": sp.rt_priority, "cpu": sp.cpu}
    return applied


def compare(orig, rep) -> dict:
    """Differences between the outputs of two logs (orig, rep: logread.Log)."""
    res = {"methods": {}, "ok": True}
    worst = 0.0
    n_common_min = None
    for name, a in orig.methods.items():
        b = rep.methods.get(name)
        if b is None:
            res["methods"][name] = {"missing_in_replay": True}
            res["ok"] = False
            worst = float("inf")
            continue
        common, ia, ib = np.intersect1d(a.seq, b.seq, return_indices=True)
        d = float(np.nanmax(np.abs(a.wrench[ia] - b.wrench[ib]))) if len(common) else float("inf")
        nan_mismatch = int(np.sum(np.isnan(a.wrench[ia]) != np.isnan(b.wrench[ib])))
        res["methods"][name] = {"max_abs_diff": d, "samples_orig": int(len(a.seq)),
                                "samples_replay": int(len(b.seq)), "common": int(len(common)),
                                "nan_mismatch": nan_mismatch}
        worst = max(worst, d)
        n_common_min = len(common) if n_common_min is None else min(n_common_min, len(common))
        if d > TOL or nan_mismatch or len(common) != len(a.seq):
            res["ok"] = False
    # JSON has no Infinity: a method missing from the replay, or one without a common sample,
    # makes the difference undefined (null), and ok is already False
    res["max_wrench_diff"] = worst if np.isfinite(worst) else None
    for m in res["methods"].values():
        if "max_abs_diff" in m and not np.isfinite(m["max_abs_diff"]):
            m["max_abs_diff"] = None
    # state estimate
    sa, sb = orig.state, rep.state
    common, ia, ib = np.intersect1d(sa["seq"], sb["seq"], return_indices=True)
    if len(common):
        res["max_xdd_ekf_diff"] = float(np.nanmax(np.abs(sa["xdd_ekf"][ia] - sb["xdd_ekf"][ib])))
    res["state_samples"] = {"orig": int(len(sa["seq"])), "replay": int(len(sb["seq"])), "common": int(len(common))}
    # detection events: (method, sample) of every contact event
    ev_a = sorted((c["method"], c["seq"]) for c in orig.contacts)
    ev_b = sorted((c["method"], c["seq"]) for c in rep.contacts)
    res["events_orig"] = ev_a
    res["events_replay"] = ev_b
    res["events_equal"] = ev_a == ev_b
    # safety commands: mode per answered sample. Only commands that answer a recorded joint sample
    # count: a realtime safety answers the sample after the last one too (its joints-silence stop
    # once the bridge has ended), which a replay, with that check widened, never sends.
    fa, fb = orig.safety, rep.safety
    if len(orig.joints.get("seq", [])) and len(fa["seq"]):
        last = int(np.max(orig.joints["seq"]))
        beyond = fa["seq"] > last
        if beyond.any():
            res["safety_after_last_sample"] = int(beyond.sum())
            keep = np.nonzero(~beyond)[0]
            fa = {k: (np.asarray(v)[keep] if isinstance(v, np.ndarray) else [v[i] for i in keep])
                  for k, v in fa.items()}
    common, ia, ib = np.intersect1d(fa["seq"], fb["seq"], return_indices=True)
    mism = np.nonzero(fa["mode"][ia] != fb["mode"][ib])[0] if len(common) else []
    res["safety_mode_mismatch"] = int(len(mism)) if len(common) else None
    res["safety_samples"] = {"orig": int(len(fa["seq"])), "replay": int(len(fb["seq"])), "common": int(len(common))}
    if len(mism):
        j = ib[mism[0]]
        res["safety_first_difference"] = {"seq": int(fb["seq"][j]), "replay_mode": int(fb["mode"][j]),
                                          "replay_reason": fb["reason"][j]}
    # the criterion: same detection events at the same samples, wrenches within 1e-9, every
    # sample answered. The safety commands are compared too (safety_equal): they can differ when the
    # replay's timing trips the safety's sample-time lag check, which lockstep never does.
    res["safety_equal"] = bool(len(common) and not len(mism) and len(common) == len(fa["seq"]))
    if not res["events_equal"]:
        res["ok"] = False
    if res["safety_samples"]["common"] != res["safety_samples"]["orig"]:
        res["ok"] = False
    return res


def replay_once(log_path: Path, out: Path, speed: float, detector_config=None, echo=False,
                strict_timing=False) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    url = isolated_url() if in_netns() else None
    if url is None:
        raise SystemExit("reflex replay: must run isolated (default) or inside tools/netns-run")
    write_pidfile(out / "netns.pid")
    cmds, place = recorded_commands(log_path)

    def args_of(svc, drop=()):
        c = cmds.get(svc)
        return list(c[1:]) if c else []

    det_args = args_of("detector")
    if detector_config:
        rest, skip = [], False
        for a in det_args:
            if skip or a == "--config":
                skip = not skip
                continue
            rest.append(a)
        det_args = ["--config", str(detector_config)] + rest
    # the player has no lockstep and its pace is the recording's: the input-timing checks (wall-clock
    # timeouts and the joints' silence, and the safety's joints-vs-wrench sample lag, which lockstep keeps at one sample) only
    # measure the replay's own timing offline, so they are widened unless strict_timing; the other
    # checks (seq gaps, non-finite values, upstream status) stay.
    safety_args = (args_of("safety") or ["--mode", "lockstep"]) + ["--set", "stale_wall_lockstep_us=10000000",
                                                                   "--set", "stale_wall_realtime_us=10000000",
                                                                   "--set", "joints_silence_lockstep_us=10000000",
                                                                   "--set", "joints_silence_realtime_us=10000000"]
    if not strict_timing:
        safety_args += ["--set", "stale_sample_us=10000000"]
    est_args = args_of("estimator") + ["--set", "service.input_timeout_ms=60000"]
    rec = out / "replay.lcmlog"
    specs = [
        logger_spec(rec, with_url_opts(url, LOGGER_URL_OPTS)),
        ProcSpec("safety", str(service_exe("safety")), safety_args, quiet=not echo),
        ProcSpec("detector", str(service_exe("detector")), det_args, quiet=not echo),
        ProcSpec("estimator", str(service_exe("estimator")), est_args, quiet=not echo),
        ProcSpec("player", sys.executable, ["-m", "reflex_tools.player", "--speed", f"{speed:g}", "--channels",
                                            INPUTS.strip("^$"), f"--lcm-url={url}", str(log_path)],
                 ready="none", ends_run=True, quiet=not echo),
    ]
    applied = replay_placement(specs, place)
    launcher = Launcher(specs, lcm_url=url, log_dir=out, ready_timeout_s=20, stop_timeout_s=3, out=sys.stderr)
    launcher.linger_s = 0.5
    t0 = time.monotonic()
    rc = launcher.run()
    wall = time.monotonic() - t0
    return {"speed": speed, "exit_status": rc, "failure": launcher.failed, "wall_s": wall, "log": str(rec),
            "commands": {sp.name: [sp.command] + list(sp.args) for sp in specs}, "placement": applied}


def check_inputs(args):
    """InputError (naming the file and what is wrong) unless the log is a complete LCM log with the
    channels a replay plays (joints, IMU) and, to compare against, the recorded outputs (wrench,
    safety; not needed with --detector-config: tuning offline), and the other inputs are usable."""
    log = scan_log(args.log, [CH_JOINTS, CH_IMU, CH_WRENCH, CH_SAFETY])
    require_channels(log, [CH_JOINTS, CH_IMU], "the replay (the measurements it plays)")
    if not args.detector_config:
        require_channels(log, [CH_WRENCH, CH_SAFETY],
                         "the comparison with the recorded outputs (or give --detector-config)")
    else:
        check_input_file(args.detector_config, "a detector config file")
    for sp in args.speed or []:
        if not (sp > 0 and sp <= 1000):
            raise InputError(f"--speed {sp:g}: expected a playback speed in (0, 1000]")
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError(f"--out {args.out}: exists and is not a directory")


def main_replay(args) -> int:
    check_inputs(args)
    missing = have_services(("estimator", "detector", "safety"))
    if missing:
        print(f"reflex replay: missing service executables {missing}", file=sys.stderr)
        return 2
    log_path = Path(args.log).resolve()
    out = Path(args.out) if args.out else log_path.parent / "replay"
    speeds = args.speed or [1.0, 5.0]
    res = replay_speeds(log_path, out, speeds, detector_config=args.detector_config,
                        strict_timing=args.strict_timing)
    print(format_result(res))
    print(f"replay results: {out / 'replay.json'}")
    return 0 if res["all_equal"] or args.detector_config else 1


def replay_speeds(log_path: Path, out: Path, speeds, detector_config=None, strict_timing=False) -> dict:
    orig = read_log(str(log_path))
    results = []
    for sp in speeds:
        d = out / f"speed_{sp:g}"
        r = replay_once(log_path, d, sp, detector_config=detector_config, strict_timing=strict_timing)
        rep = read_log(r["log"])
        cmp_ = compare(orig, rep)
        r["compare"] = cmp_
        r["equal"] = cmp_["ok"] and r["exit_status"] == 0
        summ = analysis.analyse(rep, scenario=f"replay x{sp:g}")
        r["detections"] = {m: v["detect_s"] for m, v in summ["methods"].items() if v.get("present", True)}
        results.append(r)
    res = {"log": str(log_path), "results": results,
           "equal_at_speeds": [r["speed"] for r in results if r["equal"]],
           "all_equal": all(r["equal"] for r in results), "strict_timing": strict_timing}
    out.mkdir(parents=True, exist_ok=True)
    atomic.write_text(out / "replay.json", json.dumps(res, indent=2, default=str) + "\n")
    return res


def format_result(res: dict) -> str:
    lines = [f"replay of {res['log']}"]
    for r in res["results"]:
        c = r["compare"]
        lines.append(f"  speed {r['speed']:g}: {'EQUAL' if r['equal'] else 'DIFFERENT'}  max |Δwrench| "
                     f"{'undefined' if c['max_wrench_diff'] is None else format(c['max_wrench_diff'], '.3g')}  events {len(c['events_replay'])}/{len(c['events_orig'])} "
                     f"{'same' if c['events_equal'] else 'differ'}  safety samples "
                     f"{c['safety_samples']['replay']}/{c['safety_samples']['orig']} "
                     f"{'same modes' if c['safety_equal'] else 'modes differ'}  wall {r['wall_s']:.1f} s"
                     + (f"  ({r['failure']})" if r["failure"] else ""))
    lines.append(f"equality (events, wrenches within 1e-9) holds at speeds: {res['equal_at_speeds'] or 'none'}; "
                 f"safety commands identical too at: {[r['speed'] for r in res['results'] if r['equal'] and r['compare']['safety_equal']] or 'none'}")
    for r in res["results"]:
        d = r["compare"].get("safety_first_difference")
        if d:
            lines.append(f"  speed {r['speed']:g}: first safety difference at sample {d['seq']}: {d['replay_reason']}")
    return "\n".join(lines)
