"""`reflex scenario run` and `reflex scenario suite`: the whole pipeline as separate processes over
LCM udpm (inside a private network namespace), every channel recorded by reflex-record, then the
analysis of the recorded log (analysis.py) into summary.json. transport="inproc" runs the same node
classes in one process on memq:// instead (reflex-inproc: lockstep, no network, no namespace; the
same messages apart from wall-clock stamps, docs/design.md "Transport inproc")."""
from __future__ import annotations

import json
import math
import os
import shutil
import sys
import threading
import time
from pathlib import Path

import yaml

from . import analysis, atomic
from . import rtprio
from .faults import FaultPlan, bridge_sets, parse_faults
from .launch import Launcher, ProcSpec
from .logread import read_log
from .netns import in_netns, isolated_url, write_pidfile
from . import recordcheck
from .paths import REPO, bin_dir, have_services, lcm_tool, service_exe

TRANSPORTS = ("udpm", "inproc")   # udpm: the four processes (the reference); inproc: reflex-inproc
CONTACT_SCENARIOS = ["platform_collision", "link1_collision", "link2_collision", "chain_clamping"]
CONTACT_FREE = "contact_free_rectangle"
# recv_buf_size: for lcm-logger (REFLEX_RECORDER=lcm-logger), whose kernel buffer it sets; reflex-record
# takes RECORDER_RCVBUF (it accepts the option too)
LOGGER_URL_OPTS = "recv_buf_size=16777216"
RECORDER_RCVBUF = 64 << 20   # [bytes] about 17 s of the 1 kHz pipeline's datagrams (the kernel's limit is
#                              twice this; it charges 0.8-1.3 KB per datagram)
RECORDER_DRAIN_MS = 5        # [ms] reflex-record --drain-ms (REFLEX_RECORD_DRAIN_MS overrides)


def scenario_path(name: str) -> Path:
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    sdir = Path(os.environ.get("REFLEX_SCENARIO_DIR", REPO / "config" / "scenarios"))
    cand = sdir / f"{name}.yaml"
    if not cand.exists():
        have = sorted(x.stem for x in sdir.glob("*.yaml"))
        raise SystemExit(f"reflex: unknown scenario '{name}' (no {cand}); have: {', '.join(have) or 'none'}")
    return cand


def scenario_duration(path: Path, sets=()) -> float | None:
    """The scenario's duration [s] if the file (or a --set) says it (for the progress bar)."""
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except Exception:
        return None
    for s in sets:
        k, _, v = s.partition("=")
        if k in ("duration_s", "trajectory.duration_s"):
            try:
                return float(v)
            except ValueError:
                pass
    for key in ("duration_s",):
        if isinstance(doc.get(key), (int, float)):
            return float(doc[key])
    traj = doc.get("trajectory") or {}
    if isinstance(traj, dict) and isinstance(traj.get("duration_s"), (int, float)):
        return float(traj["duration_s"])
    return None


CONTACT_CLASSES = ("collision", "clamping")   # contact_class of a scenario that stages a contact


