"""`reflex replay` of a realtime run: summary.json keeps each service's own argv (no chrt/taskset in
front) and the real-time placement apart; the replay restarts the services with those arguments at
that placement where SCHED_FIFO is permitted, and where it is not (a user namespace) at normal
priority with a note, with the same detection events, wrenches and safety commands. A run recorded
the old way (wrappers in the commands) replays too."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from reflex_tools import rtprio
from tools_helpers import reflex, summary

WRAPPERS = ("chrt", "taskset")


@pytest.fixture(scope="module")
def realtime_run(tmp_path_factory):
    from reflex_tools import paths

    if paths.have_services():
        pytest.skip("service executables not built")
    run = tmp_path_factory.mktemp("rt") / "run"
    reflex("scenario", "run", "platform_collision", "--mode", "realtime", "--out", run)
    return run


def check_equal(res: dict):
    one = res["results"][0]
    c = one["compare"]
    assert c["events_orig"] and c["events_equal"], (c["events_orig"], c["events_replay"])
    assert c["max_wrench_diff"] <= 1e-9, c["methods"]
    assert c["safety_mode_mismatch"] == 0
    assert c["safety_samples"]["common"] == c["safety_samples"]["orig"] >= 1000
    assert one["equal"]


def test_realtime_run_records_own_argv_and_placement(realtime_run):
    run = summary(realtime_run)["run"]
    for name, argv in run["commands"].items():
        assert os.path.basename(argv[0]) not in WRAPPERS, (name, argv)
        assert os.path.basename(argv[0]).startswith("reflex-"), (name, argv)
    assert run["commands"]["safety"][1:3] == ["--mode", "realtime"]
    if rtprio.sched_fifo_allowed(rtprio.DEFAULT_PRIORITY)[0] and os.environ.get("REFLEX_RT_PRIORITY", "") != "0":
        pl = run["placement"]
        assert [pl[n]["priority"] for n in rtprio.PRIORITY_LADDER] == [20, 21, 22, 23]
        assert len({pl[n]["cpu"] for n in rtprio.PIPELINE}) == 1
    else:
        assert not any(n in run["placement"] for n in rtprio.PIPELINE)


def test_replay_of_a_realtime_run(realtime_run, tmp_path):
    r = reflex("replay", realtime_run / "run.lcmlog", "--out", tmp_path / "rep", "--speed", "0.25", check=False)
    res = json.loads((tmp_path / "rep" / "replay.json").read_text())
    check_equal(res)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    one = res["results"][0]
    for name in ("estimator", "detector", "safety"):
        assert os.path.basename(one["commands"][name][0]) == f"reflex-{name}"
    rec = summary(realtime_run)["run"]["placement"]
    if rec.get("safety"):
        assert one["placement"]["safety"] == rec["safety"]


@pytest.mark.skipif(not shutil.which("unshare"), reason="util-linux missing")
def test_replay_where_sched_fifo_is_not_permitted(realtime_run, tmp_path):
    """In a user namespace SCHED_FIFO is refused even to its root: a note, then the same replay."""
    probe = subprocess.run(["unshare", "--user", "--map-root-user", sys.executable, "-c",
                            "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))"],
                           capture_output=True, text=True, timeout=60)
    if probe.returncode == 0:
        pytest.skip("SCHED_FIFO is permitted even in a user namespace here")
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    r = subprocess.run(["unshare", "--user", "--map-root-user", sys.executable, "-m", "reflex_tools.cli", "replay",
                        str(realtime_run / "run.lcmlog"), "--out", str(tmp_path / "rep"), "--speed", "0.25"],
                       capture_output=True, text=True, timeout=600, env=env)
    res = json.loads((tmp_path / "rep" / "replay.json").read_text())
    check_equal(res)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    if summary(realtime_run)["run"]["placement"]:
        assert "not applied" in r.stderr and "replaying at normal priority" in r.stderr, r.stderr[-3000:]
        assert res["results"][0]["placement"] == {}


def test_replay_of_a_run_recorded_with_wrappers(realtime_run, tmp_path):
    """Before the placement was kept apart, the commands began with taskset -c C chrt -f P: the
    replay takes them off instead of passing them to the service as arguments."""
    old = tmp_path / "old"
    shutil.copytree(realtime_run, old)
    s = json.loads((old / "summary.json").read_text())
    for i, name in enumerate(rtprio.PRIORITY_LADDER):
        s["run"]["commands"][name] = ["/usr/bin/taskset", "-c", "0", "/usr/bin/chrt", "-f", str(20 + i)] + \
            s["run"]["commands"][name]
    s["run"].pop("placement", None)
    (old / "summary.json").write_text(json.dumps(s))
    r = reflex("replay", old / "run.lcmlog", "--out", tmp_path / "rep", "--speed", "0.25", check=False)
    res = json.loads((tmp_path / "rep" / "replay.json").read_text())
    check_equal(res)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    one = res["results"][0]
    assert os.path.basename(one["commands"]["safety"][0]) == "reflex-safety"
    if one["placement"]:
        assert one["placement"]["safety"]["priority"] == 22
