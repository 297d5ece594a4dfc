"""Runs the reflex CLI as a subprocess (it isolates itself in a private network namespace)."""
import json
import os
import subprocess
import sys
from pathlib import Path


def reflex(*args, timeout=600, check=True):
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, env=env)
    if check and r.returncode != 0:
        raise AssertionError(f"reflex {' '.join(map(str, args))} -> {r.returncode}\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}")
    return r


def summary(d: Path) -> dict:
    return json.loads((Path(d) / "summary.json").read_text())
