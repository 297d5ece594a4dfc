"""Fault drills (realtime): kill each service mid-trajectory -> the robot comes to rest (safety's
staleness stop or the bridge's watchdog) and the log keeps everything; flooding an input channel
crashes nothing and detection still works; NaN in the IMU stream -> a stop with the reason; an IMU
burst drop -> the estimator predicts through it and reports the gap. Issue 19: a dead estimator /
detector is stopped by the safety itself before the robot-side watchdog; a watchdog brake or a
sensor fault is never recorded as a collision."""
import pytest

from tools_helpers import reflex, summary

# [ms] from the kill to rest: watchdog / staleness (10 ms) + a stop from up to 1.41 m/s at the
# bridge's 20 m/s^2 (70 ms), with margin
REST_MS_MAX = 200.0


@pytest.mark.parametrize("svc", ["estimator", "detector", "safety"])
def test_kill_service_robot_comes_to_rest(need_services, tmp_path, svc):
    # lockstep: sample time goes on without answers (the bridge waits 1 ms per missing answer), so
    # the figure is independent of machine load; the bridge ends the run with an error afterwards
    out = tmp_path / svc
    reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--fault", f"kill:{svc}@1.0", check=False)
    s = summary(out)
    f = s["faults"][0]
    assert f["fired_s"] is not None
    # the drill is void if the robot already stood still (seen once in CI: a stop at seq 1 on a
    # non-finite wrench, not reproduced in 110 runs; the message says who stopped it and why)
    assert f["speed_at_kill_mps"] > 0.05, _why_still(s)
    assert s["run"]["exits"][svc] == "killed by SIGKILL"
    assert f["rest_after_kill_ms"] is not None, f
    assert f["rest_after_kill_ms"] <= REST_MS_MAX, f
    assert s["log"]["gaps"]["joints"] == 0 and s["log"]["gaps"]["truth"] == 0, s["log"]


# robot-side watchdog (scenario watchdog_ms): the safety's own STOP must reach the bridge first
WATCHDOG_SAMPLES = 10


@pytest.mark.parametrize("svc", ["estimator", "detector"])
def test_kill_stage_stopped_by_the_safety_not_the_watchdog(need_services, tmp_path, svc):
    """Finding 5: with the estimator or detector dead the safety stops and latches on its own
    deadline (no wrench within its wall-clock budget, or the joints 8 ms of sample time ahead of
    the newest wrench) and answers every
    sample from then on; before, it sent nothing (0 commands after the kill) and the bridge's 10 ms
    watchdog stopped the robot."""
    out = tmp_path / svc
    reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--fault", f"kill:{svc}@1.0", check=False)
    s = summary(out)
    f = s["faults"][0]
    assert f["speed_at_kill_mps"] > 0.05, _why_still(s)
    assert f["bridge_watchdog_stops"] == 0, f
    # its own deadline: in lockstep the wall-clock one (stale_wall_lockstep_us, 500 ms, shorter
    # than the bridge's wait for an answer) or, if the bridge went on, the sample-time one
    assert f["safety_stop"] and ("wrench stream stale" in f["safety_stop"] or
                                 "us wall time" in f["safety_stop"]), f
    assert f["safety_stop_samples_after_last_run"] < WATCHDOG_SAMPLES, f
    assert f["safety_cmds_after_kill"] >= f["joints_after_kill"], f   # every sample answered
    assert f["rest_after_kill_ms"] is not None and f["rest_after_kill_ms"] <= REST_MS_MAX, f
    r = s["reaction"]
    assert r["mode"] == "STOP" and r["latched"], r
    assert s["isolation"]["predicted"] is None, s["isolation"]       # no collision recorded
    assert all(m["false_positives"] == 0 for m in s["methods"].values()), s["methods"]


