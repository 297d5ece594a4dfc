"""Real-time placement of the pipeline (tools/reflex_tools/rtprio.py): priorities rise along the
flow, the bridge on top, and the four services share one CPU; without a priority nothing is
wrapped."""
from __future__ import annotations

import os
import shutil

import pytest

from reflex_tools import rtprio
from reflex_tools.launch import ProcSpec


def specs():
    return [ProcSpec(n, f"/bin/{n}", ["--x"]) for n in ("safety", "detector", "estimator", "bridge")] + \
           [ProcSpec("logger", "/bin/lcm-logger", [])]


@pytest.mark.skipif(not shutil.which("chrt") or not shutil.which("taskset"), reason="util-linux missing")
def test_ladder_and_pinning():
    s = specs()
    rtprio.apply(s, 20, cpu=1)
    by = {p.name: p for p in s}
    prio = {}
    for n in rtprio.PIPELINE:
        p = by[n]
        assert os.path.basename(p.command) == "taskset"
        assert p.args[:2] == ["-c", "1"]
        assert os.path.basename(p.args[2]) == "chrt" and p.args[3] == "-f"
        assert p.args[5:] == [f"/bin/{n}", "--x"]
        prio[n] = int(p.args[4])
    # estimator < detector < safety along the flow; the bridge (the driver) above them all
    assert [prio[n] for n in ("estimator", "detector", "safety", "bridge")] == [20, 21, 22, 23]
    assert by["logger"].command == "/bin/lcm-logger"                 # not part of the pipeline
    rtprio.apply(s, 20, cpu=1)                                       # idempotent
    assert os.path.basename(by["bridge"].command) == "taskset" and by["bridge"].args[2:4] != ["-c", "1"]


def test_no_priority_changes_nothing():
    s = specs()
    rtprio.apply(s, None, cpu=1)
    assert all(p.command == f"/bin/{p.name}" or p.name == "logger" for p in s)


def test_pipeline_cpu_env(monkeypatch):
    allowed = sorted(os.sched_getaffinity(0))
    monkeypatch.setenv("REFLEX_PIPELINE_CPU", "off")
    assert rtprio.pipeline_cpu() is None
    monkeypatch.setenv("REFLEX_PIPELINE_CPU", str(allowed[0]))
    assert rtprio.pipeline_cpu() == allowed[0]
    monkeypatch.setenv("REFLEX_PIPELINE_CPU", "x7")
    with pytest.raises(SystemExit, match="REFLEX_PIPELINE_CPU='x7'"):
        rtprio.pipeline_cpu()
    monkeypatch.delenv("REFLEX_PIPELINE_CPU")
    assert rtprio.pipeline_cpu() == (allowed[-1] if len(allowed) >= 2 else None)


def test_idle_polling_holds_and_releases(tmp_path, monkeypatch):
    """The PM QoS request is written as a 32-bit 0 and the file is closed on exit (the kernel then
    drops the request); off by REFLEX_IDLE_POLL=0 or when not enabled; a note where unavailable."""
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    with rtprio.IdlePolling(True, device=str(dev)) as ip:
        assert ip.active
        assert dev.read_bytes() == b"\x00\x00\x00\x00"
    assert not ip.active
    monkeypatch.setenv("REFLEX_IDLE_POLL", "0")
    with rtprio.IdlePolling(True, device=str(dev)) as ip:
        assert not ip.active
    monkeypatch.delenv("REFLEX_IDLE_POLL")
    with rtprio.IdlePolling(False, device=str(dev)) as ip:
        assert not ip.active
    import io
    msg = io.StringIO()
    with rtprio.IdlePolling(True, out=msg, device=str(tmp_path / "missing" / "dev")) as ip:
        assert not ip.active
    assert "idle polling not available" in msg.getvalue()