def contact_duration_sets(scen: Path, sets) -> tuple[list[str], dict | None]:
    """A contact scenario's duration from its path (issue 20): (the --set to add, what it was
    derived from). The time of first touch is predicted from the geometry (campaign_geometry:
    the true robot's IK along the p2p move at the approach speed, with the run's --set overrides).
    - an explicit --set duration_s shorter than first touch + MIN_TAIL_S is refused (SystemExit
      naming the scenario file, the key, the needed and the given value); a long enough one is kept;
    - otherwise the file's duration_s when it leaves MIN_TAIL_S after the first touch (its own
      runs stay as they were), else first touch + TAIL_S: a slower approach or another obstacle
      (`--set approach_speed_mps=0.2` on link1_collision: 1.846 s, not the file's 1.2 s) still
      reaches the contact;
    - no touch predicted along the move (obstacle out of reach or disabled): the move's end +
      TAIL_S (at least the file's value); the analysis then fails the run as a missed contact.
    Scenarios that stage no contact, other trajectories than p2p, and moves that leave the
    workspace (the bridge refuses those itself, with its reason) are left as they are.
    Here and not in the C++ loader: the prediction is campaign_geometry's (the one the campaign
    plans its contact positions with), the derived duration goes to the bridge as an ordinary
    --set and is recorded in summary.json's run.sets, so a replay or a reader sees exactly it."""
    from . import campaign_geometry as geo

    try:
        doc = geo.apply_sets(yaml.safe_load(Path(scen).read_text()) or {}, sets)
    except (OSError, yaml.YAMLError, ValueError):
        return [], None   # the bridge reports an unreadable scenario or override itself
    if not isinstance(doc, dict) or doc.get("contact_class") not in CONTACT_CLASSES:
        return [], None
    given = _set_value(sets, "duration_s")
    try:
        geo.waypoints(doc)
    except (geo.GeometryError, TypeError, ValueError):
        return [], None   # not one p2p move: the file's duration (the bridge checks the keys)
    try:
        if not (doc.get("obstacle") or {}).get("enabled", False):
            raise geo.GeometryError("obstacle.enabled is false")
        touch = geo.first_touch(doc)
    except geo.Unreachable:
        return [], None
    except geo.GeometryError as e:
        if given is not None:
            return [], {"predicted_touch_s": None, "note": str(e)}
        try:
            end = geo.move_end_s(doc)
        except (geo.GeometryError, TypeError, ValueError):
            return [], None
        file_dur = _number(doc.get("duration_s"))
        dur = max(file_dur or 0.0, math.ceil(1e3 * (end + geo.TAIL_S)) / 1e3)
        return [f"duration_s={dur:g}"], {"predicted_touch_s": None, "note": str(e), "duration_s": dur}
    except (KeyError, TypeError, ValueError):
        return [], None   # the bridge names a malformed key itself
    needed = touch.t_s + geo.MIN_TAIL_S
    info = {"predicted_touch_s": round(touch.t_s, 4), "predicted_body": touch.body}
    if given is not None:
        g = _number(given)
        if g is not None and g < needed - 5e-4:   # the campaign rounds its durations to 1 ms
            raise SystemExit(
                f"reflex scenario run: {scen}: key 'duration_s' (--set duration_s={given}): expected at least "
                f"{needed:.3f} s for this path (first touch of {touch.body} predicted at t = {touch.t_s:.3f} s "
                f"+ {geo.MIN_TAIL_S:g} s to react), got {g:g} s; leave duration_s out to have it derived")
        info["duration_s"] = g
        return [], info
    file_dur = _number(doc.get("duration_s"))
    if file_dur is not None and file_dur >= needed:
        info["duration_s"] = file_dur   # the file's own value suffices for this path: its runs unchanged
        return [], info
    dur = math.ceil(1e3 * (touch.t_s + geo.TAIL_S)) / 1e3
    info["duration_s"] = dur
    info["lengthened_from_s"] = file_dur
    return [f"duration_s={dur:g}"], info


def _number(v):
    try:
        return float(v) if v is not None and not isinstance(v, bool) else None
    except (TypeError, ValueError):
        return None


def scenario_seed(path: Path, seed):
    if seed is not None:
        return int(seed)
    try:
        doc = yaml.safe_load(path.read_text()) or {}
        return int(doc.get("seed")) if doc.get("seed") is not None else None
    except Exception:
        return None


def udp_errors(hosts: dict | None = None) -> dict:
    """UDP counters (kernel drops show as RcvbufErrors / InErrors) of this namespace, summed with
    those of the hosts' namespaces (command prefixes, as run_scenario's hosts) if given."""
    import subprocess

    texts = []
    try:
        texts.append(open("/proc/net/snmp").read())
        for pre in {tuple(p) for p in (hosts or {}).values() if p}:
            # /proc/net is the reading process's namespace: read it from inside the host
            texts.append(subprocess.run(list(pre) + ["cat", "/proc/net/snmp"], capture_output=True,
                                        text=True, timeout=10, check=True).stdout)
    except Exception:
        return {}
    out = {}
    for text in texts:
        lines = [l.split() for l in text.splitlines() if l.startswith("Udp:")]
        for k, v in zip(lines[0][1:], lines[1][1:]):
            out[k] = out.get(k, 0) + int(v)
    return out


def with_url_opts(url: str, opts: str) -> str:
    return url + ("&" if "?" in url else "?") + opts


