"""The runs of `reflex scenario suite` one after the other (default), on a local pool (--workers N)
or on a Dask cluster (--scheduler ADDRESS), through the campaign runner's executors
(campaign._Local, campaign._Dask). Each run on a pool is its own process, for udpm inside its own
network namespace, exactly as a campaign's; it calls the same run_scenario with the same
arguments and writes the same run folder (run.lcmlog, summary.json), so the suite's analysis and
report do not depend on where the runs ran.

A job is (run_scenario keyword arguments with `name` and `out`, the line logged when it starts).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from . import campaign

JOB_FILE = "suite_job.json"
TIMEOUT_S = 1800.0   # [s] one run's wall-time limit on a pool (a hung run must not hold the suite)


def _jsonable(kw: dict) -> dict:
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in kw.items()}


def run_job_here(kw: dict, progress: bool = False) -> dict:
    """One run in this process (the job process, inside its namespace for udpm; or the suite's own
    process when the runs go one after the other, with the progress bar)."""
    from .scenario import run_scenario

    kw = dict(kw)
    return run_scenario(kw.pop("name"), kw.pop("out"), progress=progress, **kw)


def execute_job(job: dict) -> dict:
    """One run as its own process group (udpm: in a fresh network namespace), on the local pool or a
    Dask worker. Returns {"summary": ...} or {"error": ...}; never raises for a failed run."""
    from .netns import netns_cmd

    out = Path(job["kw"]["out"])
    out.mkdir(parents=True, exist_ok=True)
    jf = out / JOB_FILE
    jf.write_text(json.dumps(job, indent=1))
    (out / "summary.json").unlink(missing_ok=True)   # never read a previous run's summary
    cmd = [sys.executable, "-m", "reflex_tools.suite_parallel", str(jf)]
    if job["kw"].get("transport", "udpm") == "udpm":
        cmd = netns_cmd(cmd)
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    env.pop("REFLEX_IN_NETNS", None)
    with open(out / "suite_job.out", "w") as logf:
        p = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        with campaign._LIVE_LOCK:       # stopped with the campaign's own attempts on an interrupt
            campaign._LIVE[p.pid] = p
        try:
            rc = p.wait(timeout=job.get("timeout_s", TIMEOUT_S))
        except subprocess.TimeoutExpired:
            campaign.stop_group(p)
            rc = None
        finally:
            with campaign._LIVE_LOCK:
                campaign._LIVE.pop(p.pid, None)
    if rc == 0 and (out / "summary.json").exists():
        return {"summary": json.loads((out / "summary.json").read_text())}
    tail = campaign._tail(out / "suite_job.out", 6)
    return {"error": ("timeout" if rc is None else f"exit {rc}") + (f": {tail}" if tail else ""), "rc": rc}


class _LocalJobs(campaign._Local):
    def submit(self, job):
        return self.ex.submit(execute_job, job)


class _DaskJobs(campaign._Dask):
    def submit(self, job):
        import uuid

        return self.client.submit(execute_job, job, pure=False,
                                  key=f"reflex-suite-{Path(job['kw']['out']).name}-{uuid.uuid4().hex[:6]}")


class SuiteRunner:
    """run(jobs) -> the summaries in the order of jobs. Sequential without workers and scheduler."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, transport: str = "udpm",
                 log=print, progress: bool = True):
        self.workers, self.scheduler, self.transport, self.log = workers, scheduler, transport, log
        self.progress = progress
        self.parallel = bool(scheduler) or bool(workers)

    def run(self, jobs, after=None) -> list[dict]:
        after = after or (lambda s: None)
        jobs = [(dict(kw, transport=self.transport), msg) for kw, msg in jobs]
        if not jobs:
            return []
        if not self.parallel:
            res = []
            for kw, msg in jobs:
                self.log(msg)
                s = run_job_here(kw, progress=self.progress)
                after(s)
                res.append(s)
            return res
        ex = _DaskJobs(self.scheduler) if self.scheduler else _LocalJobs(self.workers)
        futs = {}
        try:
            for i, (kw, msg) in enumerate(jobs):
                self.log(msg + (f"  [Dask {self.scheduler}]" if self.scheduler else f"  [pool of {self.workers}]"))
                futs[ex.submit({"kw": _jsonable(kw)})] = i
            got = {}
            for f in ex.as_completed(list(futs)):
                r = ex.result(f)
                i = futs[f]
                if "error" in r:
                    raise SystemExit(f"reflex suite: run {jobs[i][0]['out']} failed ({r['error']})")
                got[i] = r["summary"]
                after(got[i])
        except BaseException:
            ex.cancel(list(futs))
            raise
        ex.close()
        return [got[i] for i in range(len(jobs))]


def main(argv) -> int:
    """python -m reflex_tools.suite_parallel JOB.json (the run's own process)."""
    # a refused run (SystemExit) exits 2 with its reason in the job's output
    return campaign.run_job_process(argv[0], lambda job: run_job_here(job["kw"]), refused_rc=2)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
