"""Contact scenarios reach their contact (issue 20, item 4): a contact scenario's duration follows
from its approach speed and path (scenario.contact_duration_sets, the first touch predicted by
campaign_geometry), an explicit duration too short for the path is refused, and a contact
scenario that makes no contact is a failed run with its reason (exit 1, run.status "failed",
contact.missed), in `reflex scenario run` and in a campaign. The runs are real: reflex-inproc
(the services' node classes with MuJoCo, lockstep on memq://)."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from reflex_tools import campaign_geometry as geo
from reflex_tools import scenario
from tools_helpers import reflex, summary

SCEN = Path(__file__).resolve().parents[2] / "config" / "scenarios"
L1 = SCEN / "link1_collision.yaml"
OUT_OF_REACH = "obstacle.position_m=[0.75, 0.35]"   # beside link1_collision's path, never touched


def test_slow_approach_lengthens_the_run_to_reach_the_contact():
    # issue 20: at 0.2 m/s the file's 1.2 s ends before the touch (predicted at 1.246 s)
    sets, info = scenario.contact_duration_sets(L1, ["approach_speed_mps=0.2"])
    touch = info["predicted_touch_s"]
    assert touch > 1.2 and info["predicted_body"] == "chain1_link1"
    assert sets == [f"duration_s={math.ceil(1e3 * (touch + geo.TAIL_S)) / 1e3:g}"]
    assert info["lengthened_from_s"] == 1.2
    # the same touch time from the move profile directly: dwell + time to the touching fraction
    doc = geo.apply_sets(yaml.safe_load(L1.read_text()), ["approach_speed_mps=0.2"])
    t = geo.first_touch(doc)
    x0, x1 = geo.waypoints(doc)
    assert touch == pytest.approx(0.2 + geo.move_time(doc, x0, x1, t.path_s), abs=1e-3)
    # the cruise at 0.2 m/s: a quarter of the speed takes longer than at 0.45 m/s
    _, fast = scenario.contact_duration_sets(L1, [])
    assert fast["predicted_touch_s"] < touch


def test_file_durations_leave_time_to_react_at_their_own_speed():
    for name in scenario.CONTACT_SCENARIOS:
        f = SCEN / f"{name}.yaml"
        sets, info = scenario.contact_duration_sets(f, [])
        doc = yaml.safe_load(f.read_text())
        assert sets == [] and info["duration_s"] == doc["duration_s"], (name, info)
        assert doc["duration_s"] >= info["predicted_touch_s"] + geo.MIN_TAIL_S, name


def test_explicit_too_short_duration_is_refused_with_file_key_needed_given():
    with pytest.raises(SystemExit) as e:
        scenario.contact_duration_sets(L1, ["approach_speed_mps=0.2", "duration_s=1.2"])
    msg = str(e.value)
    assert str(L1) in msg and "'duration_s'" in msg and "got 1.2 s" in msg
    assert "expected at least 1.346 s" in msg, msg
    # long enough: kept as given
    sets, info = scenario.contact_duration_sets(L1, ["approach_speed_mps=0.2", "duration_s=1.4"])
    assert sets == [] and info["duration_s"] == 1.4


def test_no_contact_scenarios_are_left_alone():
    assert scenario.contact_duration_sets(SCEN / "contact_free_rectangle.yaml", []) == ([], None)


def test_obstacle_out_of_reach_runs_the_whole_move():
    sets, info = scenario.contact_duration_sets(L1, [OUT_OF_REACH])
    assert info["predicted_touch_s"] is None and "never touched" in info["note"]
    doc = geo.apply_sets(yaml.safe_load(L1.read_text()), [OUT_OF_REACH])
    assert sets == [f"duration_s={math.ceil(1e3 * (geo.move_end_s(doc) + geo.TAIL_S)) / 1e3:g}"]


def _inproc(tmp_path, name, *sets, check=True):
    from reflex_tools import paths

    if paths.have_services() or not (paths.bin_dir() / "reflex-inproc").exists():
        pytest.skip("service executables / reflex-inproc not built")
    args = ["scenario", "run", name, "--transport", "inproc", "--out", tmp_path / name, "-q"]
    for s in sets:
        args += ["--set", s]
    r = reflex(*args, check=check, timeout=300)
    return r, summary(tmp_path / name)


@pytest.mark.parametrize("speed", [0.2, 0.8])
def test_link1_collision_reaches_its_contact(tmp_path, speed):
    r, s = _inproc(tmp_path, "link1_collision", f"approach_speed_mps={speed}")
    assert r.returncode == 0 and s["run"]["status"] == "ok"
    c = s["contact"]
    assert c["occurred"] and c["missed"] is None and c["bodies"][0] == "chain1_link1"
    pred = s["run"]["duration"]["predicted_touch_s"]
    assert abs(c["onset_s"] - pred) < 0.01, (c["onset_s"], pred)   # the geometry's time of first touch
    assert s["duration_s"] >= pred + geo.MIN_TAIL_S
    assert s["reaction"]["triggered"] and s["reaction"]["trigger_s"] >= c["onset_s"]


def test_contact_scenario_without_contact_fails_with_the_reason(tmp_path):
    r, s = _inproc(tmp_path, "link1_collision", OUT_OF_REACH, check=False)
    assert r.returncode == 1
    assert s["run"]["status"] == "failed" and s["run"]["exit_status"] == 0   # the process itself ran fine
    m = s["contact"]["missed"]
    assert not s["contact"]["occurred"] and m["closest_body"] == "chain1_link1"
    assert "contact scenario link1_collision (collision) made no contact: chain1_link1 came no closer than" \
        in m["reason"] and m["reason"] in s["run"]["failure"] and m["reason"] in r.stderr
    # the clearance from the recorded true poses equals the planned path's (the controller tracks it
    # within a few mm): the least gap of chain1_link1 to the obstacle along the straight p2p move
    doc = geo.apply_sets(yaml.safe_load(L1.read_text()), [OUT_OF_REACH])
    chains, _ = geo.load_robot(doc["robot"])
    o = np.array(doc["obstacle"]["position_m"])
    x0, x1 = geo.waypoints(doc)
    gap = min(geo.closest(*geo.bodies_at(chains, x0 + f * (x1 - x0))["chain1_link1"], o)[1]
              for f in np.linspace(0, 1, 401)) - doc["obstacle"]["radius_m"] - geo.LINK1_RADIUS_M
    assert gap > 0.03 and abs(m["clearance_mm"] - 1e3 * gap) < 3.0, (m, gap)
    assert s["duration_s"] >= geo.move_end_s(doc)   # the whole move ran before the verdict


def test_campaign_records_a_missed_contact_as_a_failed_run(tmp_path):
    from reflex_tools import paths

    if paths.have_services():
        pytest.skip("service executables not built")
    # the geometry predicts the touch (it ignores obstacle.enabled), the simulator has no obstacle
    spec = tmp_path / "spec.yaml"
    spec.write_text("name: missed\nmethods: [direct_ekf]\ntransport: inproc\ncontact:\n"
                    "  scenarios: [platform_collision]\n  sets: [\"obstacle.enabled=false\"]\n  tail_s: 0.2\n")
    r = reflex("campaign", "run", spec, "--out", tmp_path / "c", check=False, timeout=600)
    assert r.returncode == 1, r.stderr
    res = [json.loads(p.read_text()) for p in (tmp_path / "c").rglob("result.json")]
    assert len(res) == 1 and res[0]["status"] == "failed" and not res[0].get("retry")
    assert res[0]["reason"].startswith("contact scenario platform_collision (collision) made no contact"), res[0]
