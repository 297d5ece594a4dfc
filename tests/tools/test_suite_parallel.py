"""`reflex scenario suite --workers N / --scheduler ADDR`: the suite's runs through the campaign
runner's executors give the same report as one after the other (every table but the wall-clock
figures), and the suite's exit status is 1 when a check of its report fails although every run
ended normally (the ideal profile's peaks exceed ISO/TS 15066's 65 N: a real failed check)."""
from __future__ import annotations

import json
import re

import pytest

from tools_helpers import reflex

SCEN = "platform_collision,link1_collision"
ARGS = ("--transport", "inproc", "--scenarios", SCEN, "--no-figures")


def comparable(report: str) -> str:
    """report.md without what depends on the machine's speed: the suite's wall time, and the
    Pipeline table's wall, real-time factor and publish latency cells."""
    report = re.sub(r"suite wall time \d+ s", "suite wall time - s", report)
    out, in_pipe = [], False
    for line in report.splitlines():
        if line.startswith("## "):
            in_pipe = line.startswith("## Pipeline")
        if in_pipe and line.startswith("| ") and not line.startswith("| run "):
            c = [x.strip() for x in line.strip("|").split("|")]
            line = f"| {c[0]} | {c[1]} | {c[2]} | {c[-1]} |"
        out.append(line)
    return "\n".join(out)


@pytest.fixture(scope="module")
def sequential(tmp_path_factory, need_services_module):
    d = tmp_path_factory.mktemp("suite") / "seq"
    r = reflex("scenario", "suite", "--out", d, *ARGS, check=False, timeout=1200)
    return d, r


@pytest.fixture(scope="module")
def need_services_module():
    from reflex_tools import paths

    missing = paths.have_services(("bridge", "estimator", "detector", "safety", "inproc"))
    if missing:
        pytest.skip(f"service executables not built: {missing}")


def _same(a, b):
    ra, rb = (a / "report.md").read_text(), (b / "report.md").read_text()
    assert comparable(ra) == comparable(rb)
    ja, jb = json.loads((a / "suite.json").read_text()), json.loads((b / "suite.json").read_text())
    assert ja["thresholds"] == jb["thresholds"] and ja["checks"] == jb["checks"]
    for run in ("contact_free_rectangle", "contact_free_rectangle_ukf", "platform_collision", "link1_collision"):
        sa = json.loads((a / run / "summary.json").read_text())
        sb = json.loads((b / run / "summary.json").read_text())
        for k in ("methods", "contact", "reaction", "isolation", "estimation", "samples"):
            assert sa[k] == sb[k], (run, k)


def test_sequential_suite_exit_status_follows_its_checks(sequential):
    d, r = sequential
    s = json.loads((d / "suite.json").read_text())
    failed = [k for k, v in s["checks"].items() if not v]
    runs = [d / n for n in ("contact_free_rectangle", "contact_free_rectangle_ukf", "platform_collision",
                            "link1_collision")]
    assert all(json.loads((x / "summary.json").read_text())["run"]["exit_status"] == 0 for x in runs)
    # the ideal profile's contacts peak far above 65 N (no drive compliance): these checks fail
    assert "peak_below_iso_min:platform_collision" in failed, s["checks"]
    assert r.returncode == 1, r.stderr[-2000:]   # cli.SUITE_CHECK_FAILED
    assert f"{len(failed)} check(s) failed" in r.stderr and "peak_below_iso_min:platform_collision" in r.stderr


def test_local_pool_of_two_gives_the_same_report(sequential, tmp_path):
    d, _ = sequential
    r = reflex("scenario", "suite", "--out", tmp_path / "pool", *ARGS, "--workers", "2", check=False, timeout=1200)
    assert "[pool of 2]" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    assert r.returncode == 1
    _same(d, tmp_path / "pool")


def test_dask_localcluster_gives_the_same_report(sequential, tmp_path):
    d, _ = sequential
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        r = reflex("scenario", "suite", "--out", tmp_path / "dask", *ARGS, "--scheduler", c.scheduler_address,
                   check=False, timeout=1200)
    assert f"[Dask {c.scheduler_address}]" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    assert r.returncode == 1
    _same(d, tmp_path / "dask")