class Progress:
    def __init__(self, total_s, stream=sys.stderr, enabled=True):
        self.total = total_s
        self.stream = stream
        self.enabled = enabled
        self.tty = stream.isatty()
        self.last_print = -1.0
        self.last_frac_step = -1

    def update(self, t_s):
        if not self.enabled or t_s is None:
            return
        now = time.monotonic()
        if self.tty:
            if now - self.last_print < 0.1:
                return
            self.last_print = now
            if self.total:
                f = min(1.0, t_s / self.total)
                bar = "#" * int(30 * f) + "." * (30 - int(30 * f))
                self.stream.write(f"\r[{bar}] {t_s:6.2f}/{self.total:.2f} s sample time ")
            else:
                self.stream.write(f"\r{t_s:8.3f} s sample time ")
            self.stream.flush()
        else:
            step = int(4 * t_s / self.total) if self.total else int(t_s)
            if step != self.last_frac_step:
                self.last_frac_step = step
                self.stream.write(f"progress: {t_s:.2f} s sample time\n")
                self.stream.flush()

    def done(self):
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def program_exe(name: str) -> Path:
    """A reflex program (reflex-record, reflex-inproc): from $REFLEX_BIN (with the services), else
    this repository's build."""
    for cand in (bin_dir() / name, REPO / "build" / "bin" / name):
        if os.access(cand, os.X_OK):
            return cand
    raise SystemExit(f"reflex: {name} not found in {bin_dir()} nor {REPO / 'build' / 'bin'} "
                     "(build it: make build)")


def recorder_exe() -> Path:
    return program_exe("reflex-record")


def recorder_name() -> str:
    """REFLEX_RECORDER: reflex-record (default) or lcm-logger (kept for comparison: it loses
    messages after any stall of more than about 5 ms, docs/design.md "Recording")."""
    name = os.environ.get("REFLEX_RECORDER", "reflex-record").strip() or "reflex-record"
    if name not in ("reflex-record", "lcm-logger"):
        raise SystemExit(f"reflex: REFLEX_RECORDER={name!r}: expected reflex-record or lcm-logger")
    return name


def logger_spec(path: Path, url: str) -> ProcSpec:
    """The run's recorder for every channel: reflex-record (its counters go to
    <path>.stats.json), or lcm-logger with REFLEX_RECORDER=lcm-logger. Either runs at SCHED_FIFO 10
    where allowed (below the pipeline, above everything else), unpinned. reflex-record takes a
    64 MiB kernel receive buffer, so a stall of the recorder only delays the datagrams; lcm-logger
    moves them into LCM's 30-message subscription queue at once and drops beyond it."""
    path = Path(path)
    if recorder_name() == "lcm-logger":
        cmd, args = lcm_tool("lcm-logger"), ["-f", "-q", "--flush-interval=50", f"--lcm-url={url}", str(path)]
    else:
        cmd, args = str(recorder_exe()), ["--out", str(path), "--force", f"--lcm-url={url}",
                                          "--rcvbuf", str(RECORDER_RCVBUF), "--stats", str(stats_path(path)),
                                          "--drain-ms", os.environ.get("REFLEX_RECORD_DRAIN_MS", str(RECORDER_DRAIN_MS))]
    spec = ProcSpec("logger", cmd, args, ready="delay:0.3")
    if os.environ.get("REFLEX_LOGGER_RT", "1") == "1" and rtprio.sched_fifo_allowed(10)[0]:
        spec.rt_priority = 10
    return spec


def stats_path(log_path: Path) -> Path:
    return Path(str(log_path) + ".stats.json")


def record_summary(log_path: Path, recorder: str | None = None) -> dict:
    """summary.json's "record": the log checked against every publisher's seq (recordcheck) and
    the recorder's own counters (kernel drops, datagrams that were not LCM) when it wrote them.
    recorder: who wrote the log (default: recorder_name()); "reflex-inproc" writes its stats file
    too (events, channels; no kernel or datagram counters: there is no socket)."""
    rec = recordcheck.check(str(log_path))
    recorder = recorder or recorder_name()
    rec["recorder"] = {"name": recorder}
    st = stats_path(log_path)
    if recorder in ("reflex-record", "reflex-inproc"):
        try:
            rec["recorder"].update(json.loads(st.read_text()))
        except (OSError, ValueError) as e:
            rec["recorder"]["error"] = f"{st}: {e}"
    return rec


def _set_value(sets, key: str):
    """The last --set value of `key` among sets ("key=value" strings), or None."""
    v = None
    for s in sets or ():
        k, _, val = s.partition("=")
        if k == key:
            v = val
    return v


