"""The `reflex` command: up, scenario run|suite|list|compare, report, replay, spy, campaign, config
merge, bench-latency.

Conventions of every subcommand: `--isolate/--no-isolate` (a private network namespace or the
current one; the default is per subcommand and named in its --help), `-q/--quiet` and
`-v/--verbose`, colour only on a terminal and never with NO_COLOR set, exit 0 only when the
command did what it was asked and every check it makes passed."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .paths import REPO


# ---- conventions shared by the subcommands (isolation, verbosity, deprecated spellings) ----

class _Deprecated(argparse.Action):
    """An old spelling kept working but hidden from --help: it warns and sets the new option."""

    def __init__(self, option_strings, dest, new="", value=True, **kw):
        kw.pop("nargs", None)
        super().__init__(option_strings, dest, nargs=0, help=argparse.SUPPRESS, **kw)
        self.new, self.value = new, value

    def __call__(self, parser, namespace, values, option_string=None):
        if os.environ.get("REFLEX_IN_NETNS") != "1":   # once, not again after the re-exec in a namespace
            print(f"{parser.prog}: warning: {option_string} is deprecated; use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, self.value)


def _add_isolation(p, default: bool, why: str):
    p.add_argument("--isolate", action=argparse.BooleanOptionalAction, default=default,
                   help=("run inside a private network namespace (tools/netns-run), or with --no-isolate in "
                         "the current one and its LCM_DEFAULT_URL; default: "
                         f"{'--isolate' if default else '--no-isolate'} ({why})"))


def _add_verbosity(p):
    if any("--quiet" in a.option_strings for a in p._actions):
        return
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true",
                   help="no progress and no report on stdout (warnings and errors still on stderr; "
                        "the exit status and the output files say how it went)")
    g.add_argument("-v", "--verbose", action="store_true",
                   help="more: the services' own output (prefixed), full tracebacks on errors")


def _all_parsers(ap):
    """ap and every subcommand's parser below it (also those added after this module was written)."""
    yield ap
    for a in ap._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sp in dict.fromkeys(a.choices.values()):
                yield from _all_parsers(sp)


def _add_run_args(p, with_out=True):
    if with_out:
        p.add_argument("--out", required=True, help="output directory (run.lcmlog, summary.json, logs)")
    p.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    _add_isolation(p, True, "a simulated robot never shares a network with a real one")
    p.add_argument("--echo", action="store_true", help="show the services' output (prefixed; as --verbose)")


