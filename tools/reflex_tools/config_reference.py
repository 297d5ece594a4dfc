"""docs/config-reference.md: every key of every config file, generated from the C++ field tables
(services/core/include/reflex/core/fields.h) through each program's --config-reference, so the
reference cannot drift from what the programs read.

  python -m reflex_tools.config_reference            # print
  python -m reflex_tools.config_reference --write    # rewrite docs/config-reference.md
  python -m reflex_tools.config_reference --check    # exit 1 if the file is out of date
"""
from __future__ import annotations

import argparse
import subprocess
import sys

from . import atomic
from .paths import REPO, service_exe

DOC = REPO / "docs" / "config-reference.md"

# (program, section title, the file(s) it reads, what the defaults are)
SECTIONS = (
    ("bridge", "Scenario", "config/scenarios/*.yaml (`reflex-bridge --scenario`, `reflex scenario run NAME`)",
     "A scenario file sets only what differs from these defaults."),
    ("estimator", "Estimator", "config/estimator.yaml, config/estimator_paper.yaml (`reflex-estimator --config`)",
     "Defaults are the paper's filter (Sec. III-B); the shipped config/estimator.yaml overrides the "
     "tuning (bias states, Q/R from the sensor specs)."),
    ("detector", "Detector", "config/detector.yaml (`reflex-detector --config`)",
     "Defaults are the paper's simulation thresholds; the shipped config/detector.yaml overrides the "
     "thresholds (derived from contact-free runs), `coulomb_smoothing_radps` and "
     "`classification.speed_weight` (its header says why)."),
    ("safety", "Safety", "config/safety.yaml (`reflex-safety --config`)",
     "The shipped config/safety.yaml states every default explicitly."),
)

HEADER = """# Configuration keys

Generated from the programs' field tables (`python -m reflex_tools.config_reference --write`;
a test fails when this file is out of date). Every key is optional; unknown keys, wrong types and
values outside *allowed* stop start-up with the file, the key, the expected and the actual value.
Any key can be overridden on the command line with `--set dotted.key=value` (YAML syntax).
Units are those of the file (degrees where the key says `_deg`). Rules that join several keys
(an IMU delay in whole samples, time constants above two simulator steps, list lengths) are
checked after the keys and named in their error messages.
"""


def program_reference(program: str) -> str:
    exe = service_exe(program)
    if not exe.exists():
        raise SystemExit(f"config_reference: {exe} not built (make build)")
    r = subprocess.run([str(exe), "--config-reference"], capture_output=True, text=True, timeout=30)
    if r.returncode != 0 or not r.stdout.startswith("| key |"):
        raise SystemExit(f"config_reference: {exe} --config-reference failed (exit {r.returncode}): {r.stderr.strip()}")
    return r.stdout


def generate() -> str:
    parts = [HEADER]
    for program, title, files, defaults in SECTIONS:
        parts.append(f"\n## {title}\n\nFiles: {files}. {defaults}\n\n")
        parts.append(program_reference(program))
    return "".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m reflex_tools.config_reference", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help=f"rewrite {DOC.relative_to(REPO)}")
    g.add_argument("--check", action="store_true", help="exit 1 if the file differs from the programs' tables")
    a = ap.parse_args(argv)
    text = generate()
    if a.write:
        atomic.write_text(DOC, text)
        print(f"wrote {DOC}")
        return 0
    if a.check:
        if not DOC.exists() or DOC.read_text() != text:
            print(f"{DOC} is out of date: run python -m reflex_tools.config_reference --write", file=sys.stderr)
            return 1
        return 0
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