def check_sample_periods(scen: Path, sets, estimator_config: Path | None, estimator_sets) -> None:
    """The robot side's sample_period_s (scenario) and the estimator's ekf.sample_time_s (its
    config) are configured apart and must agree: the EKF integrates with its T while the samples
    come k T apart (docs/design.md, "Robot side and backends"). Refuses a run where they differ."""
    from .campaign_geometry import get_dotted as number

    try:
        scen_doc = yaml.safe_load(Path(scen).read_text()) or {}
        est_doc = (yaml.safe_load(Path(estimator_config).read_text()) or {}) if estimator_config else {}
    except (OSError, yaml.YAMLError):
        return  # the services report unreadable configs themselves, naming the file
    bridge_T = _set_value(sets, "sample_period_s")
    est_T = _set_value(estimator_sets, "ekf.sample_time_s")
    try:
        bridge_T = float(bridge_T if bridge_T is not None else number(scen_doc, "sample_period_s", 0.001))
        est_T = float(est_T if est_T is not None else number(est_doc, "ekf.sample_time_s", 0.001))
    except (TypeError, ValueError):
        return  # not a number: the services' own config errors say so
    if abs(bridge_T - est_T) > 1e-12:
        raise SystemExit(f"reflex scenario run: the scenario's sample_period_s ({bridge_T} s, {scen}) "
                         f"and the estimator's ekf.sample_time_s ({est_T} s, "
                         f"{estimator_config or 'built-in default'}) differ: set both to the same period")


def snapshot_configs(out: Path, given: dict) -> dict:
    """Copies each service's config (given, else config/<service>.yaml) to out/config/ and returns
    the --config arguments per service."""
    d = out / "config"
    d.mkdir(exist_ok=True)
    args = {}
    for svc in ("estimator", "detector", "safety"):
        src = Path(given[svc]) if given.get(svc) else REPO / "config" / f"{svc}.yaml"
        if src.exists():
            dst = d / f"{svc}.yaml"
            shutil.copyfile(src, dst)
            args[svc] = ["--config", str(dst)]
    return args


def lockstep_estimator_args(mode: str) -> list[str]:
    """In lockstep the bridge waits for every answer, so a wall-clock gap between joint samples
    measures the machine (a stall of a loaded CI box), not the robot: the estimator's
    no-input timeout is widened there, as the safety service widens its wall-clock check with
    --mode lockstep. Sample-time staleness checks are unchanged; realtime keeps the configured
    timeout. (Seen: a 126 ms stall tripped the 100 ms timeout, the safety stopped the robot.)"""
    return ["--set", "service.input_timeout_ms=5000"] if mode == "lockstep" else []


def services_robot_args(out: Path, robot) -> dict:
    """--robot for the services that model the robot (estimator, detector): the file the services
    assume, copied into out/config/ like the other configs. None: their default
    (config/robots/imes_bench.yaml). The bridge keeps the scenario's `robot` (the true robot)."""
    if not robot:
        return {}
    src = Path(robot)
    if not src.is_file():
        raise SystemExit(f"reflex scenario run: --robot {robot}: no such file")
    dst = out / "config" / "robot.yaml"
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    return {svc: ["--robot", str(dst)] for svc in ("estimator", "detector")}


def build_specs(scen: Path, out: Path, mode: str, seed, sets, detector_config, svc_sets, spy: bool,
                log_url: str, robot=None, estimator_config=None, backend: str = "sim",
                hardware=None, bus_args=()) -> list[ProcSpec]:
    missing = have_services()
    if missing:
        raise SystemExit(f"reflex: missing service executables {missing} in {service_exe('x').parent} "
                         "(build them: make build, or set REFLEX_BIN)")

    def extra(svc):
        args = []
        for s in svc_sets.get(svc, []):
            args += ["--set", s]
        return args

    bridge_args = ["--scenario", str(scen), "--mode", mode]
    if seed is not None:
        bridge_args += ["--set", f"seed={seed}"]
    for s in sets:
        bridge_args += ["--set", s]
    # the services' configs are copied into the run directory and passed explicitly, so a replay
    # (and anyone reading the run later) uses exactly what the run used
    for what, path in (("--detector-config", detector_config), ("--estimator-config", estimator_config)):
        if path and not Path(path).is_file():
            raise SystemExit(f"reflex scenario run: {what} {path}: no such file")
    cfg = snapshot_configs(out, {"detector": detector_config, "estimator": estimator_config})
    est_cfg = cfg.get("estimator", [None, None])[1]
    check_sample_periods(scen, sets, Path(est_cfg) if est_cfg else None, svc_sets.get("estimator", []))
    for svc, a in services_robot_args(out, robot).items():
        cfg[svc] = cfg.get(svc, []) + a
    specs = [logger_spec(out / "run.lcmlog", log_url),
        ProcSpec("safety", str(service_exe("safety")), ["--mode", mode] + cfg.get("safety", []) + extra("safety")),
        ProcSpec("detector", str(service_exe("detector")), cfg.get("detector", []) + extra("detector")),
        ProcSpec("estimator", str(service_exe("estimator")),
                 cfg.get("estimator", []) + lockstep_estimator_args(mode) + extra("estimator")),
    ]
    if spy:
        from .spy import spy_spec

        specs.append(spy_spec())
    if backend == "ethercat":
        # the emulated bus with the scenario's world behind it, then the EtherCAT bridge on it
        from . import ethercat_run

        world_sets = ([f"seed={seed}"] if seed is not None else []) + list(sets)
        delay = ethercat_run.world_imu_delay_ms(scen, world_sets)
        specs.append(ethercat_run.emulator_spec(str(service_exe("ethercat-emu")), scen, hardware, world_sets,
                                                bus_args, delay))
        bridge_args += ethercat_run.bridge_args(hardware, delay)
    specs.append(ProcSpec("bridge", str(service_exe("bridge")), bridge_args + extra("bridge"),
                          ready="none", ends_run=True))
    # real-time scheduling of the pipeline, as on a robot PC: default in realtime mode where
    # permitted (REFLEX_RT_PRIORITY=N overrides, 0 turns it off; see rtprio.py)
    prio = rtprio.pipeline_priority(mode == "realtime", "reflex scenario run")
    rtprio.apply(specs, prio, cpu=rtprio.pipeline_cpu("reflex scenario run") if prio else None)
    if backend == "ethercat":
        from . import ethercat_run

        ethercat_run.prioritise(specs, prio, rtprio.PRIORITY_LADDER)
    return specs


