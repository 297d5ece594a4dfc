"""The `reflex` command: up, scenario run|suite, report, replay, spy, bench-latency."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .paths import REPO


def _add_run_args(p, with_out=True):
    if with_out:
        p.add_argument("--out", required=True, help="output directory (run.lcmlog, summary.json, logs)")
    p.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    p.add_argument("--no-isolate", action="store_true",
                   help="use the current namespace and LCM_DEFAULT_URL instead of a private namespace")
    p.add_argument("--echo", action="store_true", help="show the services' output (prefixed)")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="reflex", description="reflex tooling: launch, scenarios, analysis, "
                                 "replay, lcm-spy (issue 6). Service executables come from $REFLEX_BIN "
                                 "(default <repo>/build/bin).")
    sub = ap.add_subparsers(dest="cmd", required=True)

    up = sub.add_parser("up", help="start the services, each as its own process")
    up.add_argument("launch", nargs="?", default=str(REPO / "config" / "launch" / "sim.yaml"),
                    help="launch file (config/launch/*.yaml; default sim.yaml)")
    up.add_argument("--isolated", action="store_true", help="run inside a private network namespace")
    up.add_argument("--lcm-url", help="LCM URL (default: launch file, then LCM_DEFAULT_URL)")
    up.add_argument("--var", action="append", default=[], metavar="K=V", help="launch-file variable ${K}")
    up.add_argument("--log-dir", help="also write each process's output to DIR/NAME.log")
    up.add_argument("--keys", help="deployment key file (default $REFLEX_KEYS; --isolated: ephemeral keys)")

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

    su = ssub.add_parser("suite", help="contact-free run, thresholds, four contact scenarios, report.md")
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
    su.add_argument("--workers", type=int, help="--free-campaign: local pool size (default: the CPU count); "
                    "on a cluster run it first with `reflex campaign run SPEC --out OUT/free_campaign "
                    "--scheduler ADDRESS` (the suite then finds its runs done)")
    su.add_argument("--calibrate", action=argparse.BooleanOptionalAction, default=None,
                    help="identify the robot file the services assume from an excitation run in the same "
                         "profile (reflex-calib dynamics + imu) first (default: on with --profile bench)")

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
    rp.add_argument("--allow-truncated", action="store_true",
                    help="report on a log whose last event is incomplete (a recording cut short by a "
                         "crash): its complete events are used, with a warning; without it such a "
                         "log is refused like an empty or corrupt one")

    rl = sub.add_parser("replay", help="replay a log's measurement channels into fresh services")
    rl.add_argument("log")
    rl.add_argument("--out", help="output directory (default: LOG_DIR/replay)")
    rl.add_argument("--speed", type=float, action="append",
                    help="lcm-logplayer speed (repeatable; default 1 and 5)")
    rl.add_argument("--detector-config", help="detector config (e.g. new thresholds to tune offline)")
    rl.add_argument("--no-isolate", action="store_true")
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

    bl = sub.add_parser("bench-latency", help="pipeline latency benchmark (realtime, udpm, isolated)")
    bl.add_argument("--seconds", type=float, default=60.0)
    bl.add_argument("--out", help="results directory (default build/bench-latency, build/bench-twohost)")
    bl.add_argument("--hosts", choices=["one", "two", "both"], default="one",
                    help="the pipeline on one host, on two hosts joined by a link (?ttl=1), or both")
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    from .logread import InputError, LogError

    try:
        return _main(args)
    except InputError as e:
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
        inproc = args.scmd == "run" and args.transport == "inproc"   # memq://: no network at all
        if not args.no_isolate and not netns.in_netns() and not inproc:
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
            return 0 if summ["run"]["exit_status"] == 0 else 1
        from .suite import run_suite

        names = args.scenarios.split(",") if args.scenarios else None
        res = run_suite(args.out, seeds=args.seeds, mode=args.mode, scenarios=names, sets=args.set,
                        factor=args.factor, figures_on=not args.no_figures, echo=args.echo,
                        profile=args.profile, protocol=args.protocol, free_seconds=args.free_seconds,
                        holdout_seeds=args.holdout_seeds,
                        calibrate=args.calibrate if args.calibrate is not None else args.profile == "bench",
                        estimator_config=args.estimator_config, free_campaign=args.free_campaign,
                        workers=args.workers)
        return 0 if res["ok"] else 1

    if args.cmd == "campaign":  # each run makes its own namespace (udpm) or needs none (inproc)
        from .campaign_cli import main_campaign

        return main_campaign(args)

    if args.cmd == "report":
        from .report import main_report

        return main_report(args)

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


if __name__ == "__main__":
    sys.exit(main())
