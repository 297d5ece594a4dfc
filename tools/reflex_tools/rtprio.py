"""Real-time (SCHED_FIFO) priority for the pipeline's processes in realtime runs.

A realtime run on a busy machine lets the scheduler delay a service by tens of ms: LCM queues
overflow and the 5 ms staleness checks trip although nothing is wrong. On a robot PC the pipeline
runs at real-time priority, so realtime launches (`reflex scenario run --mode realtime`, `reflex up`
with MODE realtime) do so by default where permitted (root, CAP_SYS_NICE or an rtprio limit), and
otherwise go on at normal priority with a printed note.

REFLEX_RT_PRIORITY=N overrides the priority (any mode, also lockstep); N=0 turns it off.

The pipeline is strictly sequential per sample (bridge -> estimator -> detector -> safety ->
bridge), so with real-time priority it runs best on one CPU with the priorities rising along the
flow (estimator P, detector P+1, safety P+2): each publish then hands the CPU to the next process
at once, a same-CPU switch instead of a cross-CPU wake-up (measured on the 2-core VM, 15 s
realtime: p50 370 -> 272 us, p99 855 -> 721 us publish-to-answer). The bridge (the robot's
driver) is on top, P+3: it publishes a sample and blocks until the answer, so it never delays a
stage, and the answer reaches it at once instead of after whatever the stages do once they have
published (status, the estimator's observability test). Measured, 3 alternating pairs of 20 s
runs: bridge's round trip p99 355 / 345 / 460 us on top against 390 / 500 / 390 us at the bottom
(p50 alike, 205-265 us); the host's noise is of the same size. The safety stays above the
estimator and the detector, so its own deadline stops a stalled stage. The logger and
everything else stay unpinned. Putting them on the pipeline's CPU too measured faster still (no
inter-processor wake-ups: p50 175-210 / p99 330-490 us over 4 x 10 s) but lost log messages:
lcm-logger's receive and handler threads then cannot run side by side, and after any stall of
more than 5 ms (30 messages, LCM's default subscription queue) its receive thread queues past
the limit before the handler runs (35 of 60 500 joint samples missing in 60 s). (The recorder is
now reflex-record: one thread reading the socket on its own 5 ms timer, so the pipeline's
datagrams wake no recorder thread at all; docs/design.md, "Recording".)
REFLEX_PIPELINE_CPU=N picks the CPU (default: the last one this process may use, when it may use
at least two), `off` leaves placement to the kernel.

Idle polling (IdlePolling): while a realtime pipeline runs, /dev/cpu_dma_latency is held at 0 us
(the kernel's PM QoS request, as real-time set-ups and cyclictest do), so an idle CPU polls instead
of halting. A wake-up of a process on an idle CPU (the logger, LCM's receive threads) then needs
no inter-processor interrupt and no return from a halted virtual CPU (measured on the 2-core VM,
12 s realtime runs: p99 405-415 -> 250-275 us, overruns 40 -> 13). The kernel drops the request
when the file is closed, also when the launcher dies. REFLEX_IDLE_POLL=0 turns it off.
"""
from __future__ import annotations

import os
import struct
import subprocess
import sys

DEFAULT_PRIORITY = 20        # above the recorder's 10 (it must not starve the pipeline)
# The pipeline's processes in the order of the flow.
PIPELINE = ("bridge", "estimator", "detector", "safety")
# Priority order (lowest first): rising along the flow, the bridge on top (see the module text).
PRIORITY_LADDER = ("estimator", "detector", "safety", "bridge")
_allowed_cache: dict = {}


def sched_fifo_allowed(prio: int) -> tuple[bool, str]:
    """Whether a process started from here may run at SCHED_FIFO `prio` (root, CAP_SYS_NICE in the
    initial user namespace, or an rtprio limit), tried in a short-lived child with the standard
    library, and the reason when not."""
    if prio not in _allowed_cache:
        code = ("import os, sys\n"
                "try:\n"
                f"    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({int(prio)}))\n"
                "except OSError as e:\n"
                "    sys.exit(e.strerror or str(e))\n")
        try:
            r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=10)
            lines = r.stderr.strip().splitlines()
            _allowed_cache[prio] = (r.returncode == 0, lines[-1] if lines else f"exit {r.returncode}")
        except Exception as e:  # noqa: BLE001 - any failure means: not permitted here
            _allowed_cache[prio] = (False, str(e))
    return _allowed_cache[prio]


