"""--version on every program (the project version and the commit the build was configured at),
and the version and commit in every scenario summary (issue 16)."""
import re
import subprocess

import pytest

from reflex_tools import paths
from tools_helpers import reflex, summary

PROGRAMS = ["bridge", "estimator", "detector", "safety", "record", "calib", "inproc", "model-check",
            "ethercat-check", "ethercat-emu"]


@pytest.mark.parametrize("name", PROGRAMS)
def test_every_program_prints_its_version(name):
    exe = paths.bin_dir() / f"reflex-{name}"
    if not exe.exists():
        pytest.skip(f"{exe} not built")
    r = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert re.fullmatch(rf"reflex-{name} {re.escape(paths.version()['reflex'])} \(git [0-9a-z-]+\)\n", r.stdout), r.stdout


def test_summary_names_version_and_commit(need_services, tmp_path):
    reflex("scenario", "run", "contact_free_rectangle", "--out", tmp_path, "--set", "duration_s=0.3")
    v = summary(tmp_path)["run"]["version"]
    assert v["reflex"] == "0.4.0"
    assert v["commit"] and re.fullmatch(r"[0-9a-f]{7,40}(-dirty)?|.*-g[0-9a-f]+(-dirty)?", v["commit"]), v