class _Version(argparse.Action):
    """--version: the version and the checkout's commit (computed only when asked: git describe
    costs a process), then exit 0."""

    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        from .paths import version

        v = version()
        print(f"reflex {v['reflex'] or '?'} (git {v['commit'] or 'unknown'})")
        parser.exit(0)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="reflex", description="reflex tooling: launch, scenarios, analysis, "
                                 "replay, lcm-spy, campaigns, config merge. Service executables come from "
                                 "$REFLEX_BIN (default <repo>/build/bin). Colour only on a terminal, never "
                                 "with NO_COLOR set.")
    ap.add_argument("--version", action=_Version, help="print the version and the checkout's commit, then exit")
    sub = ap.add_subparsers(dest="cmd", required=True)

    up = sub.add_parser("up", help="start the services, each as its own process")
    up.add_argument("launch", nargs="?", default=str(REPO / "config" / "launch" / "sim.yaml"),
                    help="launch file (config/launch/*.yaml; default sim.yaml)")
    _add_isolation(up, False, "reflex up starts the services on this host's network, e.g. a robot cell")
    up.add_argument("--isolated", dest="isolate", action=_Deprecated, new="--isolate")
    up.add_argument("--lcm-url", help="LCM URL (default: launch file, then LCM_DEFAULT_URL)")
    up.add_argument("--var", action="append", default=[], metavar="K=V", help="launch-file variable ${K}")
    up.add_argument("--log-dir", help="also write each process's output to DIR/NAME.log")
    up.add_argument("--keys", help="deployment key file (default $REFLEX_KEYS; --isolate: ephemeral keys)")
    up.add_argument("--record", metavar="DIR",
                    help="record every channel with the pipeline (the recorder of scenario runs, "
                         "reflex-record) into DIR/up_<UTC>.lcmlog, its completeness in <log>.record.json")

    ky = sub.add_parser("keys", help="create a deployment key file (mode 0600) for authenticated messages")
    ky.add_argument("--out", required=True, help="key file to write")
    ky.add_argument("--only", help="comma-separated sources (default: bridge,estimator,detector,safety,operator)")
    ky.add_argument("--window-ms", type=int, help="accepted clock difference between hosts [ms] (default 2000)")
    ky.add_argument("--force", action="store_true", help="replace an existing file")

    rs = sub.add_parser("reset", help="operator reset of a latched stop (signed with the operator's key)")
    rs.add_argument("--operator", required=True, help="operator name (recorded in the safety's status)")
    rs.add_argument("--reason", default="", help="why")
    rs.add_argument("--keys", help="key file holding the operator key (default $REFLEX_KEYS)")
    rs.add_argument("--lcm-url", help="LCM URL (default LCM_DEFAULT_URL)")
    rs.add_argument("--timeout", type=float, default=2.0, help="wait for the safety's answer [s]")

    sc = sub.add_parser("scenario", help="run one scenario or the suite")
    ssub = sc.add_subparsers(dest="scmd", required=True)
    run = ssub.add_parser("run", help="run one scenario through the whole pipeline and analyse its log")
    run.add_argument("name", help="scenario name (config/scenarios/NAME.yaml) or a path")
    _add_run_args(run)
    run.add_argument("--seed", type=int)
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    run.add_argument("--svc-set", action="append", default=[], metavar="SERVICE:KEY=VALUE",
                     help="override passed to one service (e.g. detector:primary_method=mo_k135)")
    run.add_argument("--protocol", choices=["reaction", "paper"], default="reaction",
                     help="reaction: the configured primary method starts the reaction; paper: the "
                          "lowest momentum-observer gain does (the paper's bench protocol), so every "
                          "other method's detection is measured before the robot reacts")
    run.add_argument("--detector-config", help="detector config YAML (thresholds)")
    run.add_argument("--estimator-config",
                     help="estimator config YAML (default config/estimator.yaml; the paper's filter: "
                          "config/estimator_paper.yaml)")
    run.add_argument("--robot", metavar="FILE",
                     help="robot file the estimator and detector assume (e.g. a calibrated one; "
                          "default config/robots/imes_bench.yaml); the bridge simulates the "
                          "scenario's own robot")
    run.add_argument("--fault", action="append", default=[],
                     help="kill:SERVICE[@T] | flood:CHANNEL[@T][:RATE] | nan:imu[@T] | drop:imu[@T][:MS]")
    run.add_argument("--backend", choices=["sim", "ethercat"], default="sim",
                     help="sim (default): the bridge simulates the bench; ethercat: the bridge's EtherCAT "
                          "backend (SOEM) against reflex-ethercat-emu with the scenario's MuJoCo world on a "
                          "veth pair in the run's namespace; realtime only (docs/hardware.md)")
    run.add_argument("--hardware", metavar="FILE",
                     help="--backend ethercat: the bus config (default config/hardware/imes_bench.yaml)")
    run.add_argument("--bus-fault", action="append", default=[], metavar="SAMPLE:CMD",
                     help="--backend ethercat: an emulator drill at a world sample, e.g. '400:drop 5', "
                          "'400:fault 2', '400:link-down 100', '400:stall', or wrong-identity:POS")
    run.add_argument("--spy", action="store_true", help="start lcm-spy inside the run's namespace")
    run.add_argument("--two-hosts", action="store_true",
                     help="the bridge on a simulated robot PC, the other services and the recorder on a "
                          "control PC: network namespaces on one link, udpm ?ttl=1 (docs/security.md)")
    run.add_argument("--report", action="store_true", help="also write the figures (reflex report)")
    run.add_argument("--transport", choices=["udpm", "inproc"], default="udpm",
                     help="udpm (default, the reference): the four services as processes over LCM udpm "
                          "in a private network namespace, recorded by reflex-record; inproc: the same "
                          "node classes in one process on memq:// (reflex-inproc), lockstep only, no "
                          "namespace, the same messages apart from wall-clock stamps, several times faster "
                          "than udpm (campaigns; bench-inproc prints the real-time factor); refuses --mode realtime, kill:/flood: drills, "
                          "--spy, --two-hosts (docs/design.md, \"Transport inproc\")")

    su = ssub.add_parser("suite", help="contact-free run, thresholds, four contact scenarios, report.md",
                         epilog="exit status: 0 every run ended normally and every check of report.md passed; "
                                "1 a check failed (named on stderr); 3 a run failed or a scenario is missing")
    _add_run_args(su)
    su.add_argument("--seeds", type=int, default=1, help="seeds per scenario (1, 2, ...)")
    su.add_argument("--scenarios", help="comma-separated contact scenarios (default: all four)")
    su.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override for every run")
    su.add_argument("--factor", type=float, default=2.0, help="threshold safety factor (paper: 2)")
    su.add_argument("--no-figures", action="store_true")
    su.add_argument("--profile", choices=["ideal", "bench"], default="ideal",
                    help="simulated robot: ideal, or the bench profile (docs/bench-profile.md)")
    su.add_argument("--protocol", choices=["reaction", "paper"], default="reaction",
                    help="paper: the lowest MO gain starts the reactions (every method's detection measured)")
    su.add_argument("--free-seconds", type=float, default=None,
                    help="length [s] of each contact-free run the thresholds come from (default: the scenario's)")
    su.add_argument("--holdout-seeds", type=int, default=0,
                    help="further contact-free runs (seeds 1001, ...) checked for false positives")
    su.add_argument("--estimator-config", help="estimator config YAML for every run (default config/estimator.yaml; "
                                               "the paper's filter: config/estimator_paper.yaml)")
    su.add_argument("--free-campaign", metavar="SPEC",
                    help="thresholds and false-positive figures from a campaign of contact-free runs "
                         "(e.g. config/campaigns/contact_free_thresholds.yaml: 60 seeds x 12 s) instead "
                         "of one contact_free_rectangle run (docs/campaigns.md)")
    su.add_argument("--workers", type=int,
                    help="the suite's runs on a local pool of N processes (the campaign runner's executor; "
                         "default: one after the other) and --free-campaign's pool (default there: the CPU "
                         "count)")
    su.add_argument("--calibrate", action=argparse.BooleanOptionalAction, default=None,
                    help="identify the robot file the services assume from an excitation run in the same "
                         "profile (reflex-calib dynamics + imu) first (default: on with --profile bench)")

    su.add_argument("--scheduler", metavar="ADDRESS",
                    help="the suite's runs (contact-free, contact scenarios x seeds) on a Dask distributed "
                         "scheduler (e.g. tcp://host:8786) through the campaign runner's executor; the run "
                         "folders must be on a file system the workers share (docs/campaigns.md)")
    su.add_argument("--transport", choices=["udpm", "inproc"], default="udpm",
                    help="as for `scenario run`: udpm (default) or inproc (memq://, lockstep, no namespace)")

    ls = ssub.add_parser("list", help="the scenarios: name, contact class, duration (one line each)")
    ls.add_argument("--dir", help="scenario folder (default $REFLEX_SCENARIO_DIR or config/scenarios)")

    cp = ssub.add_parser("compare", help="paper bench, bench profile and ideal profile side by side (two suites)")
    cp.add_argument("--bench", required=True, help="suite directory of `suite --profile bench`")
    cp.add_argument("--ideal", required=True, help="suite directory of `suite --profile ideal`")
    cp.add_argument("--out", required=True, help="output directory (compare.md, compare_detection.png)")

    rp = sub.add_parser("report", help="analysis and PNG figures of any recorded log")
    rp.add_argument("log")
    rp.add_argument("--out", help="output directory (default: the log's directory)")
    rp.add_argument("--calib-log", help="calibration log for the IMU before/after figure (Fig. 7)")
    rp.add_argument("--calib-yaml", help="calibrated robot YAML (the 'after' model)")
    rp.add_argument("--scenario", default="")
    rp.add_argument("--thresholds", help="YAML with thresholds: {method: [fx, fy, mz]} to apply offline")
    rp.add_argument("--robot", metavar="FILE",
                    help="robot file of the IMU model (mounting, gravity) for the IMU residuals and the "
                         "calibration figure's 'before' (default config/robots/imes_bench.yaml); a log "
                         "without REFLEX_TRUTH (a robot's) always gets estimates vs thresholds, the "
                         "safety-mode timeline and the IMU residuals, any log with --robot")
    rp.add_argument("--allow-truncated", action="store_true",
                    help="report on a log whose last event is incomplete (a recording cut short by a "
                         "crash): its complete events are used, with a warning; without it such a "
                         "log is refused like an empty or corrupt one")

    ex = sub.add_parser("export", help="a log as MCAP (Foxglove), CSV per channel or a ROS 2 bag "
                        "(docs/export.md)")
    ex.add_argument("log")
    ex.add_argument("--format", required=True, choices=["mcap", "csv", "rosbag2"],
                    help="mcap: one file, JSON messages with JSON-Schema channels; csv: a folder with "
                         "CHANNEL.csv per channel and export.json; rosbag2: a bag folder (sqlite3) of "
                         "the ROS 2 counterparts (JointState, Imu, WrenchStamped, DiagnosticArray)")
    ex.add_argument("--out", required=True, help="output file (mcap) or folder (csv, rosbag2)")
    ex.add_argument("--allow-truncated", action="store_true",
                    help="export the complete events of a log whose last event is cut (with a warning)")

    rl = sub.add_parser("replay", help="replay a log's measurement channels into fresh services")
    rl.add_argument("log")
    rl.add_argument("--out", help="output directory (default: LOG_DIR/replay)")
    rl.add_argument("--speed", type=float, action="append",
                    help="lcm-logplayer speed (repeatable; default 1 and 5)")
    rl.add_argument("--detector-config", help="detector config (e.g. new thresholds to tune offline)")
    _add_isolation(rl, True, "the replayed services must not meet a live pipeline")
    rl.add_argument("--strict-timing", action="store_true",
                    help="keep the safety's joints-vs-wrench sample-lag check (5 ms) as configured")

    sp = sub.add_parser("spy", help="lcm-spy with the project's types")
    sp.add_argument("--attach", metavar="RUN", help="run directory of an isolated run (its netns.pid)")
    sp.add_argument("--lcm-url")
    sp.add_argument("--check", metavar="DIR", help="headless check: Xvfb + lcm-spy against a scenario run "
                    "(isolated); writes DIR/spy_check.json and DIR/spy.png")
    sp.add_argument("--scenario", default="platform_collision", help="scenario for --check")
    sp.add_argument("--mode", default="realtime", choices=["lockstep", "realtime"], help="mode for --check")

    ca = sub.add_parser("campaign", help="many runs over sampled parameters: results table, report (docs/campaigns.md)")
    csub = ca.add_subparsers(dest="ccmd", required=True)
    cr = csub.add_parser("run", help="run a campaign spec (resumes an interrupted one in the same --out)")
    cr.add_argument("spec", help="campaign spec YAML (config/campaigns/*.yaml)")
    cr.add_argument("--out", required=True, help="campaign directory (results.csv, runs/)")
    cr.add_argument("--scheduler", metavar="ADDRESS",
                    help="Dask distributed scheduler (e.g. tcp://host:8786); default: a local process pool")
    cr.add_argument("--workers", type=int, help="local pool size (default: the CPU count)")
    cr.add_argument("--keep-logs", action="store_true", help="keep every run's run.lcmlog")
    crp = csub.add_parser("report", help="figures and report.md of a campaign directory")
    crp.add_argument("dir", help="campaign directory (of campaign run --out)")
    crp.add_argument("--out", help="where to write (default DIR/report)")

    cf = sub.add_parser("config", help="config files: merge calibration results into a robot file")
    cfsub = cf.add_subparsers(dest="ccmd", required=True)
    cm = cfsub.add_parser("merge", help="BASE with the keys of RESULT(s) put in (every other key kept, in order), "
                                        "written atomically to --out; a RESULT key BASE lacks is refused")
    cm.add_argument("base", help="the complete file (e.g. config/robots/imes_bench.yaml)")
    cm.add_argument("results", nargs="+", help="result fragments (e.g. reflex-calib dynamics / imu --out files)")
    cm.add_argument("--out", required=True, help="the merged file to write")

    bl = sub.add_parser("bench-latency", help="pipeline latency benchmark (realtime, udpm, isolated)")
    bl.add_argument("--seconds", type=float, default=60.0)
    bl.add_argument("--out", help="results directory (default build/bench-latency, build/bench-twohost)")
    bl.add_argument("--hosts", choices=["one", "two", "both"], default="one",
                    help="the pipeline on one host, on two hosts joined by a link (?ttl=1), or both")
    for p in _all_parsers(ap):
        if p is not ap:
            _add_verbosity(p)
    return ap