def pipeline_priority(realtime: bool, who: str = "reflex", out=sys.stderr) -> int | None:
    """The SCHED_FIFO priority to run the pipeline with, or None (normal scheduling)."""
    env = os.environ.get("REFLEX_RT_PRIORITY")
    if env is not None and env.strip() != "":
        try:
            prio = int(env)
        except ValueError:
            raise SystemExit(f"{who}: REFLEX_RT_PRIORITY={env!r}: expected an integer 0..99 (0: off)")
        if not 0 <= prio <= 99:
            raise SystemExit(f"{who}: REFLEX_RT_PRIORITY={env!r}: expected an integer 0..99 (0: off)")
    else:
        prio = DEFAULT_PRIORITY if realtime else 0
    if prio == 0:
        return None
    ok, why = sched_fifo_allowed(prio)
    if not ok:
        print(f"{who}: note: real-time priority {prio} not permitted here ({why}); running the pipeline at "
              "normal priority (realtime timing may suffer on a busy machine; REFLEX_RT_PRIORITY=0 "
              "silences this)", file=out, flush=True)
        return None
    return prio


def pipeline_cpu(who: str = "reflex") -> int | None:
    """The CPU to pin the real-time pipeline to, or None (REFLEX_PIPELINE_CPU, see above)."""
    env = os.environ.get("REFLEX_PIPELINE_CPU", "").strip()
    allowed = sorted(os.sched_getaffinity(0))
    if env.lower() == "off":
        return None
    if env:
        try:
            cpu = int(env)
        except ValueError:
            cpu = -1
        if cpu not in allowed:
            raise SystemExit(f"{who}: REFLEX_PIPELINE_CPU={env!r}: expected one of the CPUs this "
                             f"process may use {allowed} or 'off'")
        return cpu
    return allowed[-1] if len(allowed) >= 2 else None


def apply(specs, prio: int | None, names=PRIORITY_LADDER, cpu: int | None = None) -> None:
    """Gives the named ProcSpecs SCHED_FIFO PRIO+i (i: position along the flow in `names`) and,
    with `cpu`, that CPU; the launcher sets both in the child (launch.placement_fn), so the
    commands stay the services' own. Without a priority nothing changes (no pinning either: at
    normal priority a pinned pipeline would queue behind whatever else runs on that CPU)."""
    if not prio:
        return
    for sp in specs:
        if sp.name in names:
            sp.rt_priority = min(99, prio + names.index(sp.name))
            sp.cpu = cpu


def placement(specs) -> dict:
    """{process: {"priority": P or None, "cpu": C or None}} of the specs placed by apply (recorded
    beside the commands in summary.json, run.placement)."""
    return {sp.name: {"priority": sp.rt_priority, "cpu": sp.cpu} for sp in specs
            if getattr(sp, "rt_priority", None) is not None or getattr(sp, "cpu", None) is not None}


WRAPPERS = {"taskset": 2, "chrt": 2}   # wrapper -> its arguments before the command (-c CPU, -f PRIO)


def own_argv(argv: list) -> tuple[list, dict]:
    """A recorded command without the real-time wrappers runs recorded before the placement was
    kept apart (`taskset -c C chrt -f P CMD ARGS`): (CMD ARGS, {"priority", "cpu"} they set)."""
    argv = list(argv)
    place = {"priority": None, "cpu": None}
    while argv and os.path.basename(argv[0]) in WRAPPERS and len(argv) > WRAPPERS[os.path.basename(argv[0])] + 1:
        w, opt, val = os.path.basename(argv[0]), argv[1], argv[2]
        try:
            if w == "taskset" and opt == "-c":
                place["cpu"] = int(val)
            elif w == "chrt" and opt == "-f":
                place["priority"] = int(val)
            else:
                break
        except ValueError:
            break
        argv = argv[3:]
    return argv, place


PM_QOS_DEVICE = "/dev/cpu_dma_latency"


class IdlePolling:
    """Context manager: holds the CPU wake-up latency request at 0 us while the block runs (see
    the module text). Where the device cannot be opened (not root) it prints a note and goes on."""

    def __init__(self, enabled: bool, who: str = "reflex", out=sys.stderr, device: str = PM_QOS_DEVICE):
        env = os.environ.get("REFLEX_IDLE_POLL", "").strip()
        self.enabled = enabled and env != "0"
        self.who, self.out, self.device = who, out, device
        self.fd = None

    def __enter__(self):
        if self.enabled:
            try:
                fd = os.open(self.device, os.O_WRONLY)
                try:
                    os.write(fd, struct.pack("i", 0))
                except OSError:
                    os.close(fd)
                    raise
                self.fd = fd
            except OSError as e:
                print(f"{self.who}: note: idle polling not available ({self.device}: {e.strerror}); "
                      "wake-ups on idle CPUs then cost more (REFLEX_IDLE_POLL=0 silences this)",
                      file=self.out, flush=True)
        return self

    @property
    def active(self) -> bool:
        return self.fd is not None

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        return False
