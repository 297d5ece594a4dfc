"""Replay equality: a lockstep run's measurement channels played with lcm-logplayer into fresh
estimator, detector and safety reproduce the same detection events at the same samples and the
wrenches within 1e-9."""
import json

import pytest

from tools_helpers import reflex, summary


def test_replay_reproduces_lockstep_run(need_services, tmp_path):
    run = tmp_path / "run"
    reflex("scenario", "run", "platform_collision", "--out", run)
    s = summary(run)
    assert s["methods"]["direct_ekf"]["detected"]
    # lcm-logplayer plays at the recorded pace times the speed; a quarter of the lockstep pace leaves the
    # services slack on a loaded machine (measured: equal up to speed 1, samples dropped from speed 2)
    r = reflex("replay", run / "run.lcmlog", "--out", tmp_path / "replay", "--speed", "0.25", check=False)
    res = json.loads((tmp_path / "replay" / "replay.json").read_text())
    one = res["results"][0]
    c = one["compare"]
    assert c["events_orig"], "the recorded run has detection events"
    assert c["events_equal"], (c["events_orig"], c["events_replay"])
    assert c["max_wrench_diff"] <= 1e-9, c["methods"]
    assert c["safety_mode_mismatch"] == 0
    assert c["safety_samples"]["common"] == c["safety_samples"]["orig"]
    assert one["equal"] and r.returncode == 0, r.stdout + r.stderr
