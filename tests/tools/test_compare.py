"""`reflex scenario compare` (issue 13, item 5): the paper's bench, the bench profile and the ideal
profile side by side, read from two suite directories; means over seeds; a bad input is refused."""
import json
import sys
import subprocess

from reflex_tools import compare


def fake_suite(d, profile, lat):
    """A suite directory as `reflex scenario suite` leaves it: suite.json, report.md, summaries."""
    d.mkdir()
    runs = {}
    for name, seeds in lat.items():
        for i, (de, mo) in enumerate(seeds):
            r = d / f"{name}_s{i + 1}"
            r.mkdir()
            iso = {"region": "hand", "name": "hand/fingers", "quasi_static_limit_n": 140.0,
                   "transient_limit_n": 280.0}
            (r / "summary.json").write_text(json.dumps(
                {"methods": {"direct_ekf": {"latency_ms": de}, "mo_k135": {"latency_ms": mo},
                             "oracle": {"latency_ms": 1.0}},
                 "contact": {"peak_force_n": 300.0 - 100.0 * i, "iso": iso}}))
            runs.setdefault(name, []).append(str(r))
    (d / "suite.json").write_text(json.dumps({"thresholds": {"direct_ekf": [12.0, 11.0, 1.3],
                                                             "mo_k135": [22.0, 21.0, 2.4]},
                                              "runs": {"free": [], "contact": runs}}))
    (d / "report.md").write_text(f"Simulated robot: profile `{profile}`; reaction protocol `paper`\n")
    return d


def test_compare_tables_and_figure(tmp_path):
    b = fake_suite(tmp_path / "b", "bench", {"platform_collision": [(2.0, 3.0), (3.0, None)]})
    i = fake_suite(tmp_path / "i", "ideal", {"platform_collision": [(0.0, 3.0)]})
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "compare", "--bench", str(b),
                        "--ideal", str(i), "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    md = (out / "compare.md").read_text()
    assert "| Platform collision | direct (EKF) | 3 | 2.5 | 0.0 |" in md      # paper, mean of 2 seeds, ideal
    assert "| Platform collision | MO k=135 | 6 | 3.0 | 3.0 |" in md          # a miss is not averaged in
    assert "| direct (EKF) | 29 / 2.2 | 12.0 / 1.30 | 12.0 / 1.30 |" in md
    # the region's limits: peaks 300 and 200 N against the hand's 140 / 280 N
    assert "| Platform collision | hand/fingers | 300.0 | 140 | 2/2 | 280 | 1/2 |" in md
    assert (out / "compare_detection.png").stat().st_size > 10000
    assert compare.load_suite(b)["profile"] == "bench"


def test_compare_refuses_a_directory_without_a_suite(tmp_path):
    i = fake_suite(tmp_path / "i", "ideal", {"platform_collision": [(0.0, 3.0)]})
    (tmp_path / "empty").mkdir()
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "compare", "--bench",
                        str(tmp_path / "empty"), "--ideal", str(i), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "no suite.json" in r.stdout + r.stderr
    assert not out.exists()
