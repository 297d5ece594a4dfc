"""What `reflex report` says of a log without REFLEX_TRUTH (a robot's log; also any sim log):
- estimates against thresholds: per method the peak |estimate| over its threshold per axis, the
  threshold crossings (rising edges: with no ground truth every crossing is a detection to look
  at) and the detector's contact events;
- the safety-mode timeline: the safety commands' (mode, reason, latched) as segments of sample
  time, and each service's status states;
- IMU residuals: the measured IMU against the IMU model (eqs. 8-9, the C++ one through
  `reflex-calib imu-model`) driven by the estimator's encoder-only platform states: pose x_E
  (forward kinematics), velocity xd_E (differential kinematics) and xdd_numeric (double
  differentiation + low-pass). Not xdd_ekf: the filter has fused this IMU already, so its
  residuals would be small by construction. Mounting and gravity come from the robot file
  (--robot, default the one the services assume).
Figures: estimates.png, safety_timeline.png, imu_residuals.png. report.py calls this module (and
hands it the IMU model, report.modelled_imu), never the other way round."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import atomic
from .logread import InputError, Log, mode_names
from .metrics import crossings, finite, nrmse_snr
from .paths import CH_IMU, CH_STATE, CH_TRUTH

F_LABELS = ["f_ext,x", "f_ext,y", "m_ext,z"]
IMU_AXES = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
IMU_UNITS = ("m/s²",) * 3 + ("rad/s",) * 3


def estimates_vs_thresholds(log: Log) -> dict:
    """method -> peak |estimate| / threshold per axis (after the filters' first 0.2 s), the
    crossings (rising edges of any |F_i| > thr_i) and the first crossing's sample time."""
    from .summary import SETTLE_US

    out = {}
    for name, ser in log.methods.items():
        if not len(ser.seq):
            continue
        ex = crossings(ser.wrench, ser.threshold)
        rise = np.flatnonzero(ex & ~np.concatenate([[False], ex[:-1]]))
        settled = ser.utime - ser.utime[0] >= SETTLE_US
        w = np.abs(ser.wrench[settled]) if settled.any() else np.zeros((0, 3))
        with np.errstate(invalid="ignore", divide="ignore"):
            peak = np.nanmax(w, axis=0) if len(w) and np.isfinite(w).any() else np.full(3, np.nan)
            ratio = peak / ser.threshold[-1]
        out[name] = {"peak_over_threshold": [finite(v) for v in ratio],
                     "threshold": [finite(v) for v in ser.threshold[-1]],
                     "crossings": int(len(rise)),
                     "crossings_s": [finite(ser.utime[i] / 1e6) for i in rise[:20].tolist()],
                     "not_evaluated": int(np.count_nonzero(~np.all(np.isfinite(ser.wrench), axis=1)))}
    return out


def safety_timeline(log: Log) -> dict:
    """The safety commands as segments [from_s, to_s] of constant (mode, reason, latched), in
    sample time, and each service's status states (utime, state, detail) as recorded."""
    sf = log.safety
    names = mode_names()
    segs = []
    for i in range(len(sf["seq"])):
        key = (int(sf["mode"][i]), sf["reason"][i], bool(sf["latched"][i]))
        t = float(sf["utime"][i]) / 1e6
        if segs and segs[-1]["_key"] == key:
            segs[-1]["to_s"] = t
            segs[-1]["samples"] += 1
            continue
        segs.append({"_key": key, "from_s": t, "to_s": t, "mode": names.get(key[0], str(key[0])),
                     "reason": key[1], "latched": key[2], "samples": 1})
    for s in segs:
        del s["_key"]
    states = {svc: [{"t_s": finite(u / 1e6), "state": int(st), "detail": d} for u, st, d in lst]
              for svc, lst in log.status_states.items()}
    return {"segments": segs, "status_states": states}


def encoder_states(log_path, allow_truncated: bool = True) -> dict:
    """The estimator's state_t per answered sample (first copy): utime [us], x_E, xd_E,
    xdd_numeric (n x 3 each), read from the log (logread keeps only the accelerations)."""
    from .export import decoded_events

    seen, rows = set(), []
    for _, ch, m in decoded_events(log_path, allow_truncated):
        if ch != CH_STATE or m.answers_seq in seen:
            continue
        seen.add(m.answers_seq)
        rows.append((m.utime, *m.x_E, *m.xd_E, *m.xdd_numeric))
    a = np.asarray(sorted(rows), dtype=float).reshape(-1, 10)
    return {"utime": a[:, 0].astype(np.int64), "x": a[:, 1:4], "xd": a[:, 4:7], "xdd": a[:, 7:10]}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def modelled_from_states(utime, x, xd, xdd, robot_yaml, modelled_imu):
    """(utime, f_S, omega_S) the IMU model predicts for the given platform states with robot_yaml's
    mounting and gravity: modelled_imu(log, robot_yaml) (report.modelled_imu: reflex-calib
    imu-model) on a log of those states as REFLEX_TRUTH."""
    import tempfile

    import lcm

    from .paths import ensure_types

    t = ensure_types()
    with tempfile.TemporaryDirectory(prefix="reflex_imu_states_") as d:
        p = Path(d) / "states.lcmlog"
        ev = lcm.EventLog(str(p), "w", overwrite=True)
        for k in range(len(utime)):
            m = t.truth_t()
            m.utime, m.seq = int(utime[k]), k
            m.x_E, m.xd_E, m.xdd_E = ([float(v) for v in a[k]] for a in (x, xd, xdd))
            ev.write_event(m.utime, CH_TRUTH, m.encode())
        ev.close()
        return modelled_imu(p, robot_yaml)


def imu_residuals(log: Log, robot_yaml, modelled_imu, skip_s: float = 0.2):
    """(section, arrays for the figure): measured minus modelled IMU per axis (mean, rms, NRMSE,
    SNR) on the samples where an IMU sample has the utime of an encoder state; the first skip_s
    (filters settling) left out. None when the log lacks IMU or state samples. modelled_imu: see
    modelled_from_states."""
    if not len(log.imu["seq"]) or not len(log.state["seq"]):
        return None, None
    st = encoder_states(log.path)
    ok = np.all(np.isfinite(np.hstack([st["x"], st["xd"], st["xdd"]])), axis=1)
    ok &= st["utime"] - st["utime"][0] >= skip_s * 1e6 if len(st["utime"]) else ok
    common, i_i, i_s = np.intersect1d(log.imu["utime"], st["utime"][ok], return_indices=True)
    if len(common) < 2:
        raise InputError(f"{log.path}: no IMU sample shares a sample time with the estimator's states "
                         f"({len(log.imu['seq'])} IMU, {len(st['utime'])} states): no IMU residuals")
    sel = np.flatnonzero(ok)[i_s]
    ut, f, w = modelled_from_states(st["utime"][sel], st["x"][sel], st["xd"][sel], st["xdd"][sel], robot_yaml,
                                    modelled_imu)
    meas = np.hstack([log.imu["f"].reshape(-1, 3)[i_i], log.imu["omega"].reshape(-1, 3)[i_i]])
    mod = np.hstack([f, w])
    res = meas - mod
    axes = {}
    for j, name in enumerate(IMU_AXES):
        n, s = nrmse_snr(meas[:, j:j + 1].repeat(3, 1), mod[:, j:j + 1].repeat(3, 1))
        axes[name] = {"mean": finite(np.mean(res[:, j])), "rms": finite(math.sqrt(np.mean(res[:, j] ** 2))),
                      "nrmse": n[0], "snr_db": s[0], "unit": IMU_UNITS[j]}
    section = {"model_states": "estimator state_t: x_E, xd_E, xdd_numeric (encoders only; not xdd_ekf, "
                               "which fused this IMU)",
               "robot": str(robot_yaml), "samples": int(len(common)), "skip_s": skip_s, "axes": axes,
               "model_lag_ms": model_lag_ms(common, meas[:, :2], mod[:, :2])}
    return section, {"t": common / 1e6, "meas": meas, "mod": mod}


def model_lag_ms(utime, meas, mod, max_ms: float = 60.0):
    """[ms] how late the modelled signals run behind the measured ones (the numeric acceleration's
    differentiation and low-pass lag): the shift of mod against meas with the least variance of
    their difference (columns summed), over whole samples up to max_ms; None on fewer than 3 x max_ms of
    contiguous samples."""
    if len(utime) < 2:
        return None
    dt_us = float(np.median(np.diff(utime)))
    n_max = int(round(max_ms * 1e3 / dt_us)) if dt_us > 0 else 0
    if n_max < 1 or len(utime) < 3 * n_max or np.any(np.diff(utime) != dt_us):
        return None
    # the variance of the difference: a constant offset (an IMU bias) does not move the shift
    cost = [float(np.sum(np.var(meas[:len(meas) - k] - mod[k:], axis=0))) for k in range(n_max + 1)]
    return finite(int(np.argmin(cost)) * dt_us / 1e3)


def fig_estimates(log: Log, out: Path, ratios: dict) -> Path | None:
    """Each method's |estimate| over its threshold per axis: above 1 is a crossing."""
    from .methods import plot_style

    if not log.methods:
        return None
    plt = _plt()
    fig, axs = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for name, ser in log.methods.items():
        style = plot_style(name)
        style["label"] = f"{style.get('label', name)} (peak {_fmt(ratios.get(name))})"
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.abs(ser.wrench) / ser.threshold
        for i, ax in enumerate(axs):
            ax.plot(ser.utime / 1e6, r[:, i], **(style if i == 0 else {k: v for k, v in style.items() if k != "label"}))
    for c in log.contacts:
        for ax in axs:
            ax.axvline(c["utime"] / 1e6, color="k" if c["primary"] else "0.6", ls="-.", lw=0.8)
    for i, ax in enumerate(axs):
        ax.axhline(1.0, color="k", ls=":", lw=1)
        ax.set_ylabel(f"|{F_LABELS[i]}| / threshold")
        ax.grid(alpha=0.3)
    axs[0].legend(loc="upper left", fontsize=7, ncol=2)
    axs[-1].set_xlabel("sample time [s]  (dotted: the threshold; dash-dot: contact events, black: primary)")
    axs[0].set_title("Estimates against thresholds (no ground truth in the log)")
    return atomic.finish_figure(fig, out / "estimates.png")


def _fmt(r):
    if not r:
        return "-"
    v = [x for x in r["peak_over_threshold"] if x is not None]
    return f"{max(v):.2f}x thr" if v else "-"


def fig_timeline(timeline: dict, out: Path) -> Path | None:
    segs = timeline["segments"]
    states = timeline["status_states"]
    if not segs and not states:
        return None
    plt = _plt()
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(9, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1.3]})
    names = mode_names()
    order = sorted(names)
    colors = {"RUN": "C2", "STOP": "C3", "RETRACT": "C1", "RELEASE": "C4", "HOLD": "C0"}
    for s in segs:
        y = order.index(next(k for k, v in names.items() if v == s["mode"]))
        a0.barh(y, max(s["to_s"] - s["from_s"], 1e-3), left=s["from_s"], color=colors.get(s["mode"], "0.5"),
                hatch="//" if s["latched"] else None, edgecolor="k", lw=0.3)
        if s["mode"] != "RUN" and s["reason"]:
            a0.annotate(s["reason"][:40], (s["from_s"], y + 0.35), fontsize=7)
    a0.set_yticks(range(len(order)), [names[k] for k in order])
    a0.set_ylabel("safety mode (hatched: latched)")
    a0.grid(alpha=0.3, axis="x")
    svcs = sorted(states)
    cmap = {0: "C2", 1: "0.7", 2: "C1", 3: "C3", 4: "0.3"}   # status_t OK STARTING STALE FAULT STOPPED
    t_end = max([s["to_s"] for s in segs] + [e["t_s"] or 0 for v in states.values() for e in v] + [0])
    for y, svc in enumerate(svcs):
        ev = states[svc]
        for j, e in enumerate(ev):
            t0 = e["t_s"] or 0.0
            t1 = (ev[j + 1]["t_s"] or t0) if j + 1 < len(ev) else t_end
            a1.barh(y, max(t1 - t0, 1e-3), left=t0, color=cmap.get(e["state"], "k"))
    a1.set_yticks(range(len(svcs)), svcs)
    a1.set_ylabel("status")
    a1.set_xlabel("sample time [s]  (status: green OK, grey STARTING, orange STALE, red FAULT, dark STOPPED)")
    a0.set_title("Safety-mode timeline and service states")
    return atomic.finish_figure(fig, out / "safety_timeline.png")