def test_watchdog_brake_is_not_a_collision(need_services, tmp_path):
    """Finding 7: with the safety dead the bridge's watchdog brakes; the braking transients used to
    be reported as a direct_ekf collision (2 false positives, a 'platform collision' event). The
    detector does not evaluate the braking samples (the robot side reported the stop)."""
    out = tmp_path / "wd"
    reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--fault", "kill:safety@1.0", check=False)
    s = summary(out)
    assert s["faults"][0]["bridge_watchdog_stops"] == 1, s["faults"][0]
    assert s["isolation"]["predicted"] is None and s["isolation"]["event_method"] is None, s["isolation"]
    for name in ("direct_ekf", "direct_numeric", "mo_k135"):
        m = s["methods"][name]
        assert not m["detected"] and m["false_positives"] == 0, (name, m)
        assert m["not_evaluated"] >= 100, (name, m)   # the braking window


def test_nan_encoders_with_finite_torques_is_a_sensor_fault(need_services, tmp_path):
    """Finding 7: a joints sample with NaN angles but finite torques used to reach the detector as
    the last good pose with the new torques: a 'collision' and a RETRACT. Now: a sensor-fault STOP,
    no contact event, no motion command."""
    out = tmp_path / "nanenc"
    reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--fault", "nan:encoders@1.0", check=False)
    s = summary(out)
    r = s["reaction"]
    assert r["triggered"] and r["mode"] == "STOP" and r["trigger_s"] >= 1.0, r
    assert "sensor fault" in r["reason"] or "non-finite" in r["reason"], r
    assert s["isolation"]["predicted"] is None, s["isolation"]
    assert all(m["false_positives"] == 0 for m in s["methods"].values()), s["methods"]
    from reflex_tools.logread import read_log

    log = read_log(str(out / "run.lcmlog"))
    assert not log.contacts, log.contacts[:2]
    assert not any(int(m) in (2, 3) for m in log.safety["mode"]), "a RETRACT / RELEASE was commanded"


def test_flood_imu_nothing_crashes_and_detection_works(need_services, tmp_path):
    out = tmp_path / "flood"
    reflex("scenario", "run", "platform_collision", "--out", out, "--fault", "flood:imu@0.0:2000")
    s = summary(out)
    assert s["faults"][0]["sent"] > 100
    for n, e in s["run"]["exits"].items():
        assert "SIGKILL" not in e and "SIGSEGV" not in e and "SIGABRT" not in e, (n, e)
    assert s["methods"]["direct_ekf"]["detected"]
    est = s["log"]["status"].get("estimator", {}).get("counters", {})
    # unsigned flood datagrams are dropped by authentication before decoding (docs/security.md)
    assert any(v > 0 for k, v in est.items()
               if any(w in k for w in ("malformed", "foreign", "drop", "bad", "auth_unauthenticated"))), est


def test_nan_joints_stops_with_reason(need_services, tmp_path):
    out = tmp_path / "nan"
    reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--fault", "nan:joints@1.0", check=False)
    s = summary(out)
    r = s["reaction"]
    assert r["triggered"] and r["trigger_s"] >= 1.0, r
    assert r["mode"] == "STOP" and r["reason"], r
    assert r["stopped_s"] is not None, r


def test_nan_imu_rejected_and_counted(need_services, tmp_path):
    """A NaN IMU sample is rejected by the estimator (counted, state flagged), the filter goes on."""
    out = tmp_path / "nanimu"
    reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--fault", "nan:imu@1.0", check=False)
    s = summary(out)
    est = s["log"]["status"]["estimator"]["counters"]
    assert est.get("nonfinite_rejected", 0) >= 1, est
    from reflex_tools.logread import read_log

    log = read_log(str(out / "run.lcmlog"))
    import numpy as np

    assert np.all(np.isfinite(log.state["xdd_ekf"])), "a NaN must not reach the estimate"
    assert np.any((log.state["flags"].astype(int) & 2) != 0), "the state flags the rejected input"


# IMU burst drops (lockstep: deterministic). The estimator's pairing.imu_stale_ms is 20 ms.
IMU_STALE_MS = 20.0


