"""Acceptance of the bridge's EtherCAT backend (issue 14): `reflex scenario run NAME --backend
ethercat` runs the pipeline against reflex-ethercat-emu with the scenario's MuJoCo world behind a
veth pair in the run's private namespace, realtime.

- The four contact scenarios give the same detection sample (+-1) and the same reaction as the sim
  backend in realtime mode (both summaries from their own recordings).
- Fault drills through the emulator, each ending with the drives' quick-stop controlword seen by
  the emulator within the configured time in its own sample time, and a latched STOP / FAULT with
  the reason on the bridge's status: link down, 5 frames dropped in a row, a drive fault, a slave
  falling back to SAFE-OP (full working counter) or PRE-OP, a wrong identity at start-up (clear
  start-up error, the drives never enabled), an IMU counter stall, the safety service killed.
- The board's IMU transport delay over the bus (stamped as the sim backend stamps it) and the sim's
  sensor drills through the emulator (IMU burst and stall, NaN encoder, NaN IMU).
Skipped, with the reason, only where namespaces / veth pairs / raw sockets are not permitted.
"""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
from reflex_tools import paths  # noqa: E402

paths.ensure_types()

T_MS = 1.0            # the scenarios' sample period
MAX_LOST = 3          # bus.max_lost_frames of config/hardware/imes_bench.yaml
STALL_CYCLES = 10     # imu.counter_stall_cycles
WATCHDOG_SAMPLES = 10  # the scenarios' watchdog_ms at 1 ms
QS_RE = re.compile(r"\[emu\] drive (\d): controlword 0x0002 \(quick stop\) at sample (-?\d+) \(frame (\d+), rx (\d+)\)")
CMD_RE = re.compile(r"\[emu\] cycle \d+: (.+?) \(sample (-?\d+), rx (\d+)\)")


def _bus_reason() -> str:
    """Why a namespace with a veth pair and raw sockets cannot be had here ('' if it can)."""
    if not all(os.access(paths.service_exe(n), os.X_OK) for n in ("bridge", "estimator", "detector", "safety",
                                                                    "ethercat-emu")):
        return f"service executables (incl. reflex-ethercat-emu) not built in {paths.bin_dir()}"
    # a build without the SOEM master (REFLEX_BUILD_ETHERCAT=AUTO offline) has no EtherCAT backend
    b = subprocess.run([str(paths.service_exe("bridge")), "--backend", "ethercat", "--scenario", "none",
                        "--mode", "lockstep"], capture_output=True, text=True, timeout=30)
    if "built without the EtherCAT master" in b.stderr:
        return "reflex-bridge was built without the EtherCAT master (SOEM not available at configure time)"
    r = subprocess.run([str(REPO / "tools" / "netns-run"), "sh", "-c",
                        "ip link add t0 type veth peer name t1 && python3 -c 'import socket; "
                        "socket.socket(socket.AF_PACKET, socket.SOCK_RAW)'"],
                       capture_output=True, text=True, timeout=30)
    if r.returncode != 0:
        return f"no private namespace with a veth pair and raw sockets here: {r.stderr.strip()[-300:]}"
    return ""


@pytest.fixture(scope="module")
def bus():
    why = _bus_reason()
    if why:
        pytest.skip(why)


