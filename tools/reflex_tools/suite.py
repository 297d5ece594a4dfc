"""`reflex scenario suite`: contact_free_rectangle first, thresholds from it (factor 2 per method,
paper V-C), then the four contact scenarios with those thresholds; DIR/report.md with the paper's
tables beside ours."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from . import analysis, atomic
from .paths import REPO
from .scenario import CONTACT_FREE, CONTACT_SCENARIOS, run_scenario

from .methods import DIRECT, ORACLE, label, mo_methods

MO = mo_methods()  # from config/detector.yaml (methods.py)
TABLE_COLS = MO + DIRECT + [ORACLE]
COL_HEAD = {c: label(c) for c in TABLE_COLS}
from .paper import ISO_MAX, ISO_MIN, ISO_UPPER_LIMB, PAPER_SIM, PAPER_T2, PAPER_T3, PAPER_THR, ROW_NAME  # noqa: E402,F401


def _fmt(v, p=0, dash="–"):
    if v is None:
        return dash
    return f"{v:.{p}f}"


def _mean(vals):
    vals = [v for v in vals if v is not None]
    return float(np.mean(vals)) if vals else None


HOLDOUT_SEED0 = 1001  # held-out contact-free seeds start here: never among the deriving ones


from .run_configs import free_sets, write_detector_config  # noqa: E402,F401  (the campaign uses them too)


ASSUMED_ROBOT = REPO / "config" / "robots" / "imes_bench.yaml"
EXCITATION = "excitation_ident"


def calibrated_robot(out: Path, sets, mode: str, echo: bool, log=print, runner=None) -> tuple[Path, dict]:
    """What a user of the bench would do: record the identification excitation, identify the
    dynamics and the IMU mounting with reflex-calib, and merge both into the robot file the
    estimator and the detector assume. Returns the file and what the identification reported."""
    import subprocess

    from .paths import service_exe

    d = out / EXCITATION
    msg = f"== {EXCITATION} (excitation for the calibration) -> {d}"
    if runner is None:
        log(msg)
        s = run_scenario(EXCITATION, d, sets=sets, mode=mode, echo=echo)
    else:
        s = runner.run([(dict(name=EXCITATION, out=d, sets=sets, mode=mode, echo=echo), msg)])[0]
    if s["run"]["exit_status"] != 0:
        raise SystemExit(f"reflex suite: the excitation run {d} failed (exit {s['run']['exit_status']})")
    logf = str(d / "run.lcmlog")
    frag = {}
    for what, extra in (("dynamics", ["--torque-hold", "auto"]), ("imu", ["--bias", "--time-offset"])):
        dst = d / f"calib_{what}.yaml"
        cmd = [str(service_exe("calib")), what, "--log", logf, "--robot", str(ASSUMED_ROBOT), "--out", str(dst)] + extra
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        (d / f"calib_{what}.txt").write_text(r.stdout + r.stderr)
        if r.returncode != 0:
            raise SystemExit(f"reflex suite: reflex-calib {what} failed (exit {r.returncode}): "
                             f"{(r.stderr or r.stdout).strip()[-400:]}")
        frag[what] = yaml.safe_load(dst.read_text())
        log(f"   reflex-calib {what}: {dst}")
    from .config_merge import merge_files   # the same merge as `reflex config merge`

    robot = out / "robot_calibrated.yaml"
    name = (yaml.safe_load(ASSUMED_ROBOT.read_text()) or {}).get("name", "robot") + "_calibrated"
    merge_files(ASSUMED_ROBOT, [d / "calib_dynamics.yaml", d / "calib_imu.yaml"], robot,
                header=f"# {ASSUMED_ROBOT.name} with the dynamics and IMU mounting identified by reflex-calib "
                       f"from {logf} (reflex scenario suite)\n", sets={"name": name})
    return robot, {"dynamics": frag["dynamics"]["dynamics"], "imu": frag["imu"]["imu"]}


def run_suite(out, seeds: int = 1, mode: str = "lockstep", scenarios=None, sets=(), factor: float = 2.0,
              figures_on: bool = True, echo: bool = False, log=print, profile: str = "ideal",
              protocol: str = "reaction", free_seconds: float | None = None, holdout_seeds: int = 0,
              calibrate: bool = False, estimator_config=None, free_campaign=None, workers=None,
              scheduler=None, transport: str = "udpm", progress: bool = True) -> dict:
    """profile: sim.profile of every run (docs/bench-profile.md); protocol "paper": the lowest MO
    gain starts the reactions of the contact runs; free_seconds: length of each contact-free run
    the thresholds come from; holdout_seeds: further contact-free runs with other seeds, checked
    for false positives with the derived thresholds."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    seed_list = [None] if seeds <= 1 else list(range(1, seeds + 1))
    scenarios = scenarios or CONTACT_SCENARIOS
    sets = list(sets) + ([f"sim.profile={profile}"] if profile != "ideal" else [])
    contact_svc = {}
    if protocol == "paper":
        from .methods import paper_protocol_primary

        p = paper_protocol_primary()
        contact_svc = {"detector": [f"primary_method={p}"]}  # the safety reacts to the detector's
    runs = {"free": [], "contact": {}, "holdout": [], "profile": profile, "protocol": protocol}
    robot = None  # the services' default robot file
    # The runs of each phase do not depend on one another: one batch each (contact-free and UKF
    # runs; then held-out and contact runs with the derived thresholds), one after the other or on
    # the campaign runner's executor (suite_parallel.py), the summaries in the order given.
    from .suite_parallel import SuiteRunner

    runner = SuiteRunner(workers=workers, scheduler=scheduler, transport=transport, log=log, progress=progress)
    if calibrate:
        robot, runs["calibration"] = calibrated_robot(out, sets, mode, echo, log, runner=runner)
    # 1. contact-free run(s) -> thresholds. They run with thresholds no estimate reaches: the
    # detector's estimates do not depend on them, and a reaction on the shipped thresholds (set for
    # another profile or estimator) would cut the contact-free motion short (seen: the paper's
    # filter in the bench profile retracted at 0.73 s, and the estimates while it held grew to
    # 600 N, which became the thresholds).
    from .methods import methods as all_methods

    no_reaction = out / "detector_no_reaction.yaml"
    write_detector_config({m: [1e8, 1e8, 1e8] for m in all_methods()}, no_reaction)
    thr_all = {}
    if free_campaign:
        thr_all = _thresholds_from_campaign(free_campaign, out, runs, sets, factor, robot, estimator_config,
                                            workers, scheduler, log)
    batch = []
    for seed in ([] if free_campaign else seed_list):
        d = out / (CONTACT_FREE + ("" if seed is None else f"_s{seed}"))
        batch.append(("free", dict(name=CONTACT_FREE, out=d, seed=seed, sets=sets + free_sets(free_seconds), mode=mode,
                                   echo=echo, robot=robot, estimator_config=estimator_config,
                                   detector_config=no_reaction),
                      f"== {CONTACT_FREE} seed {seed if seed is not None else 'default'} -> {d}"))
    # the same contact-free motion with the unscented filter (ekf.kind = ukf), for the accuracy
    # table only (thresholds and contact runs use the services' default filter)
    for seed in seed_list:
        d = out / (CONTACT_FREE + "_ukf" + ("" if seed is None else f"_s{seed}"))
        batch.append(("free_ukf", dict(name=CONTACT_FREE, out=d, seed=seed, sets=sets + free_sets(free_seconds),
                                       mode=mode, echo=echo, svc_sets={"estimator": ["ekf.kind=ukf"]}, robot=robot,
                                       estimator_config=estimator_config, detector_config=no_reaction),
                      f"== {CONTACT_FREE} with the UKF, seed {seed if seed is not None else 'default'} -> {d}"))
    for (kind, kw, _), s in zip(batch, runner.run([(kw, msg) for _, kw, msg in batch])):
        runs.setdefault(kind, []).append((Path(kw["out"]), s))
    if not free_campaign:
        # all seeds' logs in one derivation (reflex-calib thresholds, the one implementation)
        thr_all = analysis.derive_thresholds([str(d / "run.lcmlog") for d, _ in runs["free"]], factor=factor)
    if not thr_all:
        raise SystemExit("reflex suite: the contact-free run recorded no wrench estimates (REFLEX_WRENCH)")
    thr_all = {m: [float(x) for x in v] for m, v in thr_all.items()}
    # The derivation runs' false positives against the derived thresholds (their own were unreachable).
    from .logread import read_log

    for i, (d, s) in enumerate([] if free_campaign else runs["free"]):
        re = analysis.analyse(read_log(str(d / "run.lcmlog"), allow_truncated=True), scenario=s["scenario"],
                              seed=s["seed"], mode=mode, thresholds=thr_all)
        s["methods"] = re["methods"]
    det_cfg = out / "detector_thresholds.yaml"
    write_detector_config(thr_all, det_cfg)
    atomic.write_text(out / "thresholds.json", json.dumps(thr_all, indent=2) + "\n")
    log("thresholds (factor %.1f): " % factor + ", ".join(f"{m} {v[0]:.1f}/{v[1]:.1f} N {v[2]:.2f} Nm"
                                                          for m, v in thr_all.items()))
    # held-out contact-free runs: seeds the thresholds did not see
    batch = []
    for seed in range(HOLDOUT_SEED0, HOLDOUT_SEED0 + holdout_seeds):
        d = out / f"{CONTACT_FREE}_holdout_s{seed}"
        batch.append(("holdout", dict(name=CONTACT_FREE, out=d, seed=seed, sets=sets + free_sets(free_seconds),
                                      mode=mode, detector_config=det_cfg, echo=echo, robot=robot,
                                      estimator_config=estimator_config),
                      f"== {CONTACT_FREE} held out, seed {seed} -> {d}"))
    # 2. contact scenarios with those thresholds
    import os

    sdir = Path(os.environ.get("REFLEX_SCENARIO_DIR", REPO / "config" / "scenarios"))
    missing = [n for n in scenarios if not (sdir / f"{n}.yaml").exists() and not Path(n).exists()]
    for n in missing:
        log(f"!! scenario {n} not available ({sdir / (n + '.yaml')} missing): left out of the report")
    for name in [n for n in scenarios if n not in missing]:
        for seed in seed_list:
            d = out / (name + ("" if seed is None else f"_s{seed}"))
            batch.append((name, dict(name=name, out=d, seed=seed, sets=sets, mode=mode, detector_config=det_cfg,
                                     echo=echo, svc_sets=contact_svc, robot=robot, estimator_config=estimator_config),
                          f"== {name} seed {seed if seed is not None else 'default'} -> {d}"))
    for (kind, kw, _), s in zip(batch, runner.run([(kw, msg) for _, kw, msg in batch],
                                                  after=lambda s: s["scenario"] != CONTACT_FREE and
                                                  log(analysis.one_screen(s)))):
        if kind == "holdout":
            runs["holdout"].append((Path(kw["out"]), s))
        else:
            runs["contact"].setdefault(kind, []).append((Path(kw["out"]), s))
    # 3. figures and report
    figs = {}
    if figures_on:
        from .report import figures

        for d, s in ([] if free_campaign else runs["free"][:1]) + [v[0] for v in runs["contact"].values()]:
            try:
                figs[s["scenario"]] = [p.relative_to(out) for p in figures(str(d / "run.lcmlog"), d, s)]
            except Exception as e:  # a figure must never lose the report
                log(f"figure for {d} failed: {e}")
    md, checks = report_md(runs, thr_all, factor, figs, mode, time.monotonic() - t0)
    if missing:
        md += "\n## Not run\n\n" + "\n".join(f"- {n}: no scenario file" for n in missing) + "\n"
        checks.update({f"scenario_available:{n}": False for n in missing})
    (out / "report.md").write_text(md)
    summary = {"thresholds": thr_all, "checks": checks,
               "runs": {"free": [str(d) for d, _ in runs["free"]],
                        "holdout": [str(d) for d, _ in runs["holdout"]],
                        "contact": {k: [str(d) for d, _ in v] for k, v in runs["contact"].items()}}}
    (out / "suite.json").write_text(json.dumps(summary, indent=2) + "\n")
    # a run ended normally: exit 0 and not marked failed (a contact scenario that made no contact)
    def ended_ok(s):
        return s["run"]["exit_status"] == 0 and s["run"].get("status") != "failed"

    ok = not missing and all(ended_ok(s) for _, s in runs["free"] + runs["holdout"]) and all(
        ended_ok(s) for v in runs["contact"].values() for _, s in v)
    return {"ok": ok, "report": out / "report.md", "markdown": md, "checks": checks, "runs": runs,
            "thresholds": thr_all}


