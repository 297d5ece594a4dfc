"""`reflex report LOG`: the analysis of any recorded log plus PNG figures (matplotlib, Agg):
- accel.png:  estimated vs true platform acceleration, EKF and numerical baseline (paper Fig. 4 / 8);
- forces.png: each method's external-wrench estimate vs the ground truth (eq. 2), with the thresholds
              and detection instants (paper Fig. 5 / 10), zoomed on the contact;
- imu_calib.png: modelled vs measured IMU signals before and after calibration (paper Fig. 7), when a
              calibration log (and the calibrated robot YAML) is given.
"""
from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import yaml

from . import analysis, atomic
from .metrics import nrmse_snr
from .logread import InputError, Log, check_input_file, read_log, require_channels
from .methods import methods, plot_style
from .paper import FIGURES
from .paths import CH_IMU, CH_TRUTH, CH_WRENCH, REPO, service_exe

AXES = ["x", "y", "phi"]
ACC_UNITS = ["m/s²", "m/s²", "rad/s²"]
F_LABELS = ["f_ext,x [N]", "f_ext,y [N]", "m_ext,z [Nm]"]
METHOD_STYLE = {m: plot_style(m) for m in methods()}  # from config/detector.yaml (methods.py)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _metrics(n, s):
    ns = "-" if n is None else f"{n:.4f}"
    ss = "-" if s is None else f"{s:.1f}"
    return f"NRMSE {ns}, SNR {ss} dB"