def place_on_hosts(specs: list[ProcSpec], hosts: dict) -> None:
    """Prefixes each process named in `hosts` (process name -> command prefix, e.g.
    hosts.Link.process_map()) so that it runs on that host; the others stay in this namespace."""
    for s in specs:
        pre = hosts.get(s.name)
        if not pre:
            continue
        cmd = lcm_tool(s.command) if s.command in ("lcm-logger", "lcm-logplayer", "lcm-spy") else s.command
        s.args = list(pre[1:]) + [cmd] + list(s.args)
        s.command = pre[0]


def run_scenario(name: str, out: str | Path, seed=None, sets=(), mode: str = "lockstep", faults=(),
                 spy: bool = False, detector_config=None, svc_sets=None, progress: bool = True,
                 echo: bool = False, thresholds_override=None, max_wall_s: float | None = None,
                 robot=None, on_start=None, hosts: dict | None = None, estimator_config=None,
                 transport: str = "udpm", backend: str = "sim", hardware=None, bus_faults=()) -> dict:
    """Runs one scenario (must be inside a private namespace, or with an explicit LCM_DEFAULT_URL)
    and returns its summary (also written to out/summary.json). on_start(spec, popen): called
    after each process started (drills and benchmarks, e.g. bench_record's stalls). hosts: command
    prefix per process name, to run processes on other hosts of a hosts.Link (the runner itself,
    its status watch and fault plan stay in this namespace, which must reach theirs).
    transport: "udpm" (default, the reference: four processes, the recorder) or "inproc"
    (reflex-inproc, one process on memq://, lockstep only, no namespace needed; see run_inproc).
    backend: "sim" (the bridge simulates) or "ethercat" (the bridge's EtherCAT backend against
    reflex-ethercat-emu with the scenario's MuJoCo world on a veth pair in this namespace; realtime
    only; hardware: the bus config, bus_faults: the emulator's drills, see ethercat_run.py)."""
    if backend not in ("sim", "ethercat"):
        raise SystemExit(f"reflex scenario run: backend {backend!r}: expected sim or ethercat")
    bus_args = ()
    if backend == "ethercat":
        from . import ethercat_run

        ethercat_run.check_run(mode, transport, hosts)
        hardware = ethercat_run.hardware_path(hardware)
        bus_args = ethercat_run.parse_bus_faults(bus_faults)
        ethercat_run.make_veth()
    elif bus_faults or hardware:
        raise SystemExit("reflex scenario run: --hardware / --bus-fault need --backend ethercat")
    if transport not in TRANSPORTS:
        raise SystemExit(f"reflex scenario run: transport {transport!r}: expected one of {', '.join(TRANSPORTS)}")
    if transport == "inproc":
        return run_inproc(name, out, seed=seed, sets=sets, mode=mode, faults=faults, spy=spy,
                          detector_config=detector_config, svc_sets=svc_sets, echo=echo,
                          thresholds_override=thresholds_override, max_wall_s=max_wall_s, robot=robot,
                          on_start=on_start, hosts=hosts, estimator_config=estimator_config)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scen = scenario_path(name)
    seed = scenario_seed(scen, seed)
    url = isolated_url() if in_netns() else os.environ.get("LCM_DEFAULT_URL")
    if not url:
        raise SystemExit("reflex scenario run: not isolated and no LCM_DEFAULT_URL set")
    write_pidfile(out / "netns.pid")
    dur_sets, dur_info = contact_duration_sets(scen, sets)
    sets = list(sets) + dur_sets + bridge_sets(parse_faults(faults))
    specs = build_specs(scen, out, mode, seed, sets, detector_config, svc_sets or {}, spy,
                        with_url_opts(url, LOGGER_URL_OPTS), robot=robot, estimator_config=estimator_config,
                        backend=backend, hardware=hardware, bus_args=bus_args)
    for s in specs:
        s.quiet = not echo and s.name != "spy"
    # idle CPUs poll while a realtime pipeline runs at real-time priority (rtprio.IdlePolling)
    realtime_rt = mode == "realtime" and any(s.name in rtprio.PIPELINE and s.rt_priority for s in specs)
    own_argv = {s.name: [s.command] + list(s.args) for s in specs}   # before any host prefix
    if hosts:
        place_on_hosts(specs, hosts)
    plan = FaultPlan(parse_faults(faults), url)
    dur = scenario_duration(scen, sets)
    bar = Progress(dur, enabled=progress)
    t_bridge = {}

    def started(spec, p):
        if on_start is not None:
            on_start(spec, p)
        if spec.name == "bridge":
            t_bridge["start"] = time.monotonic()
            plan.start(launcher)

    launcher = Launcher(specs, lcm_url=url, log_dir=out, ready_timeout_s=20, stop_timeout_s=3,
                        out=sys.stderr if not echo else sys.stdout, on_start=started)
    limit = max_wall_s or ((dur or 30.0) * (3.0 if mode == "realtime" else 2.0) + 60.0)

    def until():
        if "start" in t_bridge and time.monotonic() - t_bridge["start"] > limit:
            launcher.say("reflex", f"error: the run did not end within {limit:.0f} s of wall time")
            launcher.failed = f"timeout after {limit:.0f} s wall time"
            return True
        return False

    def tick():
        t_s = plan.sample_time_s()
        if t_s is None and launcher.watch:
            us = [m.utime for m in launcher.watch.seen.values()]
            t_s = max(us) / 1e6 if us else None
        bar.update(t_s)
        plan.tick(launcher)

    stats_path(out / "run.lcmlog").unlink(missing_ok=True)   # the recorder writes it at its end
    udp0 = udp_errors(hosts)
    with rtprio.IdlePolling(realtime_rt, "reflex scenario run"):
        rc = launcher.run(until=until, on_tick=tick)
    udp1 = udp_errors(hosts)
    t_end = time.monotonic()
    bar.done()
    plan.stop()
    wall = t_end - t_bridge["start"] if "start" in t_bridge else None
    bridge = launcher.procs.get("bridge")
    if bridge is not None and bridge.returncode is not None and "start" in t_bridge:
        wall = (launcher.end_time or t_end) - t_bridge["start"]
    log_path = out / "run.lcmlog"
    if not log_path.exists():
        raise SystemExit(f"reflex: no log written ({launcher.failed or 'logger failed'}); see {out}/logger.log")
    # the run's own recording: a logger killed mid-write leaves an incomplete last event, which is
    # dropped and named in summary.log.truncated; an empty or unreadable log stops here (LogError)
    summary = analysis.analyse(read_log(str(log_path), allow_truncated=True), scenario=scen.stem,
                               seed=seed, mode=mode, wall_s=wall,
                               thresholds=thresholds_override, scenario_file=scen, sets=sets)
    from .paths import version

    summary["run"] = {"exit_status": rc, "failure": launcher.failed, "faults": plan.report(), "version": version(),
                      # each process's own argv (what a replay restarts), the real-time placement apart
                      "commands": own_argv,
                      "placement": rtprio.placement(specs),
                      # --two-hosts: the command prefix that ran each process on its host
                      "hosts": {s.name: list(hosts[s.name]) for s in specs if hosts and hosts.get(s.name)},
                      "sets": list(sets), "transport": "udpm", "backend": backend}
    summary["run"]["udp_drops"] = {k: udp1[k] - udp0.get(k, 0) for k in ("InErrors", "RcvbufErrors")
                                   if k in udp1}
    summary["run"]["exits"] = {n: launcher.describe_exit(p.returncode) for n, p in launcher.procs.items()}
    summary["record"] = record_summary(log_path)
    if plan.faults:
        summary["faults"] = plan.evaluate(summary, str(log_path))
    judge_contact(summary, dur_info)
    atomic.write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def judge_contact(summary: dict, dur_info: dict | None) -> None:
    """summary.json's run.status: "failed" when the process failed (exit status != 0) or when a
    contact scenario made no contact (contact.missed; its reason becomes run.failure, after any
    failure already there), else "ok". run.duration: how the duration followed from the path."""
    run = summary["run"]
    run["duration"] = dur_info
    missed = (summary.get("contact") or {}).get("missed")
    if missed:
        reason = missed["reason"]
        if dur_info and dur_info.get("predicted_touch_s") is not None:
            reason += f"; the geometry predicted {dur_info['predicted_body']} at t = {dur_info['predicted_touch_s']:.3f} s"
        elif dur_info and dur_info.get("note"):
            reason += f"; the geometry predicted no touch ({dur_info['note']})"
        run["failure"] = f"{run['failure']}; {reason}" if run.get("failure") else reason
    run["status"] = "failed" if run["exit_status"] != 0 or missed else "ok"


