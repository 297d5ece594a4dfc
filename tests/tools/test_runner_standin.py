"""The scenario runner and the spy check against a stand-in pipeline (tests/tools/fake): separate
processes over udpm in a private namespace, recorded with lcm-logger, summary.json from the log.
This tests the tooling alone; test_e2e.py runs the real services."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from reflex_tools import analysis

HERE = Path(__file__).resolve().parent


@pytest.fixture
def standin(tmp_path):
    b = tmp_path / "bin"
    b.mkdir()
    for r in ("bridge", "estimator", "detector", "safety"):
        w = b / f"reflex-{r}"
        w.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{HERE / "fake" / "fake_service.py"}" {r} "$@"\n')
        w.chmod(0o755)
    s = tmp_path / "scenarios"
    s.mkdir()
    (s / "fake_platform.yaml").write_text("duration_s: 1.0\ncontact_s: 0.5\nseed: 7\n")
    env = dict(os.environ, REFLEX_BIN=str(b), REFLEX_SCENARIO_DIR=str(s))
    env.pop("LCM_DEFAULT_URL", None)
    return env


def test_scenario_run_records_and_analyses(standin, tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "run", "fake_platform", "--out",
                        str(out)], env=standin, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert analysis.validate_summary(s) == []
    assert s["scenario"] == "fake_platform" and s["seed"] == 7
    # every sample answered and recorded (a burst lost by the logger under heavy machine load would
    # show here as a gap; the logger runs at real-time priority where allowed)
    assert s["samples"] >= 995 and s["log"]["gaps"]["joints"] <= 5, s["log"]
    assert s["contact"]["onset_s"] == pytest.approx(0.5)
    # the stand-in detector answers the truth 2 samples late; its MO stand-in crosses 29 N of 60 N later
    assert s["methods"]["direct_ekf"]["latency_ms"] == pytest.approx(2.0)
    assert s["methods"]["oracle"]["latency_ms"] == pytest.approx(0.0)
    assert s["reaction"]["triggered"] and s["reaction"]["mode"] == "STOP"
    assert s["pipeline"]["mode"] == "lockstep" and s["pipeline"]["wall_s"] > 0
    assert "scenario fake_platform" in r.stdout and "direct_ekf" in r.stdout
    for n in ("bridge", "estimator", "detector", "safety", "logger"):
        assert (out / f"{n}.log").exists()


def test_kill_fault_keeps_the_log(standin, tmp_path):
    out = tmp_path / "kill"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "run", "fake_platform", "--out",
                        str(out), "--mode", "realtime", "--fault", "kill:detector@0.3"], env=standin,
                       capture_output=True, text=True, timeout=120)
    s = json.loads((out / "summary.json").read_text())
    f = s["faults"][0]
    assert f["spec"] == "kill:detector@0.3" and f["fired_s"] == pytest.approx(0.3, abs=0.05)
    assert s["run"]["exits"]["detector"] == "killed by SIGKILL"
    # the log written before and after the kill is intact: it spans the whole run
    assert s["samples"] >= 995 and s["duration_s"] == pytest.approx(1.0, abs=0.01), s["log"]


def test_scenario_run_takes_the_contact_class_from_the_scenario_file(standin, tmp_path):
    """run_scenario gives the analysis the scenario file it resolved: its contact_class is the
    truth's class (the stand-in touches one body, and the name says nothing of a clamp)."""
    s_dir = Path(standin["REFLEX_SCENARIO_DIR"])
    (s_dir / "fake_staged.yaml").write_text("duration_s: 1.0\ncontact_s: 0.5\nseed: 7\ncontact_class: clamping\n")
    out = tmp_path / "staged"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "run", "fake_staged", "--out",
                        str(out)], env=standin, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["contact"]["staged_class"] == "clamping"
    assert s["contact"]["class_source"] == "scenario contact_class"
    assert s["isolation"]["class_truth"] == "clamping"
