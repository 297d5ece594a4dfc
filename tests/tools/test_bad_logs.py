"""Tools refuse bad input (issue 19, item 8): `reflex report`, `reflex replay` and the threshold
derivation on a missing, empty, text, random, truncated, corrupt or foreign log exit 2 with one line
naming the file and what is wrong, print no traceback and write nothing. The log reader checks every
event's lengths against the file size (an event claiming 2 GB is refused, not allocated)."""
import math
import os
import random
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from reflex_tools import analysis, logread
from reflex_tools.logread import LogError

import synth  # tests/tools/synth.py: logs with known answers

REPO = Path(__file__).resolve().parents[2]


def _event(channel: bytes, data: bytes, num=0, ts=0, datalen=None, chlen=None) -> bytes:
    """One lcm-logger event; datalen / chlen override the length fields (to lie)."""
    return struct.pack(">Iqqii", logread.SYNC, num, ts, len(channel) if chlen is None else chlen,
                       len(data) if datalen is None else datalen) + channel + data


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A small valid reflex log (force step: truth, state, wrench, contact, safety)."""
    p = tmp_path_factory.mktemp("good") / "step.lcmlog"
    synth.write_step_log(str(p), n=300, onset_k=150, stop_k=200, fp_numeric_k=50)
    return p


def _foreign_log(path: Path):
    import lcm

    log = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(20):
        log.write_event(k * 1000, "OTHER_ROBOT_POSE", struct.pack(">qd", k, 0.5 * k))
        log.write_event(k * 1000, "CAMERA", b"\x00" * 64)
    log.close()


def _wrong_type_log(path: Path):
    """Valid joints, IMU and safety, but REFLEX_WRENCH carries joints_t (another fingerprint)."""
    import lcm

    t = logread.ensure_types()
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(10):
        j = t.joints_t(); j.seq = k; j.utime = k * 1000
        i = t.imu_t(); i.seq = k; i.utime = k * 1000
        s = t.safety_cmd_t(); s.seq = k; s.answers_seq = k; s.utime = k * 1000; s.reason = ""
        log.write_event(k * 1000, "REFLEX_JOINTS", j.encode())
        log.write_event(k * 1000, "REFLEX_IMU", i.encode())
        log.write_event(k * 1000, "REFLEX_WRENCH", j.encode())
        log.write_event(k * 1000, "REFLEX_SAFETY", s.encode())
    log.close()


def _cut(good: Path, keep_of_last: int) -> bytes:
    """The good log cut `keep_of_last` bytes into its last event."""
    data = good.read_bytes()
    off = last = 0
    while off < len(data):
        last = off
        _, _, _, cl, dl = struct.unpack_from(">Iqqii", data, off)
        off += 28 + cl + dl
    return data[:last + keep_of_last]


# name -> (builder(path, good_log), expected message fragment)
CASES = {
    "missing": (None, ": no such file (expected an LCM log file)"),
    "directory": (lambda p, g: p.mkdir(), "is a directory, not an LCM log file"),
    "empty": (lambda p, g: p.write_bytes(b""), "empty file (0 bytes), not an LCM log"),
    "text": (lambda p, g: p.write_text("# not a log\nREFLEX_WRENCH 1 2 3\n" * 50),
             "not an LCM log (no event sync word"),
    "random": (lambda p, g: p.write_bytes(random.Random(7).randbytes(20000)), "not an LCM log"),
    # the step log ends with a REFLEX_STATE event of 8 data bytes
    "truncated_mid_event": (lambda p, g: p.write_bytes(_cut(g, 28 + 12 + 5)),
                            "claims 12 + 8 bytes, only 17 remain (a recording cut short?)"),
    "truncated_in_header": (lambda p, g: p.write_bytes(_cut(g, 10)),
                            "an incomplete event header (10 of 28 bytes)"),
    "claims_2GB_last": (lambda p, g: p.write_bytes(g.read_bytes() + _event(b"REFLEX_WRENCH", b"\x01" * 100,
                                                                              datalen=0x7FFFFFFF)),
                        "claims 13 + 2147483647 bytes, only 113 remain"),
    "claims_2GB_mid": (lambda p, g: p.write_bytes(_event(b"REFLEX_WRENCH", b"\x01" * 100, datalen=0x7FFFFFF0)
                                                   + g.read_bytes()),
                       "corrupt at byte 0: event 0 claims 13 + 2147483632 bytes, beyond the end"),
    "bad_channel_len": (lambda p, g: p.write_bytes(g.read_bytes() + _event(b"X", b"", chlen=-5)),
                        "has channel length -5"),
    "garbage_tail": (lambda p, g: p.write_bytes(g.read_bytes() + b"garbage after the last event"),
                     "are not an LCM event (no sync word"),
    "foreign": (lambda p, g: _foreign_log(p), "no REFLEX_* channels (a valid LCM log of 40 events"),
    "wrong_type": (lambda p, g: _wrong_type_log(p), "channel REFLEX_WRENCH has 10 message(s) but none decodes"),
}


def _make(case, tmp_path, good):
    build, want = CASES[case]
    p = tmp_path / f"{case}.lcmlog"
    if build is not None:
        build(p, good)
    return p, want


def _cli(*args, timeout=120):
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "tools")] + [x for x in [env.get("PYTHONPATH")] if x])
    return subprocess.run([sys.executable, "-m", "reflex_tools.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env)


def _refused(r, log: Path, want: str, tool: str):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr + r.stdout, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"reflex {tool}: error: {log}"), lines[0]
    assert want in lines[0], lines[0]


class _Run:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def _cli_here(capsys, *args):
    """The CLI in this process (quicker than a subprocess; report never re-executes itself)."""
    from reflex_tools import cli

    rc = cli.main([str(a) for a in args])
    cap = capsys.readouterr()
    return _Run(rc, cap.out, cap.err)


@pytest.mark.parametrize("case", sorted(CASES))
def test_report_refuses(case, tmp_path, good, capsys):
    log, want = _make(case, tmp_path, good)
    out = tmp_path / "rep"
    r = _cli_here(capsys, "report", log, "--out", out)
    _refused(r, log, want, "report")
    assert not out.exists(), list(out.iterdir())


def test_report_missing_file_no_traceback(tmp_path):
    # the original finding: a missing log gave a Python traceback
    log = tmp_path / "nope.lcmlog"
    r = _cli("report", log, "--out", tmp_path / "rep")
    _refused(r, log, "no such file (expected an LCM log file)", "report")
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_refuses(case, tmp_path, good):
    # checked before any namespace or service is started: no executables needed
    log, want = _make(case, tmp_path, good)
    out = tmp_path / "rp"
    r = _cli("replay", log, "--out", out)
    _refused(r, log, want, "replay")
    assert not out.exists()


@pytest.mark.parametrize("case", sorted(CASES))
def test_derive_thresholds_refuses(case, tmp_path, good):
    log, want = _make(case, tmp_path, good)
    with pytest.raises(LogError) as e:
        analysis.derive_thresholds(str(log))
    assert str(e.value).startswith(str(log)) and want in str(e.value)


def test_report_and_replay_name_the_missing_channel(tmp_path, good, capsys):
    # a reflex log without the detector's output: report needs REFLEX_WRENCH
    import lcm

    p = tmp_path / "joints_only.lcmlog"
    t = logread.ensure_types()
    log = lcm.EventLog(str(p), "w", overwrite=True)
    for k in range(5):
        j = t.joints_t(); j.seq = k; j.utime = k * 1000
        log.write_event(k * 1000, "REFLEX_JOINTS", j.encode())
    log.close()
    r = _cli_here(capsys, "report", p, "--out", tmp_path / "rep")
    _refused(r, p, "lacks channel REFLEX_WRENCH (has: REFLEX_JOINTS), needed for the detection analysis",
             "report")
    # the step log has no IMU: nothing to replay
    r = _cli("replay", good, "--out", tmp_path / "rp")
    _refused(r, good, "lacks channel REFLEX_IMU (has: REFLEX_CONTACT, REFLEX_JOINTS, REFLEX_SAFETY, REFLEX_STATE, REFLEX_TRUTH, REFLEX_WRENCH), needed for the replay", "replay")
    assert not (tmp_path / "rep").exists() and not (tmp_path / "rp").exists()
    with pytest.raises(LogError, match="lacks channel REFLEX_WRENCH"):
        analysis.derive_thresholds(str(p))
    with pytest.raises(LogError, match="no finite REFLEX_WRENCH estimates of mo_k20 after the first 0.2 s"):
        analysis.derive_thresholds(str(good), methods=["direct_ekf", "mo_k20"])


def test_report_other_inputs_refused(tmp_path, good, capsys):
    out = tmp_path / "rep"
    r = _cli_here(capsys, "report", good, "--out", out, "--thresholds", tmp_path / "nope.yaml")
    _refused(r, tmp_path / "nope.yaml", "no such file (expected a thresholds file)", "report")
    bad = tmp_path / "thr.yaml"
    bad.write_text("thresholds:\n  direct_ekf: [20, 20]\n")
    r = _cli_here(capsys, "report", good, "--out", out, "--thresholds", bad)
    _refused(r, bad, "thresholds.direct_ekf: expected 3 finite numbers > 0", "report")
    r = _cli_here(capsys, "report", good, "--out", out, "--calib-log", good)   # no REFLEX_IMU in the step log
    _refused(r, good, "lacks channel REFLEX_IMU (has: REFLEX_CONTACT, REFLEX_JOINTS, REFLEX_SAFETY, REFLEX_STATE, REFLEX_TRUTH, REFLEX_WRENCH), needed for the IMU calibration figure", "report")
    assert not out.exists()


def test_report_truncated_allowed_with_warning(tmp_path, good, capsys):
    # a run killed at the end: --allow-truncated reports on the complete events, with a warning
    log, _ = _make("truncated_mid_event", tmp_path, good)
    r = _cli_here(capsys, "report", log, "--out", tmp_path / "rep")
    assert r.returncode == 2 and "--allow-truncated reports on them" in r.stderr
    r = _cli_here(capsys, "report", log, "--out", tmp_path / "rep", "--allow-truncated")
    assert r.returncode == 0, r.stderr
    assert "warning:" in r.stderr and "truncated at byte" in r.stderr
    for f in ("accel.png", "forces.png", "report_summary.json"):
        assert (tmp_path / "rep" / f).stat().st_size > 500
    assert not [p for p in (tmp_path / "rep").iterdir() if p.name.startswith(".")], "temp files left"
    lg = logread.read_log(str(log), allow_truncated=True)
    full = logread.read_log(str(good))
    assert sum(lg.events.values()) == sum(full.events.values()) - 1
    assert lg.truncated["complete_events"] == sum(lg.events.values())
    # a log cut inside its first event has nothing to report on: refused with the flag too
    first = tmp_path / "first.lcmlog"
    first.write_bytes(good.read_bytes()[:20])
    r = _cli_here(capsys, "report", first, "--out", tmp_path / "rep3", "--allow-truncated")
    _refused(r, first, "truncated at byte 0: an incomplete event header (20 of 28 bytes)", "report")
    # a garbage or wrongly-sized event is never "truncated": still refused with the flag
    log2, _ = _make("claims_2GB_mid", tmp_path, good)
    r = _cli_here(capsys, "report", log2, "--out", tmp_path / "rep2", "--allow-truncated")
    _refused(r, log2, "corrupt at byte 0", "report")


def test_reader_matches_lcm_eventlog(good):
    import lcm

    ours = list(logread.iter_events(str(good)))
    theirs = [(e.timestamp, e.channel, e.data) for e in lcm.EventLog(str(good), "r")]
    assert len(ours) == len(theirs) > 1000
    assert ours == theirs


def test_length_claim_is_not_allocated(tmp_path, good):
    """An event claiming 2 GB under a 1 GB address-space limit: refused with the message, while
    lcm.EventLog's reader would have to allocate it (and dies: datalen + 1 overflows)."""
    log, want = _make("claims_2GB_last", tmp_path, good)
    code = ("import resource, sys\n"
            "resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))\n"
            "from reflex_tools import logread\n"
            "try:\n"
            "    logread.read_log(sys.argv[1])\n"
            "except logread.LogError as e:\n"
            "    print(e); sys.exit(3)\n")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "tools")] + [x for x in [env.get("PYTHONPATH")] if x])
    r = subprocess.run([sys.executable, "-c", code, str(log)], capture_output=True, text=True, env=env,
                       timeout=60)
    assert r.returncode == 3, (r.returncode, r.stdout, r.stderr)
    assert want in r.stdout


