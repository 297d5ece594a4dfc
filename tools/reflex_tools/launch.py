"""Per-process launcher: each service is its own process, started in order, ready when its first
status message arrives, output prefixed with its name. SIGINT/SIGTERM stops everything (SIGINT,
then SIGKILL after a timeout); a child that dies ends the launch with exit status != 0 naming it.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .auth import EphemeralKeys
from .netns import in_netns
from .paths import CH_STATUS, REPO, bin_dir, ensure_types, lcm_tool
from .term import use_color

COLORS = ["36", "33", "35", "32", "34", "31", "96", "93"]


@dataclass
class ProcSpec:
    name: str
    command: str
    args: list = field(default_factory=list)
    env: dict = field(default_factory=dict)
    ready: str = "status"        # "status" (first status_t of `service`), "none", "delay:S"
    service: str = ""            # status_t.service name; default = name
    ends_run: bool = False       # exit 0 of this process ends the launch normally (the bridge in a scenario)
    quiet: bool = False          # do not echo output (still kept in the per-process log file)
    # real-time placement (rtprio.apply): SCHED_FIFO priority and CPU, set in the child before it
    # runs the command, so `command` + `args` stay the service's own argv (what a replay restarts)
    rt_priority: int | None = None
    cpu: int | None = None

    def __post_init__(self):
        self.service = self.service or self.name


class LaunchError(RuntimeError):
    pass


def placement_fn(priority: int | None, cpu: int | None):
    """The child-side set-up of a real-time placement (None when there is none): the CPU first,
    then SCHED_FIFO at `priority`, both inherited by whatever the command execs. Only plain
    system calls run between fork and exec. Permission was checked before (rtprio): a refusal
    here leaves the process at normal scheduling rather than failing the start."""
    if priority is None and cpu is None:
        return None

    def setup():
        try:
            if cpu is not None:
                os.sched_setaffinity(0, {cpu})
            if priority is not None:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError:
            pass
    return setup


def _expand(s: str, extra: dict) -> str:
    env = {"REFLEX_BIN": str(bin_dir()), "REPO": str(REPO), **os.environ, **extra}
    return re.sub(r"\$\{(\w+)\}", lambda m: env.get(m.group(1), m.group(0)), str(s))


def load_launch(path: str | Path, extra_vars: dict | None = None) -> tuple[list[ProcSpec], dict]:
    """Reads config/launch/*.yaml: {lcm_url?, ready_timeout_s?, stop_timeout_s?, processes: [...]}."""
    path = Path(path)
    try:
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
    except yaml.YAMLError as e:
        raise LaunchError(f"{path}: not valid YAML: {e}") from e
    allowed = {"lcm_url", "ready_timeout_s", "stop_timeout_s", "processes", "description"}
    unknown = set(doc) - allowed
    if unknown:
        raise LaunchError(f"{path}: unknown key(s) {sorted(unknown)}; expected {sorted(allowed)}")
    if not isinstance(doc.get("processes"), list) or not doc["processes"]:
        raise LaunchError(f"{path}: key 'processes': expected a non-empty list")
    extra = dict(extra_vars or {})
    specs = []
    pk = {"name", "command", "args", "env", "ready", "service", "ends_run", "quiet"}
    for i, p in enumerate(doc["processes"]):
        bad = set(p) - pk
        if bad:
            raise LaunchError(f"{path}: processes[{i}]: unknown key(s) {sorted(bad)}; expected {sorted(pk)}")
        if "name" not in p or "command" not in p:
            raise LaunchError(f"{path}: processes[{i}]: 'name' and 'command' are required")
        specs.append(ProcSpec(
            name=str(p["name"]), command=_expand(p["command"], extra),
            args=[_expand(a, extra) for a in p.get("args", [])],
            env={k: _expand(v, extra) for k, v in (p.get("env") or {}).items()},
            ready=str(p.get("ready", "status")), service=str(p.get("service", p["name"])),
            ends_run=bool(p.get("ends_run", False)), quiet=bool(p.get("quiet", False))))
    opts = {k: doc[k] for k in ("lcm_url", "ready_timeout_s", "stop_timeout_s") if k in doc}
    return specs, opts


class StatusWatch:
    """Subscribes to REFLEX_STATUS and remembers the services seen (ready detection) and their
    latest state. Runs its own handle thread."""

    def __init__(self, url: str | None):
        import lcm

        self.t = ensure_types()
        self.lc = lcm.LCM(url) if url else lcm.LCM()
        self.seen: dict[str, object] = {}
        self.cond = threading.Condition()
        self._stop = False
        self.lc.subscribe(CH_STATUS, self._on)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _on(self, ch, data):
        try:
            m = self.t.status_t.decode(data)
        except Exception:
            return
        with self.cond:
            self.seen[m.service] = m
            self.cond.notify_all()

    def _run(self):
        while not self._stop:
            try:
                self.lc.handle_timeout(100)
            except Exception:
                time.sleep(0.01)

    def wait(self, service: str, timeout: float, alive=lambda: True) -> bool:
        end = time.monotonic() + timeout
        with self.cond:
            while service not in self.seen:
                left = end - time.monotonic()
                if left <= 0 or not alive():
                    return service in self.seen
                self.cond.wait(min(left, 0.05))
        return True

    def close(self):
        self._stop = True
        self.thread.join(timeout=1)


class Launcher:
    def __init__(self, specs: list[ProcSpec], lcm_url: str | None = None, ready_timeout_s: float = 15.0,
                 stop_timeout_s: float = 3.0, log_dir: str | Path | None = None, out=None,
                 prefix_color: bool | None = None, keys_path: str | Path | None = None,
                 on_start=None):
        self.specs = specs
        # on_start(spec, popen): called as soon as each process has started, before it is waited
        # for (a scenario's fault plan and timers start with the bridge, drills attach to a child)
        self.on_start = on_start
        # The services authenticate every message (docs/security.md): a deployment key file
        # (--keys / $REFLEX_KEYS), or, for a simulated run in its own namespace, ephemeral keys
        # that live as long as the launch.
        self._ephemeral = None
        self.keys_path = str(keys_path or os.environ.get("REFLEX_KEYS") or "") or None
        if self.keys_path is None and in_netns():
            self._ephemeral = EphemeralKeys()
            self.keys_path = str(self._ephemeral.path)
        self.lcm_url = lcm_url
        self.ready_timeout_s = float(ready_timeout_s)
        self.stop_timeout_s = float(stop_timeout_s)
        self.log_dir = Path(log_dir) if log_dir else None
        self.out = out or sys.stdout
        self.color = use_color(self.out) if prefix_color is None else prefix_color
        self.procs: dict[str, subprocess.Popen] = {}
        self.started_at: dict[str, float] = {}
        self.ready_at: dict[str, float] = {}
        self.threads = []
        self.lock = threading.Lock()
        self.stopping = False
        self.linger_s = 0.3
        self.end_time = None
        self.failed: str | None = None   # name + reason of the first unexpected death
        self.watch: StatusWatch | None = None
        self._sig_received = None
        self.width = max([len(s.name) for s in specs] + [6])

    # output ---------------------------------------------------------------------------------
    def say(self, name: str, line: str, i: int = 0):
        tag = f"[{name:<{self.width}}]"
        if self.color:
            tag = f"\033[{COLORS[i % len(COLORS)]}m{tag}\033[0m"
        with self.lock:
            self.out.write(f"{tag} {line}\n")
            self.out.flush()

    def _pump(self, spec: ProcSpec, i: int, stream):
        f = open(self.log_dir / f"{spec.name}.log", "w") if self.log_dir else None
        for raw in iter(stream.readline, b""):
            line = raw.decode(errors="replace").rstrip("\n")
            if f:
                f.write(line + "\n")
                f.flush()
            if not spec.quiet:
                self.say(spec.name, line, i)
        if f:
            f.close()

    # lifecycle ------------------------------------------------------------------------------
    def env_for(self, spec: ProcSpec) -> dict:
        env = dict(os.environ)
        if self.lcm_url:
            env["LCM_DEFAULT_URL"] = self.lcm_url
        if self.keys_path:
            env["REFLEX_KEYS"] = self.keys_path
        env.update(spec.env)
        env.setdefault("PYTHONUNBUFFERED", "1")
        return env

    def start_one(self, spec: ProcSpec, i: int):
        cmd = [spec.command] + list(spec.args)
        if spec.command in ("lcm-logger", "lcm-logplayer", "lcm-spy"):
            cmd[0] = lcm_tool(spec.command)
        try:
            p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                 env=self.env_for(spec), start_new_session=True,
                                 preexec_fn=placement_fn(spec.rt_priority, spec.cpu))
        except OSError as e:
            raise LaunchError(f"{spec.name}: cannot start {cmd[0]}: {e}") from e
        self.procs[spec.name] = p
        self.started_at[spec.name] = time.monotonic()
        th = threading.Thread(target=self._pump, args=(spec, i, p.stdout), daemon=True)
        th.start()
        self.threads.append(th)
        if self.on_start is not None:
            self.on_start(spec, p)
        return p

    def wait_ready(self, spec: ProcSpec):
        p = self.procs[spec.name]
        if spec.ready == "none":
            return
        if spec.ready.startswith("delay:"):
            end = time.monotonic() + float(spec.ready.split(":", 1)[1])
            while time.monotonic() < end:
                if p.poll() is not None:
                    break
                time.sleep(0.01)
        elif spec.ready == "status":
            ok = self.watch.wait(spec.service, self.ready_timeout_s, alive=lambda: p.poll() is None)
            if not ok:
                if p.poll() is None:
                    raise LaunchError(f"{spec.name}: not ready: no status message from service "
                                      f"'{spec.service}' within {self.ready_timeout_s:.0f} s")
        else:
            raise LaunchError(f"{spec.name}: ready: expected status|none|delay:S, got {spec.ready!r}")
        if p.poll() is not None:
            raise LaunchError(f"{spec.name} died during start-up ({self.describe_exit(p.returncode)})")
        self.ready_at[spec.name] = time.monotonic()
        self.say(spec.name, f"ready after {1e3 * (self.ready_at[spec.name] - self.started_at[spec.name]):.0f} ms")

    @staticmethod
    def describe_exit(rc):
        if rc is None:
            return "running"
        if rc < 0:
            try:
                return f"killed by {signal.Signals(-rc).name}"
            except ValueError:
                return f"killed by signal {-rc}"
        return f"exit status {rc}"

    def start(self):
        if any(s.ready == "status" for s in self.specs):
            self.watch = StatusWatch(self.lcm_url)
        for i, spec in enumerate(self.specs):
            self.start_one(spec, i)
            self.wait_ready(spec)

    def stop(self, names=None):
        """SIGINT to every running child (reverse start order), SIGKILL after stop_timeout_s."""
        self.stopping = True
        order = [s.name for s in reversed(self.specs) if (names is None or s.name in names)]
        for n in order:
            p = self.procs.get(n)
            if p and p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        end = time.monotonic() + self.stop_timeout_s
        for n in order:
            p = self.procs.get(n)
            if not p:
                continue
            try:
                p.wait(timeout=max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.say(n, f"did not stop within {self.stop_timeout_s:.1f} s after SIGINT: SIGKILL")
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
        for th in self.threads:
            th.join(timeout=1)
        if self.watch:
            self.watch.close()
            self.watch = None
        if self._ephemeral and names is None:
            self._ephemeral.close()
            self._ephemeral = None

    def kill(self, name: str, sig=signal.SIGKILL):
        """Fault drill: kill one child on purpose (not counted as a failure)."""
        p = self.procs[name]
        self.expected_dead = getattr(self, "expected_dead", set()) | {name}
        os.killpg(p.pid, sig)

    def poll_dead(self):
        """(name, returncode) of the first child that ended, or None."""
        for s in self.specs:
            p = self.procs.get(s.name)
            if p is not None and p.poll() is not None and s.name not in getattr(self, "expected_dead", set()):
                return s, p.returncode
        return None

    def _on_signal(self, signum, frame):
        self._sig_received = signum

    def run(self, until=None, on_tick=None, tick_s: float = 0.05) -> int:
        """Starts everything and supervises until a signal, an `ends_run` child exiting 0, or a death.
        Returns the exit status: 0 normal, 1 a child died (named on the output), 130/143 signals."""
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        rc = 0
        try:
            try:
                self.start()
            except LaunchError as e:
                self.failed = str(e)
                self.say("reflex", f"error: {e}")
                return 1
            while True:
                if self._sig_received:
                    self.say("reflex", f"{signal.Signals(self._sig_received).name}: stopping all services")
                    rc = 128 + self._sig_received
                    break
                d = self.poll_dead()
                if d:
                    spec, code = d
                    if spec.ends_run and code == 0:
                        self.end_time = time.monotonic()
                        self.say("reflex", f"{spec.name} finished")
                        time.sleep(self.linger_s)   # let the logger record the last answers
                        rc = 0
                    else:
                        self.failed = f"{spec.name} died ({self.describe_exit(code)})"
                        self.say("reflex", f"error: service {self.failed}; stopping the others")
                        rc = 1
                    break
                if until is not None and until():
                    break
                if on_tick:
                    on_tick()
                time.sleep(tick_s)
        finally:
            if self._sig_received is None:
                # a Ctrl-C while stopping must not leave children behind: stop() finishes with SIGKILL
                pass
            self.stop()
            for s, h in old.items():
                signal.signal(s, h)
        return rc
