"""A reduced suite: contact-free rectangle -> thresholds (factor 2) -> platform collision; report.md
with the paper's tables beside ours."""
import json

from tools_helpers import reflex


def test_reduced_suite(need_services, tmp_path):
    # exit 1: every run ended normally, some report check failed (the asserts below judge them)
    r = reflex("scenario", "suite", "--out", tmp_path, "--scenarios", "platform_collision", timeout=900, check=False)
    assert r.returncode in (0, 1), r.stderr[-3000:]
    md = (tmp_path / "report.md").read_text()
    for head in ("## Table II", "## Table III", "## Estimation", "ISO/TS 15066", "## Isolation"):
        assert head in md
    assert "(29)" in md and "(3)" in md                   # paper's figures beside ours
    thr = json.loads((tmp_path / "thresholds.json").read_text())
    assert set(thr) >= {"direct_ekf", "direct_numeric", "mo_k20", "mo_k135", "mo_k500"}
    free = json.loads((tmp_path / "contact_free_rectangle" / "summary.json").read_text())
    # thresholds = 2 x the largest contact-free |estimate| per axis
    for m, v in thr.items():
        peak = free["methods"][m]["peak_abs_estimate"]
        assert v == [2 * p for p in peak]
    plat = json.loads((tmp_path / "platform_collision" / "summary.json").read_text())
    assert plat["methods"]["direct_ekf"]["threshold"] == [round(x, 6) for x in thr["direct_ekf"]] or \
        all(abs(a - b) < 1e-5 for a, b in zip(plat["methods"]["direct_ekf"]["threshold"], thr["direct_ekf"]))
    assert plat["methods"]["direct_ekf"]["detected"]
    suite = json.loads((tmp_path / "suite.json").read_text())
    assert suite["checks"]["faster_than_mo_k135:platform_collision"], md
    # issue 18: the UKF beside the EKF in the accuracy table, from a run that really used it
    assert "| UKF (same model, sigma-point update) |" in md
    assert suite["checks"]["ukf_row_is_the_ukf"]
    ukf = json.loads((tmp_path / "contact_free_rectangle_ukf" / "summary.json").read_text())
    assert ukf["estimation"]["filter"]["kind"] == "ukf"
    assert free["estimation"]["filter"]["kind"] == "ekf"


def test_reduced_suite_bench_profile_paper_protocol(need_services, tmp_path):
    """Issue 13: the suite in the bench profile with the paper's protocol: the robot file identified
    from an excitation run first, longer contact-free runs for the thresholds, held-out seeds
    checked for false positives, the reaction by MO k=20."""
    r = reflex("scenario", "suite", "--out", tmp_path, "--scenarios", "platform_collision", "--profile", "bench",
               "--protocol", "paper", "--free-seconds", "3", "--holdout-seeds", "1", "--no-figures", timeout=900,
               check=False)
    assert r.returncode in (0, 1), r.stderr[-3000:]   # 1: a report check failed, every run ended normally
    md = (tmp_path / "report.md").read_text()
    assert "profile `bench`" in md and "protocol `paper`" in md
    assert "Held-out contact-free runs (seeds 1001..1001" in md
    suite = json.loads((tmp_path / "suite.json").read_text())
    assert len(suite["runs"]["holdout"]) == 1
    assert "holdout_no_false_positives_direct_ekf" in suite["checks"]
    free = json.loads((tmp_path / "contact_free_rectangle" / "summary.json").read_text())
    assert free["duration_s"] == 3.0
    hold = json.loads((tmp_path / "contact_free_rectangle_holdout_s1001" / "summary.json").read_text())
    assert hold["seed"] == 1001
    thr = json.loads((tmp_path / "thresholds.json").read_text())["direct_ekf"]
    assert all(abs(a - b) < 1e-5 for a, b in zip(hold["methods"]["direct_ekf"]["threshold"], thr))
    plat = json.loads((tmp_path / "platform_collision" / "summary.json").read_text())
    assert "by mo_k20" in plat["reaction"]["reason"], plat["reaction"]
    # the services assume the robot file reflex-calib identified from the profile's excitation run
    import yaml
    cal = yaml.safe_load((tmp_path / "robot_calibrated.yaml").read_text())
    assert cal["name"].endswith("_calibrated")
    dyn = yaml.safe_load((tmp_path / "excitation_ident" / "calib_dynamics.yaml").read_text())["dynamics"]
    assert cal["dynamics"]["inertial"] == dyn["inertial"]
    for run in (free, hold, plat):
        for svc in ("estimator", "detector"):
            cmd = run["run"]["commands"][svc]
            assert "--robot" in cmd, cmd
            assert yaml.safe_load(open(cmd[cmd.index("--robot") + 1]))["name"] == cal["name"]
    assert "identified by `reflex-calib`" in md
    lat = {m: v["latency_ms"] for m, v in plat["methods"].items()}
    assert lat["mo_k135"] is not None and lat["direct_ekf"] < lat["mo_k135"], lat
