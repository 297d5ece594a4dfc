"""`reflex campaign run|report` (tools/reflex_tools/campaign.py, campaign_report.py) with real runs
of the pipeline: a failed run is recorded with its reason and the campaign goes on; a campaign
killed mid-way resumes without doing a finished run again and ends with the same table; a local
pool and a 2-worker Dask LocalCluster give the same table; the geometry's predicted first touch
is the simulator's."""
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tools_helpers import reflex

# short runs: the two shortest contact scenarios at two speeds, one 1.5 s contact-free run
SPEC = """
name: test
methods: [direct_ekf, mo_k135, oracle]
contact:
  scenarios: [platform_collision, link1_collision]
  sampling: {kind: grid}
  parameters:
    approach_speed_mps: [0.4, 0.6]
  scenario_parameters:
    link1_collision: {contact_position: [0.3]}
  tail_s: 0.35
contact_free:
  seeds: [7]
  duration_s: 1.5
tradeoff_factors: [0.5, 1.0, 2.0]
"""


def write(tmp, text, name="spec.yaml"):
    p = Path(tmp) / name
    p.write_text(textwrap.dedent(text))
    return p


def table(d):
    with open(Path(d) / "results.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    from reflex_tools import paths

    if paths.have_services():
        pytest.skip("service executables not built")
    d = tmp_path_factory.mktemp("campaign")
    spec = write(d, SPEC)
    r = reflex("campaign", "run", spec, "--out", d / "local", "--workers", "2", timeout=900)
    return spec, d / "local", r


def test_local_campaign_table_and_geometry(local):
    spec, out, r = local
    rows = table(out)
    runs = {x["run_id"] for x in rows}
    assert len(runs) == 5 and len(rows) == 5 * 3          # one row per run and method
    assert all(x["status"] == "ok" for x in rows), rows
    assert "[campaign] 5/5 done, 0 failed, 0 left" in r.stderr
    for x in rows:
        if x["kind"] == "contact":
            # the body the geometry predicted is the one the simulator's truth reports
            assert x["contact_body"] == x["expected_body"]
            if x["method"] == "direct_ekf":
                assert x["detected"] == "yes" and float(x["detection_delay_ms"]) <= 3
        else:
            assert float(x["contact_free_s"]) == pytest.approx(1.3, abs=0.002) and x["false_positives"] == "0"
    for f in sorted((out / "runs").glob("*/result.json")):
        res = json.loads(f.read_text())
        task = json.loads((f.parent / "task.json").read_text())
        assert not (f.parent / "run.lcmlog").exists()        # logs deleted without --keep-logs
        assert (f.parent / "summary.json").exists() and (f.parent / "signals.npz").exists()
        if res["kind"] == "contact":
            onset = res["summary"]["contact"]["onset_s"]
            assert abs(onset - task["expected_touch_s"]) <= 0.002, (task["params"], onset, task["expected_touch_s"])
            # the true speed at contact is the approach speed (the p2p cruise)
            assert res["contact_speed_mps"] == pytest.approx(task["params"]["approach_speed_mps"], rel=0.03)


def test_dask_localcluster_gives_the_same_table(local, tmp_path):
    spec, out, _ = local
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        r = reflex("campaign", "run", spec, "--out", tmp_path / "dask", "--scheduler", c.scheduler_address,
                   timeout=900)
    assert "Dask scheduler" in r.stderr
    assert table(tmp_path / "dask") == table(out)


def test_interrupted_campaign_resumes(local, tmp_path):
    spec, out, _ = local
    d = tmp_path / "resume"
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    p = subprocess.Popen([sys.executable, "-m", "reflex_tools.cli", "campaign", "run", str(spec), "--out", str(d),
                          "--workers", "1"], stderr=subprocess.PIPE, text=True, env=env)
    t_end = time.monotonic() + 300
    # kill while a run is under way (its .part folder exists), after two have finished
    while time.monotonic() < t_end and (len(list((d / "runs").glob("*/result.json"))) < 2
                                        or not [x for x in (d / "runs").glob("*.part-*") if x.is_dir()]):
        time.sleep(0.1)
    time.sleep(0.3)   # into the run: its services start
    under_way = {x.name.split(".part-")[0] for x in (d / "runs").glob("*.part-*") if x.is_dir()}
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 130, err
    assert "interrupted" in err and "resume" in err
    first = {f: f.stat().st_mtime_ns for f in (d / "runs").glob("*/result.json")}
    assert 2 <= len(first) < 5
    # the run the interrupt cut short left no result (it is done again), only finished ones did
    assert all(json.loads(f.read_text())["status"] == "ok" for f in first), [f.read_text() for f in first]
    # the run the signal cut short (over udpm a run takes seconds: always one) left no result
    assert under_way and not any((d / "runs" / n / "result.json").exists() for n in under_way)
    # a different spec in the same folder is refused
    other = write(tmp_path, SPEC.replace("[0.4, 0.6]", "[0.4, 0.5]"), "other.yaml")
    r = reflex("campaign", "run", other, "--out", d, check=False)
    assert r.returncode == 2 and "use another --out, or the same spec to resume" in r.stderr
    r = reflex("campaign", "run", spec, "--out", d, "--workers", "2", timeout=900)
    assert f"{len(first)} already done" in r.stderr
    progress = [l for l in r.stderr.splitlines() if " done, " in l]
    assert len(progress) == 5 - len(first), r.stderr    # no run done twice
    for f, m in first.items():
        assert f.stat().st_mtime_ns == m
    assert not list((d / "runs").glob("*.part-*"))
    assert table(d) == table(out)


def test_failed_run_recorded_and_campaign_goes_on(tmp_path):
    from reflex_tools import paths

    if paths.have_services():
        pytest.skip("service executables not built")
    # the second move ends outside the workspace: the bridge refuses the trajectory
    spec = write(tmp_path, """
    name: failing
    methods: [direct_ekf]
    contact:
      scenarios: [platform_collision]
      parameters:
        trajectory.waypoints: [[0.0, 0.0, 0.0, 0.11, 0.1905, 0.0], [0.0, 0.0, 0.0, 0.45, 0.45, 0.0]]
      tail_s: 0.35
    """)
    r = reflex("campaign", "run", spec, "--out", tmp_path / "c", check=False, timeout=600)
    assert r.returncode == 1, r.stderr             # a failed run: exit 1 after the whole campaign
    rows = {json.loads(x["p:trajectory.waypoints"])[3]: x for x in table(tmp_path / "c")}
    assert rows[0.11]["status"] == "ok" and rows[0.11]["detected"] == "yes"
    bad = rows[0.45]
    assert bad["status"] == "failed" and "refused" in bad["failure_reason"], bad
    assert "1 failed" in r.stderr
    # the report lists it with its reason
    reflex("campaign", "report", tmp_path / "c")
    md = (tmp_path / "c" / "report" / "report.md").read_text()
    assert "## Failed runs" in md and "refused" in md


def test_report(local):
    _, out, _ = local
    reflex("campaign", "report", out)
    md = (out / "report" / "report.md").read_text()
    for png in ("delay_ecdf.png", "false_positives.png", "tradeoff.png", "peak_force.png"):
        assert (out / "report" / png).stat().st_size > 10000
    assert "**Thresholds: the configured ones**" in md
    assert "| platform_collision | hand/fingers | 2 |" in md     # 75 N/mm: the hand's spring constant
    # the trade-off at factor 1 is what the runs measured at their own thresholds
    rows = [x for x in table(out) if x["kind"] == "contact" and x["method"] == "direct_ekf"]
    import numpy as np

    med = np.median([float(x["detection_delay_ms"]) for x in rows])
    line = next(l for l in md.splitlines() if l.startswith("| direct_ekf |") and "(" in l)
    assert line.split("|")[3].strip().startswith(f"{med:.1f} (1.00)"), line


def test_crossing_count_is_the_analysis_false_positive_count():
    """The trade-off's crossings from the kept signals count false positives as the analysis does
    (metrics.detect)."""
    import numpy as np

    from reflex_tools.metrics import crossings, detect
    from reflex_tools.campaign import crossing_count, first_crossing_ms

    rng = np.random.default_rng(4)
    w = rng.normal(0, 1, (5000, 3))
    u = np.arange(5000) * 1000
    for thr in ([2.0, 2.5, 3.0], [1.0, 9.0, 9.0], [9.0, 9.0, 9.0]):
        _, fp = detect(u, crossings(w, np.broadcast_to(thr, w.shape)), None)
        assert crossing_count(np.abs(w).astype(np.float32), thr) == fp
        det, _ = detect(u, crossings(w, np.broadcast_to(thr, w.shape)), 1_000_000)
        got = first_crossing_ms(u[u >= 1_000_000], np.abs(w[u >= 1_000_000]), thr, 1_000_000)
        assert (det is None and got is None) or got == (det - 1_000_000) / 1e3


def test_suite_thresholds_from_a_contact_free_campaign(tmp_path):
    from reflex_tools import paths

    if paths.have_services():
        pytest.skip("service executables not built")
    spec = write(tmp_path, """
    name: free
    contact_free:
      seeds: {first: 1, count: 3}
      duration_s: 1.5
    thresholds: {source: contact_free}
    """)
    r = reflex("scenario", "suite", "--out", tmp_path / "s", "--scenarios", "platform_collision", "--no-figures",
               "--free-campaign", spec, "--workers", "2", timeout=900, check=False)
    assert r.returncode in (0, 1), r.stderr[-3000:]   # 1: a report check failed, every run ended normally
    thr = json.loads((tmp_path / "s" / "thresholds.json").read_text())
    peaks = [json.loads(f.read_text())["methods"] for f in (tmp_path / "s" / "free_campaign" / "runs").glob("*/summary.json")]
    assert len(peaks) == 3
    for m, v in thr.items():   # 2 x the largest |estimate| per axis over all three runs
        assert v == pytest.approx([2 * max(p[m]["peak_abs_estimate"][i] for p in peaks) for i in range(3)], rel=1e-12)
    md = (tmp_path / "s" / "report.md").read_text()
    assert "over the 3 contact-free runs of the campaign" in md and "| campaign: 3 contact-free runs, 0.1 min |" in md
    plat = json.loads((tmp_path / "s" / "platform_collision" / "summary.json").read_text())
    assert plat["methods"]["direct_ekf"]["threshold"] == pytest.approx(thr["direct_ekf"], abs=1e-5)


def test_transport_follows_run_scenario_signature(monkeypatch):
    """`transport: auto` is inproc once run_scenario takes `transport`, udpm (a namespace per run)
    before; asking for inproc from a run_scenario without it is a clear error."""
    import inspect

    from reflex_tools import campaign, scenario
    from reflex_tools.campaign_spec import SpecError

    have = "transport" in inspect.signature(scenario.run_scenario).parameters
    assert campaign.resolve_transport("auto") == ("inproc" if have else "udpm")
    assert campaign.resolve_transport("udpm") == "udpm"

    def without(name, out, seed=None, sets=(), mode="lockstep"):
        pass

    def with_transport(name, out, seed=None, sets=(), mode="lockstep", transport="udpm"):
        pass
    monkeypatch.setattr(scenario, "run_scenario", without)
    assert campaign.resolve_transport("auto") == "udpm"
    with pytest.raises(SpecError, match="transport 'inproc': this run_scenario offers udpm"):
        campaign.resolve_transport("inproc")
    monkeypatch.setattr(scenario, "run_scenario", with_transport)
    assert campaign.resolve_transport("auto") == "inproc"