def _thresholds_from_campaign(spec, out: Path, runs: dict, sets, factor, robot, estimator_config, workers,
                              scheduler, log) -> dict:
    """Thresholds from a campaign of contact-free runs: factor x the largest |estimate| per axis over
    all of them (after each run's first 0.2 s); their false positives against those thresholds from
    the signals each run kept. Fills runs["free"] with (run folder, summary) and runs["free_campaign"]."""
    from .campaign import crossing_count, derive, load_signals, run_campaign
    from .campaign_spec import load_spec
    from .methods import methods as all_methods

    sp = load_spec(spec)
    if sp.scenarios or not sp.free:
        raise SystemExit(f"reflex suite: --free-campaign {spec}: expected a spec of contact-free runs only "
                         "(a contact_free section, no contact scenarios)")
    cdir = out / "free_campaign"
    log(f"== campaign of {len(sp.free['seeds'])} contact-free runs ({spec}) -> {cdir}")
    res = run_campaign(spec, cdir, workers=workers, scheduler=scheduler, log=log,
                       overrides={"sets": list(sets), "estimator_config": estimator_config, "robot": robot})
    ok = [r for r in res["results"] if r["status"] == "ok"]
    if not ok:
        raise SystemExit(f"reflex suite: no contact-free run of {cdir} succeeded: no thresholds")
    thr = derive(ok, factor, all_methods())
    by_index = {t["index"]: t for t in res["tasks"]}
    for r in ok:
        d = Path(by_index[r["index"]]["run_dir"])
        s = json.loads((d / "summary.json").read_text())
        sig = load_signals(d)
        for m, v in s["methods"].items():
            if f"w_{m}" in sig and m in thr:
                v["false_positives"] = crossing_count(sig[f"w_{m}"], thr[m])
                v["first_fp_s"] = None
        s["contact_free_s"] = r["contact_free_s"]
        runs["free"].append((d, s))
    runs["free_campaign"] = {"spec": str(spec), "dir": str(cdir), "runs": len(res["results"]), "ok": len(ok),
                             "seconds": sum(r["contact_free_s"] for r in ok)}
    return thr