def run_failed(summary: dict) -> bool:
    """A failed run: the process failed or the contact scenario made no contact (judge_contact)."""
    run = summary.get("run") or {}
    return run.get("status") == "failed" or run.get("exit_status", 0) != 0


def inproc_exe() -> Path:
    return program_exe("reflex-inproc")


def inproc_command(scen: Path, out: Path, mode: str, seed, sets, detector_config, svc_sets, robot=None,
                   estimator_config=None) -> list[str]:
    """reflex-inproc's command line for a run: the same configs (snapshotted into out/config/),
    overrides and robot files the four processes get from build_specs."""
    for what, path in (("--detector-config", detector_config), ("--estimator-config", estimator_config)):
        if path and not Path(path).is_file():
            raise SystemExit(f"reflex scenario run: {what} {path}: no such file")
    unknown = sorted(set(svc_sets) - {"bridge", "estimator", "detector", "safety"})
    if unknown:
        raise SystemExit(f"reflex scenario run: --svc-set {unknown[0]}:...: expected bridge, estimator, "
                         "detector or safety")
    cfg = snapshot_configs(out, {"detector": detector_config, "estimator": estimator_config})
    cmd = [str(inproc_exe()), "--scenario", str(scen), "--log", str(out / "run.lcmlog"),
           "--stats", str(stats_path(out / "run.lcmlog"))]
    if seed is not None:
        cmd += ["--set", f"seed={seed}"]
    for s in list(sets) + list(svc_sets.get("bridge", [])):
        cmd += ["--set", s]
    for svc in ("estimator", "detector", "safety"):
        if svc in cfg:   # ["--config", path] -> --<svc>-config path
            cmd += [f"--{svc}-config", cfg[svc][1]]
    for svc, a in services_robot_args(out, robot).items():
        if svc == "estimator":   # one --robot for both (the same file)
            cmd += a
    extra = {"estimator": lockstep_estimator_args(mode)[1::2]}   # the values of its --set pairs
    for svc in ("estimator", "detector", "safety"):
        for s in extra.get(svc, []) + list(svc_sets.get(svc, [])):
            cmd += [f"--{svc}-set", s]
    return cmd