def fig_imu_residuals(arrays: dict, section: dict, out: Path) -> Path | None:
    if arrays is None:
        return None
    plt = _plt()
    rows = [0, 1, 2, 5]     # f_x, f_y, f_z, omega_z: the planar motion's signals
    fig, axs = plt.subplots(len(rows), 1, figsize=(9, 9), sharex=True)
    for ax, j in zip(axs, rows):
        a = section["axes"][IMU_AXES[j]]
        ax.plot(arrays["t"], arrays["meas"][:, j], color="0.5", lw=0.7, label="measured")
        ax.plot(arrays["t"], arrays["mod"][:, j], color="C1", lw=0.9,
                label=f"modelled (residual mean {a['mean']:.3g}, rms {a['rms']:.3g} {a['unit']})")
        ax.set_ylabel(f"{IMU_AXES[j]} [{IMU_UNITS[j]}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axs[-1].set_xlabel("sample time [s]")
    axs[0].set_title("IMU: measured vs modelled from the encoder states (eqs. 8-9; x_E, xd_E, xdd_numeric)")
    return atomic.finish_figure(fig, out / "imu_residuals.png")


def one_screen(sec: dict) -> str:
    """The robot-log section as a few lines of text (after analysis.one_screen)."""
    lines = ["no ground truth in the log: estimates against thresholds" if not sec["truth"] else
             "estimates against thresholds"]
    for name, e in sec["estimates"].items():
        lines.append(f"  {name:15s} peak |F|/thr {_fmt(e)}, {e['crossings']} crossing(s)"
                     + (f" from {e['crossings_s'][0]:.3f} s" if e["crossings_s"] else ""))
    lines.append("safety timeline:")
    for s in sec["safety_timeline"]["segments"][:12]:
        lines.append(f"  {s['from_s']:9.3f} .. {s['to_s']:9.3f} s  {s['mode']:7s}"
                     + (" latched" if s["latched"] else "") + (f"  {s['reason']}" if s["reason"] else ""))
    imu = sec.get("imu_residuals")
    if imu and "axes" in imu:
        lines.append(f"IMU residuals (measured - modelled from {imu['model_states'].split(':')[0]}, "
                     f"{imu['samples']} samples): " + ", ".join(
                         f"{k} {v['mean']:+.3g}/{v['rms']:.3g} {v['unit']}" for k, v in imu["axes"].items()
                         if k in ("f_x", "f_y", "f_z", "omega_z")) + " (mean/rms)"
                     + (f"; the model runs {imu['model_lag_ms']:.0f} ms behind (xdd_numeric's lag)"
                        if imu.get("model_lag_ms") else ""))
    elif imu:
        lines.append(f"IMU residuals: {imu['error']}")
    return "\n".join(lines)
