"""`reflex up [LAUNCH.yaml]`: per-process launch of the services from a launch file."""
from __future__ import annotations

import os
import sys

from . import netns, rtprio
from .launch import Launcher, LaunchError, load_launch
from .paths import ISOLATED_URL

DEFAULT_VARS = {"SCENARIO": "contact_free_rectangle", "MODE": "realtime"}


def main_up(args) -> int:
    if args.isolated and not netns.in_netns():
        netns.reexec_isolated()
    variables = dict(DEFAULT_VARS)
    for kv in args.var:
        k, _, v = kv.partition("=")
        variables[k] = v
    try:
        specs, opts = load_launch(args.launch, variables)
    except (OSError, LaunchError) as e:
        print(f"reflex up: {e}", file=sys.stderr)
        return 2
    if netns.in_netns():
        url = args.lcm_url or os.environ.get("LCM_DEFAULT_URL") or ISOLATED_URL
    else:
        url = args.lcm_url or os.environ.get("LCM_DEFAULT_URL") or opts.get("lcm_url") or ISOLATED_URL
        if url.startswith("udpm"):
            ok, why = netns.multicast_route_ok()
            if not ok:
                print(f"reflex up: no usable multicast route for LCM udpm ({why}).\n{netns.MULTICAST_HELP}",
                      file=sys.stderr)
                return 2
    print(f"reflex up: {args.launch} on {url}" + (" (isolated namespace)" if netns.in_netns() else ""),
          flush=True)
    # the pipeline at real-time priority where permitted when the launch runs in realtime mode
    # (the default MODE; robot.yaml is always realtime); REFLEX_RT_PRIORITY=N overrides, 0: off
    realtime = variables.get("MODE", "realtime") == "realtime"
    prio = rtprio.pipeline_priority(realtime, "reflex up", out=sys.stdout)
    rtprio.apply(specs, prio, cpu=rtprio.pipeline_cpu("reflex up") if prio else None)
    record_log = None
    if getattr(args, "record", None):   # the pipeline's recording, as scenario runs make it
        from .up_record import recorder

        record_log = recorder(specs, args.record, url)
    launcher = Launcher(specs, lcm_url=url, ready_timeout_s=float(opts.get("ready_timeout_s", 15)),
                        stop_timeout_s=float(opts.get("stop_timeout_s", 3)), log_dir=args.log_dir,
                        keys_path=getattr(args, "keys", None))
    with rtprio.IdlePolling(prio is not None, "reflex up", out=sys.stdout):
        rc = launcher.run()
    if launcher.failed:
        print(f"reflex up: {launcher.failed}", file=sys.stderr)
    if record_log is not None:
        from .up_record import finish

        finish(record_log)
    return rc
