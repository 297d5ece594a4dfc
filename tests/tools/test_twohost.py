"""Two hosts (issue 19, item 9): the pipeline split across a "robot PC" (bridge) and a "control PC"
(estimator, detector, safety, recorder), network namespaces on one link (reflex_tools.hosts), udpm
?ttl=1, one shared deployment key file; a rogue on a third PC of the link. Everything runs in a
private namespace (twohost_drill.py under tools/netns-run); this module asserts on its drill.json.
About 50 s."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from reflex_tools import hosts, metrics, paths
from reflex_tools.scenario import CONTACT_SCENARIOS

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]


@pytest.fixture(scope="module")
def drill(tmp_path_factory):
    if paths.have_services():
        pytest.skip(f"service executables not built: {paths.have_services()} missing in {paths.bin_dir()}")
    out = tmp_path_factory.mktemp("twohost")
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    env.pop("REFLEX_KEYS", None)
    r = subprocess.run([str(REPO / "tools" / "netns-run"), sys.executable, str(HERE / "twohost_drill.py"), str(out)],
                       capture_output=True, text=True, timeout=400, env=env)
    assert r.returncode == 0, f"drill failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return json.loads((out / "drill.json").read_text())


def test_link_refused_in_the_machines_namespace(monkeypatch):
    # the check comes before anything is made: nothing is created here
    monkeypatch.delenv("REFLEX_IN_NETNS", raising=False)
    assert not hosts.private_namespace()
    with pytest.raises(hosts.HostsError, match="machine's own network namespace"):
        hosts.Link(["robot", "control"])
    with pytest.raises(hosts.HostsError, match="distinct"):
        hosts.Link(["robot", "robot"])


def test_topology_ttl_and_teardown(drill):
    topo = drill["topology"]
    assert [topo[n]["addr"] for n in ("robot", "control", "rogue")] == ["10.19.0.1", "10.19.0.2", "10.19.0.3"]
    # multicast leaves each host by its link, not lo; the switch namespace reaches them by the bridge
    assert all(topo[n]["mcast_dev"] == "eth0" for n in ("robot", "control", "rogue"))
    assert topo["switch"]["mcast_dev"] == hosts.BRIDGE
    # ttl=1 crosses the link, ttl=0 stays on the sending host
    assert drill["probe"]["control"] == ["ttl1"] and drill["probe"]["rogue"] == ["ttl1"]
    assert drill["probe"]["robot"] == ["ttl0", "ttl1"]
    # torn down: no bridge or veth left, the namespace's multicast route back on lo
    assert hosts.BRIDGE not in drill["after_close"]["links"] and "rx0" not in drill["after_close"]["links"]
    assert drill["after_close"]["mcast_dev"].startswith("224.0.0.0/4 dev lo")


def test_contact_suite_across_two_hosts_as_on_one(drill):
    assert drill["scenarios"] == CONTACT_SCENARIOS
    samples = 0
    for name in CONTACT_SCENARIOS:
        one, two = drill["one_host"][name], drill["two_host"][name]
        for run in (one, two):
            assert run["exit_status"] == 0, (name, run["failure"])
            assert set(run["exits"].values()) == {"exit status 0"}, run["exits"]
            assert not any(run["gaps"].values()), run["gaps"]
            # authenticated throughout, nothing rejected
            for svc, c in run["auth"].items():
                assert c["auth_ok"] > 0 and sum(v for k, v in c.items() if k != "auth_ok") == 0, (name, svc, c)
        fp = two["fp"]
        assert fp["contact"]["occurred"] and fp["reaction"]["triggered"], (name, fp)
        assert fp["detect_s"]["direct_ekf"] is not None and fp["reaction"]["stopped_s"] is not None
        assert fp["reaction"]["latched"] and fp["reaction"]["final_mode"] != "RUN"
        # lockstep: the same detection sample, reaction, and bit for bit the same estimates
        assert fp == one["fp"], name
        # where the processes ran: bridge on the robot PC, the rest and the recorder on the control PC
        cmd = two["commands"]
        robot_ns, control_ns = cmd["bridge"][1], cmd["safety"][1]
        assert cmd["bridge"][0] == "nsenter" and robot_ns != control_ns
        # the robot PC with a key file of only the bridge's and the safety's keys
        assert cmd["bridge"][3:5] == ["env", f"REFLEX_KEYS={drill['keys']['robot']}"]
        assert drill["keys"]["robot_sources"] == ["bridge", "safety"]
        assert all(cmd[p][:2] == ["nsenter", control_ns] for p in ("estimator", "detector", "safety", "logger"))
        assert any("ttl=1" in a for a in cmd["logger"])
        assert all(c[0] != "nsenter" for c in one["commands"].values())
        samples += fp["samples"]
    # the pipeline crossed the link: joints + IMU + truth out of the robot PC, state + wrench +
    # safety out of the control PC, per sample; the rogue PC sees it all without sending
    lp = drill["link_packets"]
    assert lp["robot"]["tx_packets"] >= 3 * samples and lp["control"]["tx_packets"] >= 3 * samples, (lp, samples)
    assert lp["rogue"]["rx_packets"] >= 6 * samples and lp["rogue"]["tx_packets"] < 50, lp


def test_rogue_cannot_move_the_held_robot(drill):
    r = drill["rogue_run"]
    rep = r["rogue"]
    assert rep["attacked"] and not rep["send_errors"], rep
    sent = rep["sent"]
    # it answered the held robot's samples with RUN, unsigned and under a key of its own, reset,
    # masked the wrenches, replayed recorded authentic commands
    assert rep["samples_attacked"] >= 200 and sent["run_unsigned"] == rep["samples_attacked"], rep
    assert sent["run_own_key"] >= 200 and sent["run_wrong_source"] >= 50 and sent["wrench_unsigned"] >= 200
    assert sent["reset_unsigned"] >= 10 and sent["reset_own_key"] >= 10
    assert sent["replay_safety"] >= 10 and sent["replay_wrench"] >= 10
    # the safety held the robot (on the contact; on a loaded machine a host pause may stop it
    # first: the rogue attacks from whichever hold comes), the robot came to rest after the safety's
    # last motion command (its retract) and, under STOP / HOLD only, stayed there to the end
    reaction = r["reaction"]
    assert reaction["triggered"] and reaction["latched"] and reaction["final_mode"] != "RUN", reaction
    assert set(r["last_motion_command"]["modes_after"]) <= {1, 4} and r["rest_s"] is not None, r
    assert r["rest_samples_under_attack"] >= 1000, r
    assert r["max_speed_after_rest_mps"] < metrics.REST_V_MPS, r
    assert r["drift_after_rest_m"] < 1e-3, r
    # every command the safety sent from the attack on holds; the bridge never resumed, no reset taken
    assert r["authentic_run_cmds_after_attack"] == 0 and r["authentic_cmds_after_attack"] > 1000, r
    assert not any("resumed on RUN" in s[2] for s in r["bridge_states"]), r["bridge_states"]
    assert not any("reset" in s[2] and "accepted" in s[2] for s in r["safety_states"])
    # the drops are counted where they arrived
    b, s = r["status"]["bridge"], r["status"]["safety"]
    assert b["auth_unauthenticated"] > 100 and b["auth_bad_mac"] > 100, b
    assert b["auth_wrong_source"] > 10 and b["auth_replayed"] > 0, b
    assert s["auth_unauthenticated"] > 100 and s["auth_bad_mac"] > 10 and s["auth_replayed"] > 0, s
    # the bridge's command handler saw only the commands the safety says it sent (its last status
    # may be a few behind), none of the rogue's hundreds
    assert b["safety_cmds"] <= s["commands"] + 5, (b, s)


def test_rogue_cannot_crash_anything(drill):
    r = drill["rogue_run"]
    sent = r["rogue"]["sent"]
    for kind in ("strlen_status", "strlen_safety", "strlen_contact", "strlen_reset", "lying_array",
                 "oversized", "random", "truncated"):
        assert sum(v for k, v in sent.items() if k.startswith(f"malformed_{kind}")) > 0, kind
    for kind in ("bad_magic", "no_channel_end", "long_channel", "frag_huge", "frag_offset", "frag_no",
                 "frag_zero", "frag_short"):
        assert sent.get(f"frame_{kind}", 0) > 0, kind
    assert r["run_exit"] == 0, r["failure"]
    assert set(r["exits"].values()) == {"exit status 0"}, r["exits"]
    # dropped before decoding: no service ever decoded a malformed message
    for svc in ("estimator", "detector", "safety"):
        assert r["status"][svc]["malformed"] == 0, (svc, r["status"][svc])
    assert r["status"]["bridge"]["malformed_msgs"] == 0