@pytest.fixture
def detector_exe():
    """reflex-calib: the one threshold derivation (`reflex-detector derive-thresholds` moved there)."""
    from reflex_tools import paths

    exe = paths.service_exe("calib")
    if not os.access(exe, os.X_OK):
        pytest.skip(f"reflex-calib not built ({exe})")
    return exe


def _derive(exe, log, out, cfg):
    return subprocess.run([str(exe), "thresholds", "--log", str(log), "--out", str(out),
                           "--config", str(cfg)], capture_output=True, text=True, timeout=60)


@pytest.fixture(scope="module")
def bank3(tmp_path_factory):
    """A detector config whose bank is the step log's methods (direct_ekf, direct_numeric, mo_k135)."""
    p = tmp_path_factory.mktemp("cfg") / "detector3.yaml"
    p.write_text("mo_gains_per_s: [135]\n")
    return p


@pytest.mark.parametrize("case", sorted(CASES))
def test_detector_derive_thresholds_refuses(case, tmp_path, good, detector_exe, bank3):
    """`reflex-calib thresholds` (C++, service::LogReader; was `reflex-detector derive-thresholds`):
    the same bad logs, exit 1 (calib's "cannot be calibrated"), one line naming the file, no
    thresholds file (an event claiming 2 GB crashed it: SIGSEGV)."""
    log, want = _make(case, tmp_path, good)
    out = tmp_path / "thr.yaml"
    r = _derive(detector_exe, log, out, bank3)
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    # worded as calib's other commands word a bad log ("cannot open LCM log X: ...", "bad LCM log X: ...")
    assert len(lines) == 1 and lines[0].startswith("reflex-calib thresholds: ") and f"{log}: " in lines[0], r.stderr
    assert want in lines[0], lines[0]
    assert not out.exists()


def test_detector_derive_thresholds_good_and_cut(tmp_path, good, detector_exe, bank3):
    out = tmp_path / "thr.yaml"
    r = _derive(detector_exe, good, out, bank3)
    assert r.returncode == 0, r.stderr
    import yaml

    thr = yaml.safe_load(out.read_text())["thresholds"]
    assert thr["direct_ekf"][0] == pytest.approx(2 * 50.0)        # factor 2 x the 50 N step
    # the MO lag at the last contact sample (k 249, 99 ms after the onset at 150), eq. (4)
    assert thr["mo_k135"][0] == pytest.approx(2 * 50.0 * (1 - math.exp(-135 * 0.099)), rel=1e-5)
    # the same log cut in its last event: refused, nothing written (it wrote thresholds before)
    cut, _ = _make("truncated_mid_event", tmp_path, good)
    out2 = tmp_path / "thr2.yaml"
    r = _derive(detector_exe, cut, out2, bank3)
    assert r.returncode == 1 and "truncated at byte" in r.stderr and not out2.exists(), r.stderr