def run_inproc(name: str, out: str | Path, seed=None, sets=(), mode: str = "lockstep", faults=(),
               spy: bool = False, detector_config=None, svc_sets=None, echo: bool = False,
               thresholds_override=None, max_wall_s: float | None = None, robot=None, on_start=None,
               hosts: dict | None = None, estimator_config=None) -> dict:
    """run_scenario(..., transport="inproc"): the scenario through reflex-inproc (the services' node
    classes in one process on memq://, lockstep), the same run directory (run.lcmlog,
    run.lcmlog.stats.json, config/, inproc.log, summary.json) and the same analysis. Needs no
    network namespace. Refused: realtime mode, fault drills that kill a process or flood the bus,
    --spy and hosts (nothing to attach to); the bridge-side drills (nan:, drop:) apply."""
    import subprocess

    def refuse(why):
        raise SystemExit(f"reflex scenario run --transport inproc: {why}")

    if mode != "lockstep":
        refuse(f"--mode {mode}: inproc runs lockstep only (one thread; realtime needs the processes: "
               "use the default transport)")
    plan_faults = parse_faults(faults)
    for f in plan_faults:
        if f.kind in ("kill", "flood"):
            refuse(f"--fault {f.spec}: this drill needs separate processes on a bus ({f.kind} "
                   "kills a service / floods LCM); use the default transport (udpm)")
    if spy:
        refuse("--spy: there is no bus to watch (memq:// is inside the process)")
    if hosts:
        refuse("--two-hosts: one process cannot be split over hosts")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scen = scenario_path(name)
    seed = scenario_seed(scen, seed)
    dur_sets, dur_info = contact_duration_sets(scen, sets)
    sets = list(sets) + dur_sets + bridge_sets(plan_faults)
    cmd = inproc_command(scen, out, mode, seed, sets, detector_config, svc_sets or {}, robot=robot,
                         estimator_config=estimator_config)
    log_path = out / "run.lcmlog"
    for p in (log_path, stats_path(log_path)):
        p.unlink(missing_ok=True)   # never analyse a previous run's files
    dur = scenario_duration(scen, sets)
    limit = max_wall_s or ((dur or 30.0) * 2.0 + 60.0)
    failure = None
    t0 = time.monotonic()
    with open(out / "inproc.log", "w") as lf:
        p = subprocess.Popen(cmd, stdout=None if echo else lf, stderr=None if echo else subprocess.STDOUT,
                             stdin=subprocess.DEVNULL)
        if on_start is not None:
            on_start(ProcSpec("inproc", cmd[0], cmd[1:]), p)
        try:
            rc = p.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            p.terminate()   # the run ends at the next sample and still writes its log
            try:
                rc = p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                rc = p.wait()
            failure = f"timeout after {limit:.0f} s wall time"
    wall = time.monotonic() - t0
    if rc != 0 and failure is None:
        failure = f"reflex-inproc exit {rc}"
    if not log_path.exists():
        tail = (out / "inproc.log").read_text()[-2000:] if (out / "inproc.log").exists() else ""
        raise SystemExit(f"reflex: no log written ({failure or 'reflex-inproc failed'}); see {out}/inproc.log\n{tail}")
    summary = analysis.analyse(read_log(str(log_path), allow_truncated=True), scenario=scen.stem,
                               seed=seed, mode=mode, wall_s=wall, thresholds=thresholds_override,
                               scenario_file=scen, sets=sets)
    from .paths import version

    for f in plan_faults:   # the bridge applies them at exactly their sample time
        f.fired_us = int(round(f.at_s * 1e6))
    plan = FaultPlan(plan_faults, None)
    summary["run"] = {"exit_status": rc, "failure": failure, "faults": plan.report(), "version": version(),
                      "commands": {"inproc": cmd}, "sets": list(sets), "transport": "inproc",
                      "exits": {"inproc": Launcher.describe_exit(rc)}}
    try:
        summary["run"]["inproc"] = json.loads(stats_path(log_path).read_text())
    except (OSError, ValueError) as e:
        summary["run"]["inproc"] = {"error": f"{stats_path(log_path)}: {e}"}
    # wall_s above is the whole process (start-up: MuJoCo model, configs); the loop's own is in
    # run.inproc.wall_s / realtime_factor
    summary["record"] = record_summary(log_path, recorder="reflex-inproc")
    if plan.faults:
        summary["faults"] = plan.evaluate(summary, str(log_path))
    judge_contact(summary, dur_info)
    atomic.write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def scenario_rows(sdir: Path | None = None) -> list[dict]:
    """Every scenario file of the folder: name, contact class, duration [s] (None when the file
    does not say), the file's first comment line."""
    sdir = Path(sdir or os.environ.get("REFLEX_SCENARIO_DIR", REPO / "config" / "scenarios"))
    rows = []
    for f in sorted(sdir.glob("*.yaml")):
        try:
            doc = yaml.safe_load(f.read_text()) or {}
            cls = doc.get("contact_class", "?") if isinstance(doc, dict) else "?"
        except (OSError, yaml.YAMLError) as e:
            rows.append({"name": f.stem, "contact_class": "unreadable", "duration_s": None, "about": str(e)[:60]})
            continue
        first = next((l.lstrip("# ").strip() for l in f.read_text().splitlines() if l.startswith("#")), "")
        head, sep, rest = first.partition(":")
        about = rest.strip() if sep and " " not in head else first
        rows.append({"name": f.stem, "contact_class": cls, "duration_s": scenario_duration(f), "about": about})
    return rows


def main_list(args) -> int:
    """`reflex scenario list`: one line per scenario."""
    sdir = Path(args.dir) if getattr(args, "dir", None) else None
    rows = scenario_rows(sdir)
    if not rows:
        print(f"reflex scenario list: no scenario files in {sdir or 'config/scenarios'}", file=sys.stderr)
        return 1
    w = max(len(r["name"]) for r in rows)
    for r in rows:
        dur = f"{r['duration_s']:g} s" if r["duration_s"] is not None else "? s"
        print(f"{r['name']:<{w}}  {r['contact_class']:<10} {dur:>7}  {r['about']}")
    return 0