def report_md(runs, thr, factor, figs, mode, wall_s):
    L = []
    checks = {}
    free = [s for _, s in runs["free"]]
    contact = runs["contact"]
    L.append("# reflex scenario suite: contact detection on the simulated 3-RRR bench\n")
    L.append(f"Mode {mode}; {len(free)} contact-free run(s), {sum(len(v) for v in contact.values())} contact "
             f"run(s); suite wall time {wall_s:.0f} s. Every number below is computed from the recorded "
             "LCM logs by `reflex_tools.analysis` (ground truth on REFLEX_TRUTH, estimates on REFLEX_STATE "
             "/ REFLEX_WRENCH, reactions on REFLEX_SAFETY). Paper figures in parentheses; the paper's "
             "Table II is from the real bench, our runs are the simulation.\n")
    L.append(f"Simulated robot: profile `{runs.get('profile', 'ideal')}` (docs/bench-profile.md); reaction "
             f"protocol `{runs.get('protocol', 'reaction')}`"
             + (" (the lowest MO gain starts the reaction, as on the paper's bench, so every method's "
                "detection is measured)" if runs.get("protocol") == "paper" else
                " (the primary method starts the reaction; a slower method may never see the contact)")
             + ".\n")
    cal = runs.get("calibration")
    if cal:
        L.append("Robot file of the estimator and the detector: identified by `reflex-calib` from the "
                 f"`{EXCITATION}` run in the same profile (dynamics θ1..θ5 {cal['dynamics']['inertial']}, "
                 f"IMU (E)p_S {cal['imu']['position_m']} m, φ_xyz {cal['imu']['euler_xyz_deg']} deg; "
                 "`robot_calibrated.yaml`), not the simulator's true file.\n")
    fc = runs.get("free_campaign")
    src = (f"over the {fc['ok']} contact-free runs of the campaign `{fc['spec']}` ({fc['seconds'] / 60:.1f} min of "
           f"motion after each run's first 0.2 s; `{fc['dir']}`, `reflex campaign report` for its distributions)"
           if fc else f"in {len(free)} `contact_free_rectangle` run(s) of {sum(s['duration_s'] for s in free):.1f} s")
    L.append(f"Thresholds: {factor:g} × the largest |estimate| per axis {src} "
             "(paper V-C: safety factor 2). Detection duration Δt_det = first sample whose estimate "
             "crosses a threshold − first ground-truth sample with contact force > 0.\n")

    # Table II
    L.append("## Table II: detection duration Δt_det [ms]\n")
    L.append("| | " + " | ".join(COL_HEAD[c] for c in TABLE_COLS) + " |")
    L.append("|---" * (len(TABLE_COLS) + 1) + "|")

    def thr_cell(c, i):
        ours = thr.get(c if c != "oracle" else "direct_ekf")
        v = None
        if ours:
            v = max(ours[0], ours[1]) if i == 0 else ours[2]
        paper = PAPER_THR.get(c)
        pv = None if paper is None else paper[0 if i == 0 else 1]
        s = _fmt(v, 1 if i == 0 else 2)
        return s + (f" ({pv:g})" if pv is not None else "")

    L.append("| Threshold force [N] (max of x, y) | " + " | ".join(thr_cell(c, 0) for c in TABLE_COLS) + " |")
    L.append("| Threshold moment [Nm] | " + " | ".join(thr_cell(c, 1) for c in TABLE_COLS) + " |")
    lat = {}
    for name, lst in contact.items():
        row = []
        for c in TABLE_COLS:
            vals = [s["methods"].get(c, {}).get("latency_ms") for _, s in lst]
            det = [s["methods"].get(c, {}).get("detected") for _, s in lst]
            v = _mean(vals)
            lat[(name, c)] = v
            cell = _fmt(v, 0 if len(lst) == 1 else 1)
            if len(lst) > 1 and v is not None and not all(det):
                cell += f" ({sum(bool(x) for x in det)}/{len(det)} det.)"
            p = PAPER_T2.get(name, {})
            if c in p:
                cell += f" ({_fmt(p[c])})"
            if c == "direct_ekf" and name in PAPER_SIM:
                cell += f" [sim {PAPER_SIM[name]}]"
            row.append(cell)
        L.append(f"| {ROW_NAME.get(name, name)} | " + " | ".join(row) + " |")
    L.append("\n“–”: not detected. Oracle: the true projected wrench (eq. 2) against the direct_ekf "
             "threshold, the physical limit of any method with these thresholds.\n")

    # Table III
    L.append("## Table III: reduction of direct_ekf against mo_k135\n")
    L.append("| | " + " | ".join(ROW_NAME.get(n, n) for n in contact) + " |")
    L.append("|---" * (len(contact) + 1) + "|")
    mo = [lat.get((n, "mo_k135")) for n in contact]
    dr = [lat.get((n, "direct_ekf")) for n in contact]
    p3 = [PAPER_T2.get(n, {}) for n in contact]
    L.append("| Δt_det,MO k=135 [ms] | " + " | ".join(f"{_fmt(a)} ({_fmt(p.get('mo_k135'))})"
                                                     for a, p in zip(mo, p3)) + " |")
    L.append("| Δt_det,IMU [ms] | " + " | ".join(f"{_fmt(a)} ({_fmt(p.get('direct_ekf'))})"
                                                for a, p in zip(dr, p3)) + " |")
    red = []
    for n, a, b in zip(contact, mo, dr):
        if a is not None and b is not None and a > 0:
            r = 100.0 * (a - b) / a
        elif a is None and b is not None:
            r = 100.0   # the MO did not detect at all
        else:
            r = None
        red.append(r)
        checks[f"faster_than_mo_k135:{n}"] = (b is not None) and (a is None or b < a)
        checks[f"reduction_ge_paper:{n}"] = (r is not None and r >= PAPER_T3.get(n, 0))
    L.append("| **Reduction [%]** | " + " | ".join(
        f"**{_fmt(r)}** ({PAPER_T3.get(n, '–')})" for n, r in zip(contact, red)) + " |")
    L.append("\nReduction = (Δt_MO − Δt_IMU) / Δt_MO; 100 % when the direct method detects on the onset sample "
             "itself (0 ms) or the MO does not detect at all.\n")

    # Estimation
    L.append("## Estimation of the platform acceleration (contact-free rectangle)\n")
    L.append("NRMSE = RMSE / range of the true signal; SNR = 10 log10(Σy² / Σ(y−ŷ)²); axes x, y, φ. "
             "Paper (simulation, IV-C): EKF NRMSE < 0.012 and SNR ≥ 25 dB; numeric 0.09 and 8 dB.\n")
    L.append("| estimator | NRMSE x | NRMSE y | NRMSE φ | SNR x [dB] | SNR y [dB] | SNR φ [dB] | paper | meets paper |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    free_ukf = [s for _, s in runs.get("free_ukf", [])]
    rows = [("ekf", free, "EKF (IMU + encoders)", "< 0.012 / ≥ 25 dB"),
            ("numeric", free, "numeric (2× diff + 20 Hz low-pass)", "0.09 / 8 dB")]
    if free_ukf:
        rows.insert(1, ("ekf", free_ukf, "UKF (same model, sigma-point update)", "–"))
        # the row is the UKF's only if the estimator says so (state_t.filter_kind)
        checks["ukf_row_is_the_ukf"] = all(s["estimation"].get("filter", {}).get("kind") == "ukf"
                                           for s in free_ukf)
    for key, src, label, paper in rows:
        n = [_mean([s["estimation"][key]["nrmse"][i] for s in src]) for i in range(3)]
        sn = [_mean([s["estimation"][key]["snr_db"][i] for s in src]) for i in range(3)]
        if key == "ekf" and src is free:
            meets = all(v is not None and v < 0.012 for v in n[:2]) and all(v is not None and v >= 25 for v in sn[:2])
            checks["ekf_nrmse_lt_0.012_snr_ge_25"] = meets
            m = "yes (x, y)" if meets else "no"
        else:
            m = "–"
        L.append(f"| {label} | " + " | ".join(_fmt(v, 4) for v in n) + " | " +
                 " | ".join(_fmt(v, 1) for v in sn) + f" | {paper} | {m} |")
    L.append("\nThe paper states its figures for the translational axes (Fig. 4 shows x and y).\n")

    # False positives
    L.append("## False positives\n")
    L.append("| run | " + " | ".join(COL_HEAD[c] for c in TABLE_COLS) + " |")
    L.append("|---" * (len(TABLE_COLS) + 1) + "|")
    if fc:   # one row for the campaign, and its rate per hour
        hours = fc["seconds"] / 3600.0
        n = {c: sum(s["methods"].get(c, {}).get("false_positives", 0) for s in free) for c in TABLE_COLS}
        L.append(f"| campaign: {fc['ok']} contact-free runs, {fc['seconds'] / 60:.1f} min | "
                 + " | ".join(str(n[c]) for c in TABLE_COLS) + " |")
        L.append("| per hour | " + " | ".join(f"{n[c] / hours:.1f}" if hours else "–" for c in TABLE_COLS) + " |")
    for s in ([] if fc else free):
        L.append(f"| {s['scenario']} seed {s['seed']} ({s['duration_s']:.1f} s) | " +
                 " | ".join(str(s["methods"].get(c, {}).get("false_positives", "–")) for c in TABLE_COLS) + " |")
    for name, lst in contact.items():
        L.append(f"| {name} (before onset) | " + " | ".join(
            str(sum(s["methods"].get(c, {}).get("false_positives", 0) for _, s in lst)) for c in TABLE_COLS) + " |")
    fp_at = sorted({round(s["methods"][c]["first_fp_s"], 3) for s in free + [x for _, v in contact.items() for _, x in v]
                    for c in TABLE_COLS if s["methods"].get(c, {}).get("first_fp_s") is not None})
    L.append("\nThe thresholds come from the contact-free run after its first 0.2 s (filters settling at "
             "rest, as `reflex-calib thresholds --skip-s 0.2`), so a crossing there counts "
             "as a false positive; the contact runs before onset are independent data."
             + (f" First false-positive crossings at sample time [s]: {fp_at}." if fp_at else "") + "\n")
    hold = [x for _, x in runs.get("holdout", [])]
    if hold:
        L.append(f"Held-out contact-free runs (seeds {hold[0]['seed']}..{hold[-1]['seed']}, "
                 f"{sum(x['duration_s'] for x in hold):.0f} s in all, not used for the thresholds):\n")
        L.append("| run | " + " | ".join(COL_HEAD[c] for c in TABLE_COLS) + " |")
        L.append("|---" * (len(TABLE_COLS) + 1) + "|")
        for x in hold:
            L.append(f"| held out seed {x['seed']} ({x['duration_s']:.1f} s) | " +
                     " | ".join(str(x["methods"].get(c, {}).get("false_positives", "–")) for c in TABLE_COLS) + " |")
        L.append("")
        checks["holdout_no_false_positives_direct_ekf"] = all(
            x["methods"]["direct_ekf"]["false_positives"] == 0 for x in hold)
    checks["no_false_positives_direct_ekf"] = all(
        s["methods"]["direct_ekf"]["false_positives"] == 0 for v in contact.values() for _, s in v)

    # Peak force vs ISO/TS 15066
    L.append("## Contact force vs ISO/TS 15066\n")
    L.append(f"ISO/TS 15066 (cited by the paper): permitted transient and quasi-static contact forces "
             f"{ISO_MIN:.0f}–{ISO_MAX:.0f} N depending on the body region; upper limbs quasi-static "
             f"{ISO_UPPER_LIMB[0]:.0f}–{ISO_UPPER_LIMB[1]:.0f} N. Peak = largest true contact force of the run "
             + ("(reaction by the lowest MO gain: the paper's protocol, so the peaks are those of the slowest "
                "detector). " if runs.get("protocol") == "paper" else "(reaction by the primary method, direct_ekf). ")
             + "Force at detection = true contact force at the "
             "sample each method detects (what the reaction could start from with that method).\n")
    L.append("| scenario | peak force [N] | below 110 N | reaction | stop after detection [ms] | "
             + " | ".join(f"F at det. {COL_HEAD[c]} [N]" for c in ("direct_ekf", "direct_numeric", "mo_k135",
                                                                   "mo_k20", "oracle")) + " |")
    L.append("|---" * 10 + "|")
    for name, lst in contact.items():
        d, s = lst[0]
        peak = _mean([x["contact"]["peak_force_n"] for _, x in lst])
        r = s["reaction"]
        cells = []
        for c in ("direct_ekf", "direct_numeric", "mo_k135", "mo_k20", "oracle"):
            cells.append(_fmt(_mean([force_at(dd, x, c) for dd, x in lst]), 1))
        checks[f"peak_below_iso_min:{name}"] = peak is not None and peak < ISO_MIN
        L.append(f"| {name} | {_fmt(peak, 1)} | {'yes' if peak is not None and peak < ISO_MIN else 'no'} | "
                 f"{r['mode'] or '–'} → {r.get('final_mode') or '–'} | {_fmt(r.get('stop_ms'), 0)} | "
                 + " | ".join(cells) + " |")
    L.append("")

    # Isolation / classification
    L.append("## Isolation and classification (primary method's contact event vs ground truth)\n")
    L.append("| scenario | truth body | predicted body | confidence | truth class | predicted class | correct |")
    L.append("|---|---|---|---|---|---|---|")
    n_iso = n_iso_ok = n_cls = n_cls_ok = 0
    for name, lst in contact.items():
        for _, s in lst:
            i = s["isolation"]
            if i["truth"] is not None:
                n_iso += 1
                n_iso_ok += bool(i.get("correct"))
            if i.get("class_truth") is not None:
                n_cls += 1
                n_cls_ok += bool(i.get("class_correct"))
            L.append(f"| {name} | {i['truth'] or '–'} | {i['predicted'] or '–'} | {_fmt(i.get('body_confidence'), 2)} | "
                     f"{i.get('class_truth') or '–'} | {i.get('class_predicted') or '–'} | "
                     f"{'body ' + ('yes' if i.get('correct') else 'no')}, class {'yes' if i.get('class_correct') else 'no'} |")
    L.append(f"\nIsolation accuracy {n_iso_ok}/{n_iso}; classification accuracy {n_cls_ok}/{n_cls}. "
             "(The paper does not isolate or classify; its earlier work isolates with the MO.)\n")
    checks["isolation_all_correct"] = n_iso > 0 and n_iso_ok == n_iso

    # Pipeline
    L.append("## Pipeline\n")
    L.append("| run | samples | sample time [s] | wall [s] | real-time factor | joints→safety publish p50 / p99 [µs] | log gaps |")
    L.append("|---|---|---|---|---|---|---|")
    for d, s in runs["free"] + [x for v in contact.values() for x in v]:
        p = s["pipeline"]
        lt = p.get("publish_to_safety_us") or {}
        gaps = sum(s["log"]["gaps"].values())
        L.append(f"| {d.name} | {s['samples']} | {s['duration_s']:.2f} | {_fmt(p['wall_s'], 1)} | "
                 f"{_fmt(p['realtime_factor'], 1)} | {_fmt(lt.get('p50_us'))} / {_fmt(lt.get('p99_us'))} | {gaps} |")
    L.append("")

    # Figures
    if figs:
        L.append("## Figures\n")
        L.append("Ours beside the paper's: accel.png ↔ paper Fig. 4 (simulation) / Fig. 8 (bench); "
                 "forces.png ↔ paper Fig. 5 (simulation) / Fig. 10 (bench).\n")
        for scen, lst in figs.items():
            for p in lst:
                L.append(f"- {scen}: [{p}]({p})")
        L.append("")
    L.append("## Checks\n")
    for k, v in checks.items():
        L.append(f"- {'PASS' if v else 'FAIL'} {k}")
    return "\n".join(L) + "\n", checks


def force_at(d: Path, s: dict, method: str):
    """True contact force [N] at the sample a method detects (from the run's log)."""
    t = s["methods"].get(method, {}).get("detect_s")
    if t is None:
        return None
    cache = getattr(force_at, "_cache", {})
    force_at._cache = cache
    key = str(d)
    if key not in cache:
        from .logread import read_log

        lg = read_log(str(d / "run.lcmlog"), allow_truncated=True)   # the run's own recording
        cache[key] = (lg.truth["utime"], lg.truth["force"])
    u, f = cache[key]
    i = np.searchsorted(u, int(round(t * 1e6)))
    return float(f[i]) if i < len(f) else None
