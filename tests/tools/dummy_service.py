"""A stand-in service for the launcher tests: publishes its status (so the launcher sees it ready),
then runs until SIGINT (writing a marker) or dies after --die-after seconds with --exit-code."""
import argparse
import os
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
from reflex_tools.paths import ensure_types  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--name", required=True)
ap.add_argument("--dir", required=True)
ap.add_argument("--die-after", type=float, default=0)
ap.add_argument("--exit-code", type=int, default=3)
ap.add_argument("--ignore-sigint", action="store_true")
ap.add_argument("--no-status", action="store_true")
a = ap.parse_args()
d = Path(a.dir)
(d / f"{a.name}.pid").write_text(str(os.getpid()))
stop = {"flag": False}


def on_int(sig, frm):
    (d / f"{a.name}.sigint").write_text("1")
    if not a.ignore_sigint:
        stop["flag"] = True


signal.signal(signal.SIGINT, on_int)
import lcm  # noqa: E402

t = ensure_types()
lc = lcm.LCM()
print(f"{a.name} starting", flush=True)
t0 = time.monotonic()
while not stop["flag"]:
    if not a.no_status:
        m = t.status_t()
        m.service = a.name
        m.state = 0
        m.detail = "ok"
        m.n_counters = 0
        lc.publish("REFLEX_STATUS", m.encode())
    if a.die_after and time.monotonic() - t0 > a.die_after:
        print(f"{a.name} crashing", flush=True)
        sys.exit(a.exit_code)
    time.sleep(0.05)
print(f"{a.name} stopped cleanly", flush=True)