def fig_accel(log, out: Path, title: str = "") -> Path | None:
    st, tr = log.state, log.truth
    if not len(st["seq"]) or not len(tr["seq"]):
        return None
    common, i_s, i_t = np.intersect1d(st["seq"], tr["seq"], return_indices=True)
    t = tr["utime"][i_t] / 1e6
    y = tr["xdd"].reshape(-1, 3)[i_t]
    ekf = st["xdd_ekf"].reshape(-1, 3)[i_s]
    num = st["xdd_numeric"].reshape(-1, 3)[i_s]
    plt = _plt()
    fig, axs = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for i, ax in enumerate(axs):
        n_e, s_e = nrmse_snr(y[:, i:i + 1].repeat(3, 1), ekf[:, i:i + 1].repeat(3, 1))
        n_n, s_n = nrmse_snr(y[:, i:i + 1].repeat(3, 1), num[:, i:i + 1].repeat(3, 1))
        ax.plot(t, num[:, i], color="C1", lw=0.7, alpha=0.8, label=f"Num ({_metrics(n_n[0], s_n[0])})")
        ax.plot(t, ekf[:, i], color="C3", lw=1.0, label=f"EKF ({_metrics(n_e[0], s_e[0])})")
        ax.plot(t, y[:, i], color="k", lw=1.0, ls="--", label="true")
        ax.set_ylabel(f"ẍ_{AXES[i]} [{ACC_UNITS[i]}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axs[-1].set_xlabel("sample time [s]")
    axs[0].set_title(title or "Platform acceleration: EKF (IMU + encoders) vs numerical differentiation "
                     f"(paper {FIGURES['accel']})")
    return atomic.finish_figure(fig, out / "accel.png")


def fig_forces(log, summary: dict, out: Path, title: str = "", window_ms=(-40.0, 120.0)) -> Path | None:
    tr = log.truth
    if not log.methods:
        return None
    plt = _plt()
    onset = summary["contact"]["onset_s"]
    fig, axs = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    t_tr = tr["utime"] / 1e6 if len(tr["seq"]) else np.zeros(0)
    if onset is not None:
        lo, hi = onset + window_ms[0] / 1e3, onset + window_ms[1] / 1e3
    else:
        lo, hi = -np.inf, np.inf
    for i, ax in enumerate(axs):
        if len(t_tr):
            sel = (t_tr >= lo) & (t_tr <= hi)
            ax.plot(t_tr[sel], tr["wext"].reshape(-1, 3)[sel, i], color="k", lw=1.6, label="true (projected, eq. 2)")
        for name in analysis.METHODS:
            ser = log.methods.get(name)
            if ser is None:
                continue
            t = ser.utime / 1e6
            sel = (t >= lo) & (t <= hi)
            ax.plot(t[sel], ser.wrench[sel, i], **METHOD_STYLE[name])
        for name, color in (("direct_ekf", "C3"), ("mo_k135", "C0")):
            thr = summary["methods"].get(name, {}).get("threshold", [None] * 3)[i]
            if thr is not None:
                ax.axhline(thr, color=color, ls=":", lw=1)
                ax.axhline(-thr, color=color, ls=":", lw=1)
        ax.set_ylabel(F_LABELS[i])
        ax.grid(alpha=0.3)
    for name, color in (("direct_ekf", "C3"), ("mo_k135", "C0"), ("oracle", "k")):
        d = summary["methods"].get(name, {}).get("detect_s")
        if d is not None:
            for ax in axs:
                ax.axvline(d, color=color, ls="-.", lw=0.9)
            lat = summary["methods"][name]["latency_ms"]
            axs[0].annotate(f"{name} {lat:.0f} ms", (d, 1.0), xycoords=("data", "axes fraction"),
                            fontsize=7, color=color, rotation=90, va="top", ha="right")
    if onset is not None:
        for ax in axs:
            ax.axvline(onset, color="grey", lw=0.8)
    axs[0].legend(loc="upper left", fontsize=7, ncol=2)
    axs[-1].set_xlabel("sample time [s]  (grey: contact onset; dash-dot: detection; dotted: thresholds)")
    axs[0].set_title(title or f"External wrench estimates vs ground truth: {summary.get('scenario', '')} "
                     f"(paper {FIGURES['forces']})")
    return atomic.finish_figure(fig, out / "forces.png")


# ---- the IMU model (eqs. 8-9) for the calibration figure: the project's one, in C++ -------------
ASSUMED_ROBOT = REPO / "config" / "robots" / "imes_bench.yaml"
IMU_MODEL_COLUMNS = "utime_us,f_x_mps2,f_y_mps2,f_z_mps2,omega_x_radps,omega_y_radps,omega_z_radps"


def modelled_imu(log_path, robot_yaml):
    """(utime [us], f_S [m/s²], omega_S [rad/s]) per REFLEX_TRUTH state of the log, as the
    project's IMU model predicts them (core::imu_output through `reflex-calib imu-model`) with the
    mounting `imu:` and the gravity `dynamics.gravity_mps2` of robot_yaml. No second model here."""
    import subprocess
    import tempfile

    exe = service_exe("calib")
    if not os.access(exe, os.X_OK):
        raise SystemExit(f"reflex report: {exe} not found: the modelled IMU signals come from "
                         "reflex-calib imu-model (build it: make build, or set REFLEX_BIN)")
    with tempfile.TemporaryDirectory(prefix="reflex_imu_model_") as d:
        csv = Path(d) / "signals.csv"
        r = subprocess.run([str(exe), "imu-model", "--log", str(log_path), "--robot", str(robot_yaml),
                            "--out", str(csv), "--quiet", "--allow-truncated"],
                           capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            raise InputError(f"reflex-calib imu-model --log {log_path} --robot {robot_yaml}: exit "
                             f"{r.returncode}: {(r.stderr or r.stdout).strip()[-400:]}")
        with open(csv) as f:
            head = f.readline().strip()
        if head != IMU_MODEL_COLUMNS:
            raise InputError(f"{csv}: columns {head!r}, expected {IMU_MODEL_COLUMNS!r}")
        v = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    return v[:, 0].astype(np.int64), v[:, 1:4], v[:, 4:7]


def imu_model(x, xd, xdd, p_S_E, euler_xyz_deg, robot=ASSUMED_ROBOT):
    """The IMU model on given platform states (n x 3 arrays, world frame) for a mounting
    (E)p_S [m] and intrinsic x-y-z Euler angles [deg]: modelled_imu on a log of those states,
    with robot's gravity. Returns (f_S, omega_S), n x 3 each."""
    import tempfile

    import lcm

    from .paths import ensure_types

    t = ensure_types()
    doc = yaml.safe_load(Path(robot).read_text())
    doc["imu"] = {"position_m": [float(v) for v in p_S_E], "euler_xyz_deg": [float(v) for v in euler_xyz_deg]}
    with tempfile.TemporaryDirectory(prefix="reflex_imu_states_") as d:
        robot_yaml, log_path = Path(d) / "robot.yaml", Path(d) / "states.lcmlog"
        robot_yaml.write_text(yaml.safe_dump(doc, sort_keys=False))
        log = lcm.EventLog(str(log_path), "w", overwrite=True)
        for k in range(len(x)):
            m = t.truth_t()
            m.utime, m.seq = 1000 * (k + 1), k
            m.x_E, m.xd_E, m.xdd_E = ([float(v) for v in a[k]] for a in (x, xd, xdd))
            log.write_event(m.utime, CH_TRUTH, m.encode())
        log.close()
        _, f, w = modelled_imu(log_path, robot_yaml)
    return f, w


def read_yaml(p: str, what: str):
    """The document of a YAML input file; InputError naming the file when it is missing,
    unreadable or not YAML."""
    check_input_file(p, what)
    try:
        return yaml.safe_load(Path(p).read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise InputError(f"{p}: not valid YAML ({str(e).splitlines()[0]})") from None


def load_imu_mounting(path) -> dict:
    """The `imu:` block (position_m, euler_xyz_deg: 3 finite numbers each) of a robot YAML;
    InputError naming the file and key otherwise."""
    p = str(path)
    doc = read_yaml(p, "a robot YAML file")
    imu = doc.get("imu") if isinstance(doc, dict) else None
    if not isinstance(imu, dict):
        raise InputError(f"{p}: key 'imu': expected a mapping with position_m and euler_xyz_deg, "
                         f"got {type(imu).__name__ if imu is not None else 'nothing'}")
    for k in ("position_m", "euler_xyz_deg"):
        v = imu.get(k)
        if not (isinstance(v, list) and len(v) == 3 and all(_finite_number(x) for x in v)):
            raise InputError(f"{p}: key 'imu.{k}': expected a list of 3 finite numbers, got {v!r}")
    return imu


def fig_calib(calib_log, before_yaml: str, after_yaml: str | None, out: Path) -> Path | None:
    log = calib_log if isinstance(calib_log, Log) else read_log(calib_log)
    require_channels(log, [CH_IMU, CH_TRUTH], "the IMU calibration figure (the "
                     "pose from the simulator's truth; real logs are not supported yet)")
    load_imu_mounting(before_yaml)
    if after_yaml:
        load_imu_mounting(after_yaml)
    models = [("before", modelled_imu(log.path, before_yaml))]
    if after_yaml:
        models.append(("after", modelled_imu(log.path, after_yaml)))
    # IMU utime = sample time it measured at: pair with the modelled states by utime
    kut = models[0][1][0]
    common, i_i, i_k = np.intersect1d(log.imu["utime"], kut, return_indices=True)
    meas_f = log.imu["f"].reshape(-1, 3)[i_i]
    meas_w = log.imu["omega"].reshape(-1, 3)[i_i]
    t = common / 1e6
    plt = _plt()
    fig, axs = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    rows = [(0, "f_S,x [m/s²]", meas_f, 0), (1, "f_S,y [m/s²]", meas_f, 1), (2, "ω_S,z [rad/s]", meas_w, 2)]
    for ax, (row, label, meas, col) in zip(axs, rows):
        ax.plot(t, meas[:, col], color="0.5", lw=0.7, label="measured")
        for (name, (_, f, w)), color in zip(models, ("C1", "C2")):
            mod = (f if row < 2 else w)[i_k, col]
            n, s = nrmse_snr(meas[:, col:col + 1].repeat(3, 1), mod[:, None].repeat(3, 1))
            ax.plot(t, mod, color=color, lw=1.0, label=f"modelled {name} ({_metrics(n[0], s[0])})")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axs[-1].set_xlabel("sample time [s]")
    axs[0].set_title(f"IMU: measured vs modelled before/after calibration (paper {FIGURES['imu_calib']})")
    return atomic.finish_figure(fig, out / "imu_calib.png")


def figures(log_path, out, summary: dict | None = None, calib_log=None, calib_yaml=None,
            title_prefix: str = "", robot=ASSUMED_ROBOT) -> list[Path]:
    """The figures of a log (a read Log, or the path of a run's own recording: a cut last event is
    dropped, as scenario run does) into out; each is written whole or not at all. robot: the
    robot file of the 'before' IMU model of the calibration figure."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = log_path if isinstance(log_path, Log) else read_log(log_path, allow_truncated=True)
    if summary is None:
        summary = analysis.analyse(log)
    made = []
    scen = summary.get("scenario", "")
    for p in (fig_accel(log, out, f"{title_prefix}{scen}: platform acceleration, EKF vs numeric vs truth "
                                  f"(paper {FIGURES['accel']})"),
              fig_forces(log, summary, out, title="" if len(log.truth["seq"]) else
                         "External wrench estimates (no ground truth in the log: a robot log)")):
        if p:
            made.append(p)
    if calib_log:
        p = fig_calib(calib_log, str(robot), calib_yaml, out)
        if p:
            made.append(p)
    return made


def _finite_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def load_thresholds(path) -> dict:
    """{method: [fx N, fy N, mz Nm]} from a YAML file (a detector config's `thresholds:` or the
    mapping itself); InputError naming the file and the entry otherwise."""
    p = str(path)
    doc = read_yaml(p, "a thresholds file")
    thr = doc.get("thresholds", doc) if isinstance(doc, dict) else doc
    if not isinstance(thr, dict) or not thr:
        raise InputError(f"{p}: expected a mapping {{method: [fx N, fy N, mz Nm]}} (or a detector "
                         f"config with thresholds:), got {type(thr).__name__ if thr is not None else 'nothing'}")
    for m, v in thr.items():
        if not (isinstance(v, list) and len(v) == 3 and all(_finite_number(x) and x > 0 for x in v)):
            raise InputError(f"{p}: thresholds.{m}: expected 3 finite numbers > 0 [fx N, fy N, mz Nm], "
                             f"got {v!r}")
    return {str(m): [float(x) for x in v] for m, v in thr.items()}


def main_report(args) -> int:
    # every input is checked before anything is written
    log = read_log(args.log, allow_truncated=args.allow_truncated)
    require_channels(log, [CH_WRENCH], "the detection analysis (the detector's estimates)")
    if log.truncated:
        print(f"reflex report: warning: {log.truncated['message']}; reporting on those "
              "(--allow-truncated)", file=sys.stderr)
    thr = load_thresholds(args.thresholds) if args.thresholds else None
    calib = None
    if args.calib_yaml and not args.calib_log:
        raise InputError(f"--calib-yaml {args.calib_yaml}: needs --calib-log (the log the "
                         "calibration figure is drawn from)")
    if args.calib_log:
        calib = read_log(args.calib_log)
        require_channels(calib, [CH_IMU, CH_TRUTH], "the IMU calibration figure (the pose "
                         "from the simulator's truth; real logs are not supported yet)")
        if args.calib_yaml:
            load_imu_mounting(args.calib_yaml)
    robot = getattr(args, "robot", None) or str(ASSUMED_ROBOT)
    load_imu_mounting(robot)     # the IMU model's mounting (and the calibration figure's 'before')
    out = Path(args.out) if args.out else Path(args.log).resolve().parent
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a directory")
    summ = analysis.analyse(log, scenario=args.scenario or Path(args.log).resolve().parent.name,
                            thresholds=thr)
    out.mkdir(parents=True, exist_ok=True)
    made = figures(log, out, summ, calib_log=calib, calib_yaml=args.calib_yaml, robot=robot)
    if not len(log.truth["seq"]) or getattr(args, "robot", None):
        made += robot_log_section(log, summ, out, robot)
    from .paths import version

    summ["report"] = {"log": str(Path(args.log).resolve()), "robot": str(robot), "version": version()}
    atomic.write_text(out / "report_summary.json", json.dumps(summ, indent=2) + "\n")
    print(analysis.one_screen(summ))
    if "robot_log" in summ:
        from .report_robot import one_screen

        print(one_screen(summ["robot_log"]))
    for p in made:
        print("figure:", p)
    print("summary:", out / "report_summary.json")
    return 0


def robot_log_section(log: Log, summ: dict, out: Path, robot) -> list[Path]:
    """summary["robot_log"] and its figures: what a log says without ground truth
    (report_robot.py: estimates against thresholds, the safety-mode timeline, IMU residuals
    against the model driven by the encoder states with robot's mounting)."""
    from . import report_robot as rr

    sec = {"truth": bool(len(log.truth["seq"])), "estimates": rr.estimates_vs_thresholds(log),
           "safety_timeline": rr.safety_timeline(log)}
    made = [rr.fig_estimates(log, out, sec["estimates"]), rr.fig_timeline(sec["safety_timeline"], out)]
    try:
        imu, arrays = rr.imu_residuals(log, robot, modelled_imu)
        sec["imu_residuals"] = imu
        made.append(rr.fig_imu_residuals(arrays, imu, out) if imu else None)
    except (InputError, SystemExit) as e:   # no model to compare with is a finding, not a failure
        sec["imu_residuals"] = {"error": str(e)}
        print(f"reflex report: warning: IMU residuals: {e}", file=sys.stderr)
    summ["robot_log"] = sec
    return [p for p in made if p]
