"""Fault drills (realtime): kill each service mid-trajectory -> the robot comes to rest (safety's
staleness stop or the bridge's watchdog) and the log keeps everything; flooding an input channel
crashes nothing and detection still works; NaN in the IMU stream -> a stop with the reason; an IMU
burst drop -> the estimator predicts through it and reports the gap."""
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
    assert f["speed_at_kill_mps"] > 0.05, f     # the drill is void if the robot already stood still
    assert s["run"]["exits"][svc] == "killed by SIGKILL"
    assert f["rest_after_kill_ms"] is not None, f
    assert f["rest_after_kill_ms"] <= REST_MS_MAX, f
    assert s["log"]["gaps"]["joints"] == 0 and s["log"]["gaps"]["truth"] == 0, s["log"]


def test_flood_imu_nothing_crashes_and_detection_works(need_services, tmp_path):
    out = tmp_path / "flood"
    reflex("scenario", "run", "platform_collision", "--out", out, "--fault", "flood:imu@0.0:2000")
    s = summary(out)
    assert s["faults"][0]["sent"] > 100
    for n, e in s["run"]["exits"].items():
        assert "SIGKILL" not in e and "SIGSEGV" not in e and "SIGABRT" not in e, (n, e)
    assert s["methods"]["direct_ekf"]["detected"]
    est = s["log"]["status"].get("estimator", {}).get("counters", {})
    assert any(v > 0 for k, v in est.items() if any(w in k for w in ("malformed", "foreign", "drop", "bad"))), est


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
