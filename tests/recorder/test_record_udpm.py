"""reflex-record on a real udpm group in a private namespace: every message recorded byte for byte
(bytes after the encoding, a fragmented message, empty payloads), nothing lost while the recorder
is stalled, a valid log for lcm.EventLog and lcm-logplayer, clear errors, no half-written output."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO / "tools"))
from reflex_tools import paths  # noqa: E402

NETNS = str(REPO / "tools" / "netns-run")


@pytest.fixture
def recorder():
    exe = paths.bin_dir() / "reflex-record"
    if not os.access(exe, os.X_OK):
        pytest.skip(f"reflex-record not built ({exe})")
    return str(exe)


def events(path):
    log = lcm.EventLog(str(path), "r")
    try:
        return [(e.eventnum, e.timestamp, e.channel, bytes(e.data)) for e in log]
    finally:
        log.close()


def peer(recorder, out, *args):
    r = subprocess.run([NETNS, sys.executable, str(HERE / "record_peer.py"), recorder, str(out), *args],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_every_message_verbatim_through_a_stall(recorder, tmp_path):
    out = tmp_path / "rec.lcmlog"
    res = peer(recorder, out, "--burst", "5000", "--stall-ms", "300")
    assert res["rc"] == 0, res["stderr"]
    assert not (tmp_path / "rec.lcmlog.partial").exists()
    ev = events(out)
    got = [(ch, data.hex()) for _, _, ch, data in ev if ch != "LCM_SELF_TEST"]
    sent = [tuple(s) for s in res["sent"]]
    assert len(sent) == 5000 + 6
    assert got == sent                                      # all, in order, byte for byte
    assert got[-1][0] == "REFLEX_AFTER_STOP"                # sent 50 ms after SIGINT: still recorded
    assert [e[0] for e in ev] == list(range(len(ev)))      # eventnum from 0
    now_us = time.time() * 1e6
    assert all(abs(e[1] - now_us) < 600e6 for e in ev)      # the kernel's receive time (wall clock)
    st = json.loads((tmp_path / "rec.lcmlog.stats.json").read_text())
    assert st["complete_file"] and st["kernel_drops"] == 0
    assert st["not_lcm"] == 1 and st["malformed"] == 0
    assert st["fragmented_messages"] == 1 and st["fragments"] >= 4
    assert st["events"] == len(ev) and st["channels"]["REFLEX_CH3"] == len(range(3, 5000, 7))
    assert st["max_batch"] == 64                            # the stall's backlog came in full batches
    assert "kernel drops 0" in res["stderr"]


def test_a_small_receive_buffer_shows_the_kernel_drops(recorder, tmp_path):
    """The same stall with a 64 KiB buffer: the kernel drops, and the recorder says how many (the
    check the default 64 MiB buffer passes above)."""
    out = tmp_path / "small.lcmlog"
    res = peer(recorder, out, "--burst", "5000", "--stall-ms", "300", "--rcvbuf", "65536")
    st = json.loads((tmp_path / "small.lcmlog.stats.json").read_text())
    n = len([e for e in events(out) if e[2] != "LCM_SELF_TEST"])
    assert st["kernel_drops"] > 0
    assert n < len(res["sent"]) <= n + st["kernel_drops"]   # each loss is accounted for


def test_lcm_logplayer_replays_the_log_verbatim(recorder, tmp_path):
    orig = tmp_path / "orig.lcmlog"
    peer(recorder, orig, "--burst", "300", "--stall-ms", "0")
    again = tmp_path / "again.lcmlog"
    script = (f'{recorder} --out {again} --lcm-url "$LCM_DEFAULT_URL" & r=$!; sleep 0.3; '
              f'{paths.lcm_tool("lcm-logplayer")} -s 20 --lcm-url="$LCM_DEFAULT_URL" {orig}; sleep 0.3; '
              'kill -INT $r; wait $r')
    r = subprocess.run([NETNS, "bash", "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr

    def content(p):
        return [(ch, d) for _, _, ch, d in events(p) if ch != "LCM_SELF_TEST"]

    assert content(again) == content(orig) and len(content(orig)) == 306


def test_bad_arguments_are_refused_with_the_reason(recorder, tmp_path):
    def run(*args):
        return subprocess.run([recorder, *args], capture_output=True, text=True, timeout=10)

    r = run("--lcm-url", "udpm://239.255.76.67:7667?bogus=1", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "unknown option 'bogus'" in r.stderr
    r = run("--lcm-url", "udpm://10.1.2.3:7667", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "not multicast" in r.stderr
    r = run("--rcvbuf", "12", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "--rcvbuf '12'" in r.stderr
    r = run("--lcm-url", "udpm://239.255.76.67:7667")
    assert r.returncode == 2 and "--out FILE is required" in r.stderr
    existing = tmp_path / "exists.lcmlog"
    existing.write_bytes(b"keep")
    r = run("--out", str(existing), "--lcm-url", "udpm://239.255.76.67:7667")
    assert r.returncode == 2 and "exists" in r.stderr and existing.read_bytes() == b"keep"
    assert not list(tmp_path.glob("*.partial"))
    assert run("--help").returncode == 0


def test_killed_recorder_leaves_only_a_partial_file(recorder, tmp_path):
    """SIGKILL gives no chance to finish: the output name never holds a half-written log."""
    out = tmp_path / "k.lcmlog"
    script = f'{recorder} --out {out} --lcm-url "$LCM_DEFAULT_URL" & r=$!; sleep 0.3; kill -KILL $r; wait $r'
    subprocess.run([NETNS, "bash", "-c", script], capture_output=True, text=True, timeout=30)
    assert not out.exists() and (tmp_path / "k.lcmlog.partial").exists()
