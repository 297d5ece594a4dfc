"""`reflex up --record DIR` (isolated, in its own network namespace): the real services of a short
lockstep launch and the scenario runs' recorder; the log it leaves is readable (logread), holds
every pipeline channel and every service's status, is complete by its publishers' counters, and
exports (MCAP) with the same messages per channel."""
import json
import shutil
import subprocess
import sys

import pytest

from reflex_tools import cli
from reflex_tools.logread import read_log
from reflex_tools.paths import (CH_IMU, CH_JOINTS, CH_SAFETY, CH_STATE, CH_STATUS, CH_TRUTH,
                                CH_WRENCH)

SECONDS = 1.5

LAUNCH = """\
description: sim.yaml's pipeline, a short lockstep run (test_up_record)
ready_timeout_s: 60
stop_timeout_s: 5
processes:
  - name: safety
    command: ${REFLEX_BIN}/reflex-safety
    args: [--mode, lockstep]
  - name: detector
    command: ${REFLEX_BIN}/reflex-detector
    args: [--config, "${REPO}/config/detector.yaml"]
  - name: estimator
    command: ${REFLEX_BIN}/reflex-estimator
  - name: bridge
    command: ${REFLEX_BIN}/reflex-bridge
    args: [--scenario, "${REPO}/config/scenarios/contact_free_rectangle.yaml", --mode, lockstep,
           --set, "duration_s=%s"]
    ready: none
    ends_run: true
"""


@pytest.fixture
def need_up(need_services):
    if not (shutil.which("unshare") and shutil.which("ip")):
        pytest.skip("unshare / ip not available: no private network namespace")


def test_up_record_leaves_a_readable_log(need_up, tmp_path):
    launch = tmp_path / "short.yaml"
    launch.write_text(LAUNCH % SECONDS)
    rec = tmp_path / "rec"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "up", str(launch), "--isolated",
                        "--record", str(rec)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    logs = sorted(rec.glob("up_*.lcmlog"))
    assert len(logs) == 1, sorted(p.name for p in rec.iterdir())
    log = read_log(str(logs[0]))               # complete framing: no truncated last event
    samples = int(SECONDS * 1000)
    assert len(log.joints["seq"]) == samples and log.joints["seq"].tolist() == list(range(samples))
    for ch in (CH_JOINTS, CH_IMU, CH_TRUTH, CH_STATE, CH_WRENCH, CH_SAFETY, CH_STATUS):
        assert log.counts.get(ch, 0) > 0, (ch, log.counts)
    assert {"bridge", "estimator", "detector", "safety"} <= set(log.status)
    assert len(log.safety["seq"]) >= samples     # every sample answered (lockstep)
    info = json.loads((rec / (logs[0].name + ".record.json")).read_text())
    assert info["complete"] is True and info["recorder"]["name"] == "reflex-record", info
    assert info["channels"][CH_JOINTS]["recorded"] == samples
    assert "recorded " + str(logs[0]) in r.stdout
    # the real log exports: MCAP with the same messages per channel as logread decodes
    from mcap.reader import make_reader

    out = tmp_path / "up.mcap"
    assert cli.main(["export", str(logs[0]), "--format", "mcap", "--out", str(out)]) == 0
    with open(out, "rb") as f:
        stats = make_reader(f).get_summary().statistics
    with open(out, "rb") as f:
        chans = {c.id: c.topic for c in make_reader(f).get_summary().channels.values()}
    got = {chans[cid]: n for cid, n in stats.channel_message_counts.items()}
    assert got == {ch: n for ch, n in log.counts.items() if ch.startswith("REFLEX_")}


def test_up_record_refuses_a_file(need_up, tmp_path):
    f = tmp_path / "not_a_dir"
    f.write_text("x")
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "up", "--isolated", "--record", str(f)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "not a directory" in (r.stdout + r.stderr)
    assert f.read_text() == "x"