def _why_still(s) -> str:
    st = s["log"]["status"]
    keys = ("not_evaluated", "rejected_input", "upstream_stops", "nonfinite_input", "kinematics_fail", "state_flags")
    det = {k: v for k, v in st.get("detector", {}).get("counters", {}).items() if k in keys}
    return (f"robot at rest before the kill: reaction {s['reaction']}; detector {det} "
            f"'{st.get('detector', {}).get('detail')}'; estimator '{st.get('estimator', {}).get('detail')}'; "
            f"safety '{st.get('safety', {}).get('detail')}'; bridge '{st.get('bridge', {}).get('detail')}'")


def _est(s):
    return s["log"]["status"]["estimator"]["counters"]


def test_imu_bursts_below_stale_limit_no_stop_gap_counted(need_services, tmp_path):
    """Three 5 ms bursts mid-trajectory: predicted through (no stop, no false positive), and the
    estimator's status reports exactly the missing IMU samples."""
    out = tmp_path / "drop_short"
    reflex("scenario", "run", "contact_free_rectangle", "--out", out,
           "--fault", "drop:imu@1.0:5", "--fault", "drop:imu@2.0:5", "--fault", "drop:imu@3.0:5")
    s = summary(out)
    assert not s["reaction"]["triggered"], s["reaction"]
    est = _est(s)
    assert est["imu_seq_gaps"] == 15 and est["imu_gap_events"] == 3 and est["imu_gap_max"] == 5, est
    assert est["seq_gaps"] == 0 and est["filter_inits"] == 1, est   # never re-initialised
    f = s["faults"][0]
    assert f["bridge_imu_dropped"] == 15, f
    assert s["log"]["gaps"]["imu"] == 15 and s["log"]["gaps"]["state"] == 0, s["log"]["gaps"]
    assert f["imu_not_fresh_samples"] == 15, f      # the estimate says which samples lacked the IMU
    assert s["methods"]["direct_ekf"]["false_positives"] == 0, s["methods"]["direct_ekf"]


def test_imu_burst_at_contact_detection_still_works(need_services, tmp_path):
    """A 5 ms burst on the approach and one spanning the contact onset (0.579 s): the contact is
    still detected by direct_ekf within a few samples and the safety reacts on it."""
    out = tmp_path / "drop_contact"
    reflex("scenario", "run", "platform_collision", "--out", out,
           "--fault", "drop:imu@0.3:5", "--fault", "drop:imu@0.576:5")
    s = summary(out)
    onset = s["contact"]["onset_s"]
    assert s["contact"]["occurred"] and 0.576 <= onset < 0.581, s["contact"]   # inside the burst
    m = s["methods"]["direct_ekf"]
    assert m["detected"] and m["false_positives"] == 0, m
    assert m["latency_ms"] <= 5.0, m
    r = s["reaction"]
    assert r["triggered"] and "collision detected" in r["reason"], r
    assert r["trigger_s"] >= onset, r
    est = _est(s)
    assert est["imu_seq_gaps"] == 10 and est["imu_gap_events"] == 2, est


def test_imu_burst_beyond_stale_limit_stops_with_reason(need_services, tmp_path):
    """A 50 ms burst (> imu_stale_ms): the estimator goes STALE and the safety stops, saying why,
    within a sample or two of the stale limit."""
    out = tmp_path / "drop_long"
    reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--fault", "drop:imu@1.0:50", check=False)
    s = summary(out)
    r = s["reaction"]
    assert r["triggered"] and r["mode"] == "STOP", r
    assert "estimator STALE" in r["reason"] and "IMU stale" in r["reason"], r
    assert 1.0 + IMU_STALE_MS / 1e3 <= r["trigger_s"] <= 1.0 + IMU_STALE_MS / 1e3 + 0.003, r
    assert r["stopped_s"] is not None, r
    est = _est(s)
    assert est["imu_seq_gaps"] == 50 and est["imu_gap_max"] == 50, est
