"""A reduced suite: contact-free rectangle -> thresholds (factor 2) -> platform collision; report.md
with the paper's tables beside ours."""
import json

from tools_helpers import reflex


def test_reduced_suite(need_services, tmp_path):
    r = reflex("scenario", "suite", "--out", tmp_path, "--scenarios", "platform_collision", timeout=900)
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
