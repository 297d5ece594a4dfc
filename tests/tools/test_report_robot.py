"""`reflex report` on a robot log (no REFLEX_TRUTH; here a log with the truth channel stripped):
estimates against thresholds, the safety-mode timeline and the IMU residuals, on known answers;
`--robot FILE` gives the IMU model's mounting."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from reflex_tools import paths, report
from reflex_tools.logread import iter_events, read_log
from reflex_tools.paths import CH_IMU, CH_STATE, CH_TRUTH, CH_WRENCH, ensure_types

import synth  # tests/tools/synth.py: logs with known answers


def strip_channel(src, dst, channel=CH_TRUTH):
    """A copy of an LCM log without one channel (every other event byte for byte)."""
    import lcm

    out = lcm.EventLog(str(dst), "w", overwrite=True)
    kept = 0
    for ts, ch, data in iter_events(src):
        if ch != channel:
            out.write_event(ts, ch, bytes(data))
            kept += 1
    out.close()
    return kept


def run_report(log, out, *extra):
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "report", str(log), "--out", str(out), *extra],
                       capture_output=True, text=True, timeout=300)
    return r


def test_robot_log_estimates_and_timeline(tmp_path):
    src, log = tmp_path / "sim.lcmlog", tmp_path / "robot.lcmlog"
    ans = synth.write_step_log(str(src))
    strip_channel(src, log)
    lg = read_log(str(log))
    assert CH_TRUTH not in lg.events and lg.counts[CH_WRENCH] == 1000
    r = run_report(log, tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    for f in ("forces.png", "estimates.png", "safety_timeline.png", "report_summary.json"):
        assert (tmp_path / "rep" / f).stat().st_size > 1000, f
    assert not (tmp_path / "rep" / "accel.png").exists()      # needs the truth
    s = json.loads((tmp_path / "rep" / "report_summary.json").read_text())
    rl = s["robot_log"]
    assert rl["truth"] is False and s["contact"]["occurred"] is False
    # estimates against thresholds: synth's step of 50 N against 20 N / 29 N
    e = rl["estimates"]
    assert e["direct_ekf"]["peak_over_threshold"][0] == pytest.approx(50.0 / 20.0)
    assert e["direct_ekf"]["crossings_s"] == [pytest.approx(ans["direct_ekf_detect_s"])]
    assert e["mo_k135"]["crossings_s"] == [pytest.approx(ans["mo_k135_detect_s"])]
    assert e["mo_k135"]["peak_over_threshold"][0] == pytest.approx(max(
        50.0 * (1 - math.exp(-135.0 * k * 1e-3)) for k in range(150)) / 29.0, rel=1e-9)
    assert e["direct_numeric"]["crossings"] == 2 and e["direct_numeric"]["crossings_s"][0] == pytest.approx(0.1)
    # the safety timeline: RUN, STOP at the detection (latched), HOLD from the rest (synth stop_k)
    seg = [(x["mode"], x["from_s"], x["to_s"], x["latched"], x["reason"], x["samples"])
           for x in rl["safety_timeline"]["segments"]]
    assert seg == [("RUN", 0.0, pytest.approx(0.502), False, "", 503),
                   ("STOP", pytest.approx(0.503), pytest.approx(0.599), True, "contact direct_ekf", 97),
                   ("HOLD", pytest.approx(0.6), pytest.approx(0.999), True, "contact direct_ekf", 400)]
    assert rl["imu_residuals"] is None         # synth's log has no IMU samples
    assert "STOP    latched  contact direct_ekf" in r.stdout


@pytest.fixture
def need_calib():
    """The IMU model is the C++ one (reflex-calib imu-model): skipped only where it is not built."""
    if not os.access(paths.service_exe("calib"), os.X_OK):
        pytest.skip(f"reflex-calib not built (missing in {paths.bin_dir()})")


BIAS_F = np.array([0.5, -0.2, 0.0])      # [m/s²] what the measured IMU has beyond the model
BIAS_W = np.array([0.0, 0.0, 0.01])      # [rad/s]


def write_imu_log(path, n=400, lag_k=0):
    """A robot log: the estimator's encoder states of a known planar motion, the IMU the model
    predicts for those states (the default robot file's mounting) plus BIAS_F / BIAS_W, one
    wrench sample per sample (reflex report needs the detector's channel); no truth. lag_k: the
    states run that many samples behind the motion the IMU measured."""
    import lcm

    t = ensure_types()
    k = np.arange(n)
    tt = k * 1e-3
    w = 2 * math.pi * 1.5
    x = np.stack([0.02 * np.sin(w * tt), 0.01 * np.cos(w * tt), 0.1 * np.sin(w * tt)], 1)
    xd = np.stack([0.02 * w * np.cos(w * tt), -0.01 * w * np.sin(w * tt), 0.1 * w * np.cos(w * tt)], 1)
    xdd = -w ** 2 * x
    imu = report.load_imu_mounting(report.ASSUMED_ROBOT)
    f, om = report.imu_model(x, xd, xdd, imu["position_m"], imu["euler_xyz_deg"])
    ev = lcm.EventLog(str(path), "w", overwrite=True)
    for i in range(n):
        u = 1000 * (i + 1)
        m = t.imu_t(); m.utime = u; m.seq = i
        m.f_S_mps2 = list(f[i] + BIAS_F); m.omega_S_radps = list(om[i] + BIAS_W)
        ev.write_event(u, CH_IMU, m.encode())
        s = t.state_t(); s.utime = u; s.seq = i; s.answers_seq = i; s.imu_seq = i
        j = max(i - lag_k, 0)
        s.x_E, s.xd_E, s.xdd_numeric = list(x[j]), list(xd[j]), list(xdd[j])
        s.xdd_ekf = [0.0, 0.0, 0.0]   # the filter's (which fused the IMU) is not what the residuals use
        s.n_states = 0; s.p_diag = []
        ev.write_event(u, CH_STATE, s.encode())
        wr = t.wrench_t(); wr.utime = u; wr.seq = i; wr.answers_seq = i
        e = t.wrench_entry_t(); e.method = "direct_ekf"; e.wrench = [1.0, 0.0, 0.0]; e.threshold = [20.0, 20.0, 2.0]
        e.exceeded = [False] * 3
        wr.methods = [e]; wr.n_methods = 1
        ev.write_event(u, CH_WRENCH, wr.encode())
    ev.close()


def test_imu_residuals_known_bias(need_calib, tmp_path):
    log = tmp_path / "robot.lcmlog"
    write_imu_log(log)
    r = run_report(log, tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    imu = json.loads((tmp_path / "rep" / "report_summary.json").read_text())["robot_log"]["imu_residuals"]
    assert imu["samples"] == 400 - 200     # the first 0.2 s left out (1 ms samples from 1 ms)
    assert "xdd_numeric" in imu["model_states"] and imu["robot"] == str(report.ASSUMED_ROBOT)
    a = imu["axes"]
    for j, name in enumerate(("f_x", "f_y", "f_z")):
        assert a[name]["mean"] == pytest.approx(BIAS_F[j], abs=1e-9), name
        assert a[name]["rms"] == pytest.approx(abs(BIAS_F[j]), abs=1e-9), name
    assert a["omega_z"]["mean"] == pytest.approx(BIAS_W[2], abs=1e-12)
    assert imu["model_lag_ms"] == 0.0
    assert (tmp_path / "rep" / "imu_residuals.png").stat().st_size > 1000
    # --robot: another mounting (the sensor 5 cm further out on x) -> the model moves, the
    # residuals are no longer the bias alone: the file given is the one used
    doc = yaml.safe_load(report.ASSUMED_ROBOT.read_text())
    doc["imu"]["position_m"] = [doc["imu"]["position_m"][0] + 0.05] + list(doc["imu"]["position_m"][1:])
    other = tmp_path / "other_robot.yaml"
    other.write_text(yaml.safe_dump(doc, sort_keys=False))
    r = run_report(log, tmp_path / "rep2", "--robot", str(other))
    assert r.returncode == 0, r.stderr
    imu2 = json.loads((tmp_path / "rep2" / "report_summary.json").read_text())["robot_log"]["imu_residuals"]
    assert imu2["robot"] == str(other)
    assert abs(imu2["axes"]["f_x"]["rms"] - abs(BIAS_F[0])) > 1e-3
    assert imu2["axes"]["omega_z"]["mean"] == pytest.approx(BIAS_W[2], abs=1e-12)  # rate: mounting-free in plane


def test_imu_model_lag_known(need_calib, tmp_path):
    """States 7 samples behind the IMU (as xdd_numeric's low-pass makes them): lag 7 ms."""
    log = tmp_path / "robot.lcmlog"
    write_imu_log(log, lag_k=7)
    r = run_report(log, tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    imu = json.loads((tmp_path / "rep" / "report_summary.json").read_text())["robot_log"]["imu_residuals"]
    assert imu["model_lag_ms"] == 7.0 and "the model runs 7 ms behind" in r.stdout


def test_bad_robot_file_refused(tmp_path):
    log = tmp_path / "step.lcmlog"
    synth.write_step_log(str(log), n=200, onset_k=100, stop_k=150)
    bad = tmp_path / "robot.yaml"
    bad.write_text("imu: {position_m: [0, 0]}\n")
    r = run_report(log, tmp_path / "rep", "--robot", str(bad))
    assert r.returncode == 2 and "imu.position_m" in r.stderr and str(bad) in r.stderr
    assert not (tmp_path / "rep").exists()
    r = run_report(log, tmp_path / "rep", "--robot", str(tmp_path / "none.yaml"))
    assert r.returncode == 2 and "no such file" in r.stderr


def test_real_run_with_truth_stripped(need_services, tmp_path):
    """A real run (platform_collision through reflex-inproc: the services' nodes, MuJoCo) with its
    truth channel stripped: the robot-log view agrees with the analysis that had the truth: the
    first crossing of direct_ekf is its detection, the safety timeline leaves RUN at the
    reaction's trigger with its mode and reason, and the IMU residuals are the sim's (small
    against the signals)."""
    inproc = paths.bin_dir() / "reflex-inproc"
    if not os.access(inproc, os.X_OK):
        pytest.skip(f"reflex-inproc not built (missing in {paths.bin_dir()})")
    run = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "run", "platform_collision",
                        "--out", str(run), "--transport", "inproc"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    full = json.loads((run / "summary.json").read_text())
    assert full["reaction"]["triggered"] and full["methods"]["direct_ekf"]["detected"]
    log = tmp_path / "robot.lcmlog"
    strip_channel(run / "run.lcmlog", log)
    r = run_report(log, tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    rl = json.loads((tmp_path / "rep" / "report_summary.json").read_text())["robot_log"]
    e = rl["estimates"]["direct_ekf"]
    assert e["crossings_s"][0] == pytest.approx(full["methods"]["direct_ekf"]["detect_s"])
    seg = rl["safety_timeline"]["segments"]
    assert seg[0]["mode"] == "RUN" and seg[0]["from_s"] == 0.0
    assert seg[1]["from_s"] == pytest.approx(full["reaction"]["trigger_s"])
    assert (seg[1]["mode"], seg[1]["reason"]) == (full["reaction"]["mode"], full["reaction"]["reason"])
    imu = rl["imu_residuals"]
    assert imu["samples"] > 500
    # the model runs behind by xdd_numeric's lag: the 2nd-order Butterworth at 20 Hz
    # (config/estimator.yaml numeric.cutoff_hz) delays slow signals by sqrt(2) / (2 pi 20 Hz) =
    # 11.3 ms, the two backward differences by 0.5 ms each: 12.3 ms
    assert 11.0 <= imu["model_lag_ms"] <= 14.0, imu["model_lag_ms"]
    # and follows the measurement otherwise: residual rms a tenth of the range (the impact's
    # sharp spike, smoothed by the low-pass, is most of it); the rate needs no differentiation
    for ax in ("f_x", "f_y"):
        assert imu["axes"][ax]["nrmse"] < 0.2, imu["axes"][ax]
    assert imu["axes"]["omega_z"]["snr_db"] > 6.0
