"""`make demo`: the main job. Runs `reflex scenario suite` in lockstep with the default seeds (inside
a private network namespace), prints the report's tables and where the report and figures are."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from .paths import REPO, have_services


def main() -> int:
    missing = have_services()
    if missing:
        print(f"demo: service executables missing in build/bin: {missing} (run make build)", file=sys.stderr)
        return 2
    out = Path(os.environ.get("REFLEX_DEMO_OUT", REPO / "out" / "demo"))
    t0 = time.monotonic()
    print(f"demo: reflex scenario suite --out {out} (lockstep, default seeds)", flush=True)
    rc = subprocess.call([sys.executable, "-m", "reflex_tools.cli", "scenario", "suite", "--out", str(out),
                          "--mode", "lockstep"])
    report = out / "report.md"
    if report.exists():
        print("\n" + report.read_text())
        figs = sorted(out.glob("*/*.png"))
        print(f"report:  {report}")
        print(f"figures: {len(figs)} PNG files under {out}/<scenario>/ (accel.png, forces.png)")
        for f in figs:
            print(f"   {f}")
        print(f"logs:    {out}/<scenario>/run.lcmlog (reflex report LOG, reflex replay LOG)")
    if rc == 1 and report.exists():
        # every run ended normally; some of the report's checks say FAIL (listed above and in the
        # report): the demo's job, the report, is done
        print("demo: the report has failed checks (its FAIL lines); every run ended normally")
        rc = 0
    print(f"demo: {time.monotonic() - t0:.0f} s, exit {rc}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