def run(name, out, *extra, check=True, timeout=300):
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "run", name, "--out", str(out),
                        *map(str, extra)], capture_output=True, text=True, timeout=timeout, env=env)
    if check and r.returncode != 0:
        raise AssertionError(f"scenario run {name} {extra} -> {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return r


def summary(d) -> dict:
    return json.loads((Path(d) / "summary.json").read_text())


def bridge_status(s) -> dict:
    return s["log"]["status"]["bridge"]


def quick_stops(out) -> list[tuple[int, int, int, int]]:
    """(position, world sample, frame, rx) of each quick-stop controlword the emulator saw."""
    return [tuple(map(int, m.groups())) for m in QS_RE.finditer((Path(out) / "emu.log").read_text())]


def commands(out) -> list[tuple[str, int, int]]:
    return [(m.group(1), int(m.group(2)), int(m.group(3))) for m in CMD_RE.finditer((Path(out) / "emu.log").read_text())]


def detection(s) -> dict:
    r = s["reaction"]
    return {"trigger_ms": None if r["trigger_s"] is None else round(r["trigger_s"] * 1e3),
            "mode": r["mode"], "onset_ms": None if s["contact"]["onset_s"] is None else round(s["contact"]["onset_s"] * 1e3),
            "body": s["isolation"]["predicted"], "class": s["isolation"].get("class_predicted")}


CONTACT = ["platform_collision", "link1_collision", "link2_collision", "chain_clamping"]


@pytest.mark.parametrize("name", CONTACT)
def test_contact_scenario_same_as_sim(bus, tmp_path, name):
    sim = tmp_path / "sim"
    ec = tmp_path / "ethercat"
    run(name, sim, "--mode", "realtime")
    run(name, ec, "--backend", "ethercat")
    a, b = summary(sim), summary(ec)
    da, db = detection(a), detection(b)
    print(name, "sim", da, "ethercat", db)
    assert b["run"]["backend"] == "ethercat" and b["pipeline"]["mode"] == "realtime"
    assert da["trigger_ms"] is not None and db["trigger_ms"] is not None, (da, db)
    assert abs(da["trigger_ms"] - db["trigger_ms"]) <= 1, (da, db)       # the same detection sample +-1
    assert da["onset_ms"] is not None and abs(da["onset_ms"] - db["onset_ms"]) <= 1, (da, db)
    # the same reaction (mode, and the contact class that chooses it); the isolated body is not
    # compared: it comes from the 5 ms after the detection, when the controller already reacts to
    # the contact it sees only through the encoders (chain_clamping: platform here, chain2_link1
    # with the sim's exact state; docs/hardware.md "What was and was not tested")
    assert da["mode"] == db["mode"] and da["class"] == db["class"], (da, db)
    assert b["reaction"]["stopped_s"] is not None
    st = bridge_status(b)
    assert "backend ethercat fault" not in st["detail"], st
    # the world (the emulator) published the truth, the bridge none: one truth per bridge sample
    assert b["log"]["gaps"]["truth"] == 0 and b["log"]["gaps"]["joints"] == 0, b["log"]["gaps"]
    # the drives were never quick-stopped in a normal run
    assert quick_stops(ec) == []


def _drill(tmp_path, *extra, check=True):
    # platform_collision's motion, but a fault drill: the robot stops before the obstacle, so the
    # run declares no contact (a contact scenario that makes none is a failed run)
    out = tmp_path / "drill"
    r = run("platform_collision", out, "--backend", "ethercat", "--set", "duration_s=0.7",
            "--set", "contact_class=none", *extra, check=check)
    return out, r


STATES = {"OK": 0, "FAULT": 3, "STOPPED": 4}  # status_t


def _fault_end(out, reason_re, state="FAULT"):
    s = summary(out)
    st = bridge_status(s)
    assert st["state"] == STATES[state], st
    assert re.search(reason_re, st["detail"]), st["detail"]
    return s


def _stops_after(out, reason_re, command):
    """The drill ended in the bridge's fault (reason_re): the emulator's record of the command (the
    sample k0 and frame it ran at) and the drives' quick stops."""
    _fault_end(out, reason_re)
    (_, k0, rx0), = [c for c in commands(out) if c[0].split()[0] == command]
    return k0, rx0, quick_stops(out)


# Once seen failing in a busy full suite (no frame after the link returned): the emulator's poll
# loop spun on the socket's pending ENETDOWN at SCHED_FIFO above the bridge, which starved the
# bridge when both were on the pipeline's CPU (docs/ethercat.md, "Findings"); fixed in the emulator.
def test_link_down(bus, tmp_path):
    out, _ = _drill(tmp_path, "--bus-fault", "300:link-down 100")
    k0, _, qs = _stops_after(out, r"backend ethercat fault .*(frames lost in a row|EtherCAT watchdog)", "link-down")
    assert {p for p, *_ in qs} == {1, 2, 3}, qs
    # no frame reaches the world while the link is down; the first ones after it carry the stop
    assert all(k0 <= k <= k0 + 2 for _, k, _, _ in qs), (k0, qs)


@pytest.mark.parametrize("state", ["safeop", "preop"])
def test_slave_leaves_op(bus, tmp_path, state):
    # drive 2 falls back on its own (AL error flag, code 0x001B sync manager watchdog). In SAFE-OP
    # its ESC still takes the outputs: the working counter stays full and only the AL status read
    # in every frame shows it; in PRE-OP the counter is short as well, the AL status names it first
    out, _ = _drill(tmp_path, "--bus-fault", f"300:leave-op 2 {state}")
    name = {"safeop": "SAFE-OP", "preop": "PRE-OP"}[state]
    k0, _, qs = _stops_after(out, rf"backend ethercat fault .*drive2 \(position 2\) left OP: AL state {name} with the "
                                  r"error flag, AL status code 0x001b \(.*watchdog.*\)", "leave-op")
    # drive 2 takes no outputs out of OP (it holds them safe, no torque); the others get the quick
    # stop with the frame after the one that showed the fall-back
    assert {p for p, *_ in qs} == {1, 3}, qs
    assert all(k <= k0 + 1 for _, k, _, _ in qs), (k0, qs)


def test_five_frames_dropped(bus, tmp_path):
    out, _ = _drill(tmp_path, "--bus-fault", "300:drop 5")
    # SOEM's blocking receive makes one lost frame cost 10-12 ms of wall time (docs/ethercat.md,
    # "Findings"), so the master's 10 ms wall watchdog may name it first
    k0, rx0, qs = _stops_after(out, rf"backend ethercat fault .*({MAX_LOST} process-data frames lost in a row|"
                                     r"EtherCAT watchdog)", "drop")
    assert {p for p, *_ in qs} == {1, 2, 3}, qs
    # the stop goes out with the frame after the MAX_LOST-th lost one; the emulator drops 5, so the
    # first it answers (the 6th after the command) carries it
    for _, k, _, rx in qs:
        assert k <= k0 + 1 and rx - rx0 <= 5 + 1, (k0, rx0, qs)


def test_drive_fault(bus, tmp_path):
    out, _ = _drill(tmp_path, "--bus-fault", "300:fault 2")
    k0, _, qs = _stops_after(out, r"backend ethercat fault .*drive2 \(position 2, joint 1\): drive "
                                  r"(fault|fault reaction active)", "fault")
    assert {1, 3} <= {p for p, *_ in qs}, qs
    # the fault shows in the next frame, the quick stop goes out with the one after
    assert all(k <= k0 + 3 for _, k, _, _ in qs), (k0, qs)
    # never reset while the robot was running
    assert "fault reset" not in (Path(out) / "emu.log").read_text().split("world: sample 0")[1]


def test_wrong_identity_refused_at_start(bus, tmp_path):
    out, r = _drill(tmp_path, "--bus-fault", "wrong-identity:2", check=False)
    log = (Path(out) / "bridge.log").read_text()
    assert "position 2 (drive2): expected vendor 0x0000006a product 0x03000600, found vendor 0x0000006a " \
           "product 0x03000601" in log, log[-2000:]
    assert "refusing to start" in log
    emu = (Path(out) / "emu.log").read_text()
    assert "enable operation" not in emu and "world: sample 0" not in emu  # the drives never enabled


def test_imu_counter_stall(bus, tmp_path):
    out, _ = _drill(tmp_path, "--bus-fault", "300:stall")
    k0, _, qs = _stops_after(out, rf"backend ethercat fault .*IMU sample counter unchanged for {STALL_CYCLES} cycles",
                             "stall")
    assert {p for p, *_ in qs} == {1, 2, 3}, qs
    assert all(k <= k0 + STALL_CYCLES + 2 for _, k, _, _ in qs), (k0, qs)


def test_safety_silent(bus, tmp_path):
    out, _ = _drill(tmp_path, "--fault", "kill:safety@0.3")
    # the loop's watchdog stops hard; the quick-stopped drives then latch the backend's FAULT
    s = _fault_end(out, r"backend ethercat fault .*drives quick-stopped \(watchdog: no valid safety command for "
                        r"10 ms .*last answered seq (\d+)")
    last = int(re.search(r"last answered seq (\d+)", bridge_status(s)["detail"]).group(1))
    qs = quick_stops(out)
    assert {p for p, *_ in qs} == {1, 2, 3}, qs
    assert s["run"]["exits"]["safety"] == "killed by SIGKILL"
    # watchdog_ms of sample time after the last answer, the stop in the next frame
    assert all(last < k <= last + WATCHDOG_SAMPLES + 2 for _, k, _, _ in qs), (last, qs)


# --- The board's IMU transport delay over the bus ---------------------------------------------

IMU_DELAY = 3  # [samples] the bench profile's (and the paper's) 3 ms at 1 kHz


def _imu_arrivals(out, delay):
    """(on time, otherwise): IMU messages of seq s published after the joints of s + delay - 1 and
    before those of s + delay (the IMU of a sample goes out before its joints)."""
    from reflex_tools.logread import read_log
    import numpy as np

    log = read_log(str(Path(out) / "run.lcmlog"))
    j = dict(zip(np.asarray(log.joints["seq"]).tolist(), np.asarray(log.joints["mono"]).tolist()))
    good = bad = 0
    for s, m in zip(np.asarray(log.imu["seq"]).tolist(), np.asarray(log.imu["mono"]).tolist()):
        if s + delay in j and s + delay - 1 in j:
            good, bad = (good + 1, bad) if j[s + delay - 1] < m <= j[s + delay] else (good, bad + 1)
    return good, bad


def test_imu_delay_over_the_bus_stamped_as_the_sim(bus, tmp_path):
    # the world's board delivers each IMU sample 3 ms late (sim.imu.delay_ms); the bridge is told
    # the same (hardware imu.delay_ms, as on the bench) and stamps the board's sample of frame k
    # with k - 3, the sample it was measured at, as the sim backend stamps its delayed samples
    sim, ec = tmp_path / "sim", tmp_path / "ethercat"
    run("platform_collision", sim, "--mode", "realtime", "--set", f"sim.imu.delay_ms={IMU_DELAY}")
    run("platform_collision", ec, "--backend", "ethercat", "--set", f"sim.imu.delay_ms={IMU_DELAY}")
    a, b = summary(sim), summary(ec)
    da, db = detection(a), detection(b)
    print("IMU delay 3 ms: sim", da, "ethercat", db)
    cmd = b["run"]["commands"]
    assert f"hardware.imu.delay_ms={IMU_DELAY}" in cmd["bridge"] and "--imu-delay-ms" in cmd["emu"], cmd
    # every IMU message arrives 3 samples after the one it is stamped with, on both backends
    # (a frame lost under load costs one IMU sample, never a wrong stamp)
    for out in (sim, ec):
        good, bad = _imu_arrivals(out, IMU_DELAY)
        assert bad == 0 and good > 1000, (out, good, bad)
    # the same contact, reaction and class; over the bus the detection comes with the first IMU
    # sample of the contact, IMU_DELAY after the onset (the sim's controller, fed the exact state,
    # pushes into the obstacle at once and its torque residual detects 1 ms after the onset,
    # before that IMU sample arrives; docs/hardware.md "What was and was not tested")
    assert da["onset_ms"] == db["onset_ms"], (da, db)
    assert da["trigger_ms"] is not None and db["trigger_ms"] is not None, (da, db)
    assert da["trigger_ms"] <= db["trigger_ms"] <= db["onset_ms"] + IMU_DELAY + 1, (da, db)
    assert da["mode"] == db["mode"] and da["class"] == db["class"], (da, db)
    assert "backend ethercat fault" not in bridge_status(b)["detail"]
    assert quick_stops(ec) == []


# --- The sim's sensor drills through the bus ---------------------------------------------------

def test_imu_burst_drop_over_the_bus(bus, tmp_path):
    # the board gets no sample for 5 ms: its counter holds, the bridge counts exactly those 5 as
    # dropped and goes on (as the sim backend: below the estimator's stale limit, no stop)
    out, _ = _drill(tmp_path, "--fault", "drop:imu@0.3:5")
    s = summary(out)
    st = bridge_status(s)
    assert "fault" not in st["detail"], st
    assert st["counters"]["imu_dropped"] == 5, st["counters"]
    assert quick_stops(out) == []


def test_imu_stall_over_the_bus(bus, tmp_path):
    # a 50 ms burst: the board's counter stands still; the backend names it after
    # imu.counter_stall_cycles (10) and quick-stops the drives (the sim backend's run stops on the
    # estimator's 20 ms stale limit: here the bus's own check comes first)
    out, _ = _drill(tmp_path, "--fault", "drop:imu@0.3:50")
    _fault_end(out, rf"backend ethercat fault .*IMU sample counter unchanged for {STALL_CYCLES} cycles")
    qs = quick_stops(out)
    assert {p for p, *_ in qs} == {1, 2, 3}, qs
    assert all(300 < k <= 300 + STALL_CYCLES + 2 for _, k, _, _ in qs), qs


def test_nan_encoder_over_the_bus_is_a_sensor_fault(bus, tmp_path):
    # the world's NaN encoder (sim.faults.nan_encoders_s) reaches the master as a position glitch
    # of half a motor turn (an integer cannot be NaN); the backend names it, publishes the sample
    # as NaN (never as a pose) and quick-stops: a stop, no contact, no RETRACT (as on the sim)
    out, _ = _drill(tmp_path, "--fault", "nan:encoders@0.3")
    s = _fault_end(out, r"backend ethercat fault .*drive1 \(position 1\): position step of -?[0-9.]+ rad in one "
                        r"cycle, .*implausible encoder value")
    qs = quick_stops(out)
    assert {p for p, *_ in qs} == {1, 2, 3}, qs
    assert all(300 <= k <= 302 for _, k, _, _ in qs), qs
    assert s["isolation"]["predicted"] is None, s["isolation"]
    from reflex_tools.logread import read_log

    log = read_log(str(out / "run.lcmlog"))
    assert not log.contacts, log.contacts[:2]
    assert not any(int(m) in (2, 3) for m in log.safety["mode"]), "a RETRACT / RELEASE was commanded"


def test_nan_imu_over_the_bus(bus, tmp_path):
    # a NaN on the board goes out as a float NaN: the estimator rejects and counts it, as on the sim
    out, _ = _drill(tmp_path, "--fault", "nan:imu@0.3")
    s = summary(out)
    assert s["log"]["status"]["estimator"]["counters"].get("nonfinite_rejected", 0) >= 1
    assert "fault" not in bridge_status(s)["detail"]
