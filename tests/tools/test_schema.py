"""The published JSON Schemas (docs/schema/, draft 2020-12): valid schemas; the analysis of a log
with known answers, `reflex report`'s report_summary.json and a run's summary.json validate; the
schema refuses what consumers could not use (a missing version, a wrong type, NaN). Every summary
the tools write in any test is validated as well (tests/conftest.py)."""
import copy
import json
import re
import subprocess
import sys

import jsonschema
import pytest

from reflex_tools import analysis, paths, schema
from reflex_tools.logread import read_log

import synth  # tests/tools/synth.py: logs with known answers


@pytest.fixture(scope="module")
def step_summary(tmp_path_factory):
    d = tmp_path_factory.mktemp("schema")
    log = d / "step.lcmlog"
    synth.write_step_log(str(log))
    return analysis.analyse(read_log(str(log)), scenario="step", seed=1)


def run_summary(analysed: dict) -> dict:
    """A summary.json as scenario.run_scenario completes it (run, record)."""
    s = copy.deepcopy(analysed)
    s["run"] = {"exit_status": 0, "failure": None, "faults": [], "version": paths.version(),
                "commands": {"bridge": ["reflex-bridge", "--scenario", "x.yaml"]}, "sets": [],
                "transport": "udpm", "backend": "sim", "exits": {"bridge": "exit 0"}}
    s["record"] = {"channels": {"REFLEX_JOINTS": {"recorded": 1000, "expected": 1000, "missing": 0}},
                   "status": {}, "recorded": 1000, "expected": 1000, "missing": 0, "complete": True,
                   "recorder": {"name": "reflex-record"}}
    return s


def test_schemas_are_valid_2020_12():
    for kind in schema.FILES:
        s = schema.schema(kind)
        assert s["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        jsonschema.Draft202012Validator.check_schema(s)


def test_analysis_and_run_summary_validate(step_summary):
    assert schema.errors(step_summary, "analysis") == []
    s = run_summary(step_summary)
    assert schema.errors(s, "summary") == []
    # the known answers are what validated (not an empty document)
    assert s["methods"]["direct_ekf"]["latency_ms"] == pytest.approx(3.0)


def test_version_and_commit_recorded():
    """run.version: the top CMakeLists' project() version and the checkout's commit."""
    v = paths.version()
    cm = re.search(r"project\(reflex VERSION ([0-9.]+)", (paths.REPO / "CMakeLists.txt").read_text()).group(1)
    assert v["reflex"] == cm
    head = subprocess.run(["git", "-C", str(paths.REPO), "rev-parse", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    if head:   # a checkout (not an unpacked archive): its commit, abbreviated
        assert v["commit"] and head.startswith(v["commit"].removesuffix("-dirty"))


@pytest.mark.parametrize("mutate,where", [
    (lambda s: s["run"].pop("version"), "run: 'version' is a required property"),
    (lambda s: s["run"]["version"].update(reflex="v0.4"), "run.version.reflex"),
    (lambda s: s.pop("record"), "'record' is a required property"),
    (lambda s: s["methods"]["direct_ekf"].update(false_positives=-1), "methods.direct_ekf.false_positives"),
    (lambda s: s["methods"]["mo_k135"].update(threshold=[1.0, 2.0]), "methods.mo_k135.threshold"),
    (lambda s: s["contact"].update(onset_s="0.5"), "contact.onset_s"),
    (lambda s: s["methods"].pop("oracle"), "methods: 'oracle' is a required property"),
    (lambda s: s["estimation"]["ekf"].update(snr_db=None), "estimation.ekf.snr_db"),
])
def test_schema_refuses(step_summary, mutate, where):
    s = run_summary(step_summary)
    mutate(s)
    errs = schema.errors(s, "summary")
    assert any(e.startswith(where) or where in e for e in errs), errs


def test_check_file_refuses_non_json_numbers(step_summary, tmp_path):
    s = run_summary(step_summary)
    p = tmp_path / "summary.json"
    p.write_text(json.dumps(s))
    assert schema.check_file(p) == []
    s["duration_s"] = float("nan")          # json.dumps writes NaN: not JSON
    p.write_text(json.dumps(s))
    assert "not JSON" in schema.check_file(p)[0]


def test_report_summary_validates(tmp_path):
    """reflex report writes report_summary.json: the analysis, valid (also checked by conftest)."""
    log = tmp_path / "step.lcmlog"
    synth.write_step_log(str(log))
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "report", str(log), "--out",
                        str(tmp_path / "rep")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert schema.check_file(tmp_path / "rep" / "report_summary.json") == []
    rs = json.loads((tmp_path / "rep" / "report_summary.json").read_text())
    assert rs["report"]["version"] == paths.version() and rs["report"]["log"] == str(log.resolve())
    r = subprocess.run([sys.executable, "-m", "reflex_tools.schema", str(tmp_path / "rep" / "report_summary.json")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "valid" in r.stdout


def test_replay_schema_shape():
    doc = {"log": "run.lcmlog", "results": [{"speed": 1.0, "exit_status": 0, "failure": None, "wall_s": 3.2,
                                              "log": "speed_1/run.lcmlog", "equal": True,
                                              "compare": {"ok": True, "max_wrench_diff": 0.0, "events_equal": True,
                                                          "safety_equal": True},
                                              "detections": {"direct_ekf": 0.503, "mo_k135": None}}],
           "equal_at_speeds": [1.0], "all_equal": True, "strict_timing": False}
    assert schema.errors(doc, "replay") == []
    doc["results"][0].pop("compare")
    assert schema.errors(doc, "replay") == ["results.0: 'compare' is a required property"]
