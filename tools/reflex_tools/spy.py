"""`reflex spy`: lcm-spy with the project's generated Java types on CLASSPATH and the right LCM URL,
in this namespace or attached to an isolated run (nsenter into the run's network namespace)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from .launch import ProcSpec
from .netns import nsenter_prefix
from .paths import ISOLATED_URL, java_classpath, lcm_tool, types_jar


def spy_env() -> dict:
    env = dict(os.environ)
    cp = java_classpath()
    env["CLASSPATH"] = cp + (":" + env["CLASSPATH"] if env.get("CLASSPATH") else "")
    return env


def spy_command(url: str | None) -> list[str]:
    cmd = [lcm_tool("lcm-spy")]
    if url:
        cmd.append(f"--lcm-url={url}")
    return cmd


def spy_spec() -> ProcSpec:
    if types_jar() is None:
        raise SystemExit("reflex spy: build/share/java/reflex_lcmtypes.jar missing (make build)")
    env = spy_env()
    return ProcSpec("spy", lcm_tool("lcm-spy"), [], env={"CLASSPATH": env["CLASSPATH"]}, ready="none")


def run_pid_of(run: str) -> int:
    p = Path(run)
    pidfile = p / "netns.pid" if p.is_dir() else p
    if not pidfile.exists():
        raise SystemExit(f"reflex spy --attach: {pidfile} not found (a run writes it while it is running)")
    pid = int(pidfile.read_text().split()[0])
    if not Path(f"/proc/{pid}/ns/net").exists():
        raise SystemExit(f"reflex spy --attach: the run {run} (pid {pid}) is not running any more")
    return pid


def main_spy(attach: str | None, url: str | None, extra=()) -> int:
    if types_jar() is None:
        print("reflex spy: build/share/java/reflex_lcmtypes.jar missing: build the project first (make build)",
              file=sys.stderr)
        return 2
    if attach:
        cmd = nsenter_prefix(run_pid_of(attach)) + spy_command(url or ISOLATED_URL)
    else:
        cmd = spy_command(url or os.environ.get("LCM_DEFAULT_URL"))
    cmd += list(extra)
    print("reflex spy:", " ".join(cmd), file=sys.stderr)
    return subprocess.call(cmd, env=spy_env())
