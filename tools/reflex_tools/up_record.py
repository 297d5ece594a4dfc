"""`reflex up --record DIR`: the pipeline's recording, as scenario runs make it: the same recorder
(reflex-record, or lcm-logger with REFLEX_RECORDER=lcm-logger; scenario.logger_spec) started first,
on the same LCM URL with a large receive buffer, stopped last. The log is DIR/up_<UTC time>.lcmlog
(a robot PC records run after run into one folder) with reflex-record's counters beside it; when the
launch ends, DIR/<log>.record.json says how complete it is (recordcheck, as summary.json's
`record`)."""
from __future__ import annotations

import json
import time
from pathlib import Path

from . import atomic


def recorder(specs: list, record_dir, url: str) -> Path:
    """Puts the recorder first in specs (recording from before the first service starts); returns
    the log's path. SystemExit naming the folder when it cannot be used."""
    from .scenario import LOGGER_URL_OPTS, logger_spec, with_url_opts

    d = Path(record_dir)
    if d.exists() and not d.is_dir():
        raise SystemExit(f"reflex up: --record {d}: exists and is not a directory")
    d.mkdir(parents=True, exist_ok=True)
    log = d / time.strftime("up_%Y%m%dT%H%M%SZ.lcmlog", time.gmtime())
    k = 1
    while log.exists():   # two launches within a second
        log = d / time.strftime(f"up_%Y%m%dT%H%M%SZ_{k}.lcmlog", time.gmtime())
        k += 1
    spec = logger_spec(log, with_url_opts(url, LOGGER_URL_OPTS))
    spec.quiet = True
    specs.insert(0, spec)
    return log


def finish(log: Path, out=None) -> dict | None:
    """After the launch: the log's completeness next to it (<log>.record.json); None (and a note)
    when the recorder wrote nothing."""
    import sys

    from .logread import InputError
    from .scenario import record_summary

    out = out or sys.stdout
    if not log.exists():
        print(f"reflex up: --record: no log written ({log}); see the logger's output", file=out)
        return None
    try:
        rec = record_summary(log)
    except (InputError, OSError, ValueError) as e:
        print(f"reflex up: --record: {log}: {e}", file=out)
        return None
    atomic.write_text(Path(str(log) + ".record.json"), json.dumps(rec, indent=2, default=str) + "\n")
    print(f"reflex up: recorded {log} ({rec.get('recorded')} messages"
          + (", complete" if rec.get("complete") else ", incomplete: see .record.json") + ")", file=out)
    return rec