def _conventions(args):
    """The shared options turned into what the subcommands read: the old attribute names of the
    isolation flag, --verbose as --echo, --quiet as no stdout."""
    if hasattr(args, "isolate"):
        args.no_isolate = not args.isolate
        args.isolated = args.isolate
    if getattr(args, "verbose", False) and hasattr(args, "echo"):
        args.echo = True
    if getattr(args, "quiet", False):
        sys.stdout = open(os.devnull, "w")


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    _conventions(args)
    from .logread import InputError, LogError

    try:
        return _main(args)
    except BrokenPipeError:
        # the reader of our output went away (e.g. `reflex scenario list | head`): no traceback
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except InputError as e:
        if getattr(args, "verbose", False):
            raise
        # a missing, empty, truncated, corrupt or foreign input: one line, no traceback, exit 2
        msg = str(e)
        if isinstance(e, LogError) and e.kind == "truncated" and args.cmd == "report":
            msg += "; --allow-truncated reports on them"
        print(f"reflex {args.cmd}: error: {msg}", file=sys.stderr)
        return 2


def _main(args) -> int:
    from . import netns

    if args.cmd == "up":
        from .up import main_up

        return main_up(args)

    if args.cmd in ("keys", "reset"):
        from . import security

        return security.main_keys(args) if args.cmd == "keys" else security.main_reset(args)

    if args.cmd == "scenario":
        if args.scmd == "compare":  # offline: reads two suites, needs no network
            from .compare import main_compare

            return main_compare(args)
        if args.scmd == "list":
            from .scenario import main_list

            return main_list(args)
        # memq:// needs no network at all; a suite on a pool or a cluster isolates each run itself
        own_namespaces = (args.scmd in ("run", "suite") and args.transport == "inproc") or \
            (args.scmd == "suite" and bool(args.workers or args.scheduler))
        if not args.no_isolate and not netns.in_netns() and not own_namespaces:
            netns.reexec_isolated()
        from . import scenario

        if args.scmd == "run":
            svc = {}
            if args.protocol == "paper":
                from .methods import paper_protocol_primary

                p = paper_protocol_primary(args.detector_config or None)
                # the detector names its primary method; the safety reacts to it (no key there)
                svc.setdefault("detector", []).append(f"primary_method={p}")
            for s in args.svc_set:
                name, _, kv = s.partition(":")
                svc.setdefault(name, []).append(kv)
            from contextlib import nullcontext

            from .hosts import HostsError, pipeline_link

            if args.transport == "inproc" and args.two_hosts:
                print("reflex scenario run --transport inproc: --two-hosts: one process cannot be split "
                      "over hosts", file=sys.stderr)
                return 2
            try:
                with pipeline_link() if args.two_hosts else nullcontext() as link:
                    # a robot on a bus runs realtime: that is the default with --backend ethercat
                    mode = ("realtime" if args.backend == "ethercat" and
                            not any(a == "--mode" or a.startswith("--mode=") for a in sys.argv) else args.mode)
                    summ = scenario.run_scenario(args.name, args.out, seed=args.seed, sets=args.set,
                                                 progress=not args.quiet,
                                                 mode=mode, faults=args.fault, spy=args.spy,
                                                 detector_config=args.detector_config, svc_sets=svc,
                                                 estimator_config=args.estimator_config,
                                                 echo=args.echo, robot=args.robot,
                                                 hosts=link.process_map() if link else None,
                                                 transport=args.transport, backend=args.backend,
                                                 hardware=args.hardware, bus_faults=args.bus_fault)
            except HostsError as e:
                print(f"reflex scenario run --two-hosts: {e}", file=sys.stderr)
                return 2
            from .analysis import one_screen

            print(one_screen(summ))
            if summ.get("record"):
                from .recordcheck import one_line

                print(one_line(summ["record"]))
            if summ.get("faults"):
                print("faults:", json.dumps(summ["faults"], indent=1, default=str))
            print(f"summary: {Path(args.out) / 'summary.json'}   log: {Path(args.out) / 'run.lcmlog'}")
            if args.report:
                from .report import figures

                for f in figures(str(Path(args.out) / "run.lcmlog"), args.out, summ):
                    print("figure:", f)
            if summ["run"].get("status") == "failed" and summ["run"].get("failure"):
                print(f"reflex scenario run: failed: {summ['run']['failure']}", file=sys.stderr)
            return 1 if scenario.run_failed(summ) else 0
        from .suite import run_suite

        names = args.scenarios.split(",") if args.scenarios else None
        res = run_suite(args.out, seeds=args.seeds, mode=args.mode, scenarios=names, sets=args.set,
                        factor=args.factor, figures_on=not args.no_figures, echo=args.echo,
                        profile=args.profile, protocol=args.protocol, free_seconds=args.free_seconds,
                        holdout_seeds=args.holdout_seeds,
                        calibrate=args.calibrate if args.calibrate is not None else args.profile == "bench",
                        estimator_config=args.estimator_config, free_campaign=args.free_campaign,
                        workers=args.workers, scheduler=args.scheduler, transport=args.transport,
                        log=(lambda *a: None) if args.quiet else print, progress=not args.quiet)
        return suite_exit_status(res)

    if args.cmd == "campaign":  # each run makes its own namespace (udpm) or needs none (inproc)
        from .campaign_cli import main_campaign

        return main_campaign(args)

    if args.cmd == "config":
        from .config_merge import main_config

        return main_config(args)

    if args.cmd == "report":
        from .report import main_report

        return main_report(args)

    if args.cmd == "export":
        from .export import main_export

        return main_export(args)

    if args.cmd == "replay":
        from .replay import check_inputs, main_replay

        if not args.no_isolate and not netns.in_netns():
            check_inputs(args)   # refuse bad input before setting up a namespace
            netns.reexec_isolated()

        return main_replay(args)

    if args.cmd == "spy":
        if args.check:
            if not netns.in_netns():
                netns.reexec_isolated()
            from .spy_check import spy_check

            res = spy_check(Path(args.check), scenario=args.scenario, mode=args.mode)
            (Path(args.check) / "spy_check.json").write_text(json.dumps(res, indent=2) + "\n")
            print(json.dumps(res, indent=2))
            return 0 if not res["missing_types"] and not res["unknown_rows"] else 1
        from .spy import main_spy

        return main_spy(args.attach, args.lcm_url)

    if args.cmd == "bench-latency":
        if not netns.in_netns():
            netns.reexec_isolated()
        from .bench_latency import main as bench

        return bench(["--seconds", str(args.seconds), "--hosts", args.hosts] +
                     (["--out", args.out] if args.out else []))
    return 2


SUITE_CHECK_FAILED = 1   # every run ended normally, a check of the report failed
SUITE_RUN_FAILED = 3     # a run failed or a scenario is missing: the report is incomplete


def suite_exit_status(res: dict, err=None) -> int:
    """0 when every run of the suite ended normally and every check of its report passed;
    SUITE_CHECK_FAILED (1) when the runs did but a check failed; SUITE_RUN_FAILED (3) when a run
    failed or a scenario is missing. What failed is named on stderr."""
    err = err or sys.stderr
    failed = [k for k, v in (res.get("checks") or {}).items() if not v]
    if failed:
        print(f"reflex scenario suite: {len(failed)} check(s) failed: {', '.join(failed)} "
              f"(see {res.get('report')})", file=err)
    if not res.get("ok"):
        print("reflex scenario suite: a run failed or a scenario is missing (see the report)", file=err)
        return SUITE_RUN_FAILED
    return SUITE_CHECK_FAILED if failed else 0


if __name__ == "__main__":
    sys.exit(main())
