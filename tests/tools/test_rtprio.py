"""Real-time placement of the pipeline (tools/reflex_tools/rtprio.py): priorities rise along the
flow, the bridge on top, and the four services share one CPU; without a priority nothing is
wrapped."""
from __future__ import annotations

import os

import pytest

from reflex_tools import rtprio
from reflex_tools.launch import ProcSpec


def specs():
    return [ProcSpec(n, f"/bin/{n}", ["--x"]) for n in ("safety", "detector", "estimator", "bridge")] + \
           [ProcSpec("logger", "/bin/lcm-logger", [])]


def test_ladder_and_pinning():
    """The placement is kept beside the command (set in the child by the launcher), so the
    recorded command stays the service's own argv."""
    s = specs()
    rtprio.apply(s, 20, cpu=1)
    by = {p.name: p for p in s}
    for n in rtprio.PIPELINE:
        assert by[n].command == f"/bin/{n}" and by[n].args == ["--x"]
        assert by[n].cpu == 1
    # estimator < detector < safety along the flow; the bridge (the driver) above them all
    assert [by[n].rt_priority for n in ("estimator", "detector", "safety", "bridge")] == [20, 21, 22, 23]
    assert by["logger"].rt_priority is None and by["logger"].cpu is None   # not part of the pipeline
    rtprio.apply(s, 20, cpu=1)                                       # idempotent
    assert by["bridge"].rt_priority == 23 and by["bridge"].command == "/bin/bridge"
    assert rtprio.placement(s) == {n: {"priority": by[n].rt_priority, "cpu": 1} for n in rtprio.PIPELINE}


def test_own_argv_strips_legacy_wrappers():
    """Runs recorded before the placement was kept apart: taskset/chrt in front of the command."""
    argv = ["/usr/bin/taskset", "-c", "1", "/usr/bin/chrt", "-f", "21", "/b/reflex-detector", "--config", "d.yaml"]
    assert rtprio.own_argv(argv) == (["/b/reflex-detector", "--config", "d.yaml"], {"priority": 21, "cpu": 1})
    assert rtprio.own_argv(["/usr/bin/chrt", "-f", "10", "/b/reflex-record", "--out", "x"]) == \
        (["/b/reflex-record", "--out", "x"], {"priority": 10, "cpu": None})
    assert rtprio.own_argv(["/b/reflex-safety", "--mode", "realtime"]) == \
        (["/b/reflex-safety", "--mode", "realtime"], {"priority": None, "cpu": None})


def test_placement_is_set_in_the_child():
    """The launcher's child-side set-up (launch.placement_fn) with the standard library: the CPU
    always, SCHED_FIFO where permitted (else the child runs at normal priority, no failure)."""
    import subprocess
    import sys

    from reflex_tools.launch import placement_fn

    cpu = sorted(os.sched_getaffinity(0))[0]
    ok, _ = rtprio.sched_fifo_allowed(5)
    code = "import os; print(os.sched_getscheduler(0) == os.SCHED_FIFO, os.sched_getparam(0).sched_priority, " \
           "sorted(os.sched_getaffinity(0)))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30,
                       preexec_fn=placement_fn(5, cpu))
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ([str(ok), "5" if ok else "0", f"[{cpu}]"])
    assert placement_fn(None, None) is None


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
