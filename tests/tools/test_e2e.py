"""End-to-end: one contact scenario through all processes (bridge, estimator, detector, safety,
lcm-logger) over LCM udpm in a private namespace, lockstep; detection and reaction asserted from the
recorded log. Needs the C++ services (skips only if build/bin lacks them)."""
import pytest

from reflex_tools import analysis

from tools_helpers import reflex, summary


@pytest.fixture(scope="module")
def platform_run(tmp_path_factory):
    from reflex_tools import paths

    if paths.have_services():
        pytest.skip(f"service executables not built: {paths.have_services()} missing in {paths.bin_dir()}")
    out = tmp_path_factory.mktemp("e2e") / "platform_collision"
    r = reflex("scenario", "run", "platform_collision", "--out", out, "--report")
    return out, summary(out), r.stdout


def test_detection_and_reaction(platform_run):
    out, s, stdout = platform_run
    assert analysis.validate_summary(s) == []
    assert s["run"]["exit_status"] == 0, s["run"]
    assert s["log"]["gaps"]["joints"] == 0 and s["log"]["gaps"]["safety"] == 0, s["log"]
    c = s["contact"]
    assert c["occurred"] and "platform" in c["bodies"]
    m = s["methods"]
    assert m["direct_ekf"]["detected"], m["direct_ekf"]
    assert m["direct_ekf"]["false_positives"] == 0
    # the direct method detects a 0.45 m/s platform collision within 2 ms (paper's simulation: 1 ms)
    assert m["direct_ekf"]["latency_ms"] <= 2.0, m["direct_ekf"]
    assert m["oracle"]["latency_ms"] <= m["direct_ekf"]["latency_ms"]
    r = s["reaction"]
    assert r["triggered"] and r["trigger_s"] >= m["direct_ekf"]["detect_s"]
    assert r["trigger_s"] - m["direct_ekf"]["detect_s"] <= 0.0011   # reaction on the detecting sample (or next)
    assert r["stopped_s"] is not None, r                              # the robot comes to rest ...
    assert r["latched"] and r["final_mode"] != "RUN", r             # ... and stays latched (no resume)
    assert s["isolation"]["truth"] == "platform"
    assert (out / "forces.png").exists() and (out / "accel.png").exists()
    assert "direct_ekf" in stdout


def test_estimation_better_than_numeric(platform_run):
    _, s, _ = platform_run
    e = s["estimation"]
    for i in (0, 1):
        assert e["ekf"]["snr_db"][i] > e["numeric"]["snr_db"][i]
