"""A realtime scenario run's recording is complete (issue 19, item 6): the real services at 1 kHz
over udpm in a private namespace, the recorder stalled three times for 150 ms (as a host pause or a
slow disk would stall it; less where its receive buffer is smaller, see stall_ms), and every
message of every publisher is in the log, as summary.json's "record" states. (lcm-logger loses about 500 messages per such stall: REFLEX_RECORDER=lcm-logger
makes this test fail.)"""
import json
import subprocess
import sys

from reflex_tools import scenario

SECONDS = 10
BYTES_PER_MS = 6.2 * 1300   # the pipeline's datagrams per ms x kernel memory charged per datagram


def stall_ms(tmp_path, repo) -> float:
    """150 ms, or less where the recorder gets a smaller receive buffer than it asks for (no
    CAP_NET_ADMIN and a small net.core.rmem_max): half of what the buffer holds, still far above
    the ~5 ms lcm-logger survives."""
    stats = tmp_path / "probe.json"
    subprocess.run([str(repo / "tools" / "netns-run"), str(scenario.recorder_exe()), "--out",
                    str(tmp_path / "probe.lcmlog"), "--duration", "0.05", "--rcvbuf",
                    str(scenario.RECORDER_RCVBUF), "--stats", str(stats)], check=True, capture_output=True)
    held_ms = json.loads(stats.read_text())["rcvbuf_bytes"] / BYTES_PER_MS
    return min(150.0, held_ms / 2)


def test_realtime_run_records_every_message_through_recorder_stalls(need_services, tmp_path, repo):
    out = tmp_path / "rec"
    ms = stall_ms(tmp_path, repo)
    assert ms >= 20, f"the recorder's receive buffer holds only {2 * ms:.0f} ms of the pipeline"
    r = subprocess.run([sys.executable, "-m", "reflex_tools.bench_record", "--seconds", str(SECONDS),
                        "--runs", "1", "--stall-ms", f"{ms:g}", "--stall-every", "3", "--json", "--out",
                        str(out)], capture_output=True, text=True, timeout=240)
    res = json.loads(r.stdout.strip().splitlines()[-1])
    run = res["runs"][0]
    assert run["exit_status"] == 0, r.stderr[-3000:]
    assert run["stalls"]["count"] >= 3
    n = SECONDS * 1000
    for ch in ("REFLEX_JOINTS", "REFLEX_TRUTH", "REFLEX_STATE", "REFLEX_WRENCH", "REFLEX_SAFETY"):
        e = run["channels"][ch]
        assert e["expected"] >= n and e["recorded"] == e["expected"] and e["missing"] == 0, (ch, e)
    assert run["channels"]["REFLEX_IMU"]["missing"] == 0
    assert set(run["status"]) == {"bridge", "estimator", "detector", "safety"}
    assert all(e["missing"] == 0 and e["expected"] >= SECONDS * 9 for e in run["status"].values())
    assert run["complete"] and run["missing"] == 0 and r.returncode == 0
    assert run["recorder"]["name"] == "reflex-record" and run["recorder"]["kernel_drops"] == 0
    # every scenario run states it in its summary
    s = json.loads((out / "run0" / "summary.json").read_text())
    assert s["record"]["complete"] and s["record"]["expected"] == run["expected"]
