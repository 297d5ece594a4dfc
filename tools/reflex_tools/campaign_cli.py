"""`reflex campaign run|report`: the command's dispatch. Its own module, because the report imports
the campaign's functions and the campaign must not import the report back."""
from __future__ import annotations

import sys
from pathlib import Path

from .campaign import run_campaign
from .campaign_spec import SpecError


def main_campaign(args) -> int:
    try:
        if args.ccmd == "run":
            try:
                res = run_campaign(args.spec, args.out, scheduler=args.scheduler, workers=args.workers,
                                   keep_logs=args.keep_logs)
            except KeyboardInterrupt:
                return 130
            return 0 if res["failed"] == 0 else 1
        from .campaign_report import report   # (its figures' imports only when asked for)

        report(Path(args.dir), Path(args.out) if args.out else None)
        return 0
    except SpecError as e:
        print(f"reflex campaign: error: {e}", file=sys.stderr)
        return 2
