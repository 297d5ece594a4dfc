"""Estimator acceptance on logs the sim produced (issues 4 and 18): the whole pipeline runs the
contact_free_rectangle scenario in lockstep (reflex scenario run, private network namespace),
and the project's analysis code (reflex_tools.metrics.nrmse_snr, logread) computes, from the
recorded log alone, NRMSE = RMSE / range(true) and SNR = 10 log10(sum y^2 / sum (y - yhat)^2) of
the EKF and the numerical baseline against the ground truth.

Asserted: the services' default (config/estimator.yaml, bias states) meets the paper's figure
(NRMSE < 0.012, SNR >= 25 dB on x and y) on the worst of 10 seeds, with a median NRMSE <= 0.003,
and the baseline far worse; the paper's filter (config/estimator_paper.yaml) meets it on seed 1
and does worse than the default on a seed whose drawn accelerometer bias it cannot absorb.
REFLEX_EST_FULL=1 adds the IMU-delay runs (sim.imu.delay_ms = 3).

Needs the four service executables in $REFLEX_BIN (default build/bin); skipped otherwise.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("REFLEX_BIN", REPO / "build" / "bin"))
SERVICES = ("bridge", "estimator", "detector", "safety")
PAPER_PROFILE = REPO / "config" / "estimator_paper.yaml"
# Seeds of the many-seed acceptance: none of them is a scenario's default seed.
SEEDS = tuple(range(21, 31))
# Scenario name or path (default: the shipped contact_free_rectangle).
SCENARIO = os.environ.get("REFLEX_EST_SCENARIO", "contact_free_rectangle")

pytestmark = pytest.mark.skipif(
    any(not os.access(BIN / f"reflex-{s}", os.X_OK) for s in SERVICES),
    reason=f"service executables missing in {BIN}")


def run(tmp: Path, name: str, scen_sets=(), est_sets=(), est_config=None) -> dict:
    out = tmp / name
    cmd = [sys.executable, "-m", "reflex_tools.cli", "scenario", "run", SCENARIO,
           "--out", str(out)]
    if est_config:
        cmd += ["--estimator-config", str(est_config)]
    for s in scen_sets:
        cmd += ["--set", s]
    for s in est_sets:
        cmd += ["--svc-set", f"estimator:{s}"]
    env = dict(os.environ, REFLEX_BIN=str(BIN))
    # The runner's own summary is not needed (and not trusted): figures come from the log below.
    subprocess.run(cmd, cwd=REPO, env=env, timeout=300, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    log_path = out / "run.lcmlog"
    assert log_path.exists(), f"no log from {' '.join(cmd)}"
    return figures(log_path)


def figures(log_path: Path) -> dict:
    from reflex_tools.metrics import nrmse_snr
    from reflex_tools.logread import read_log

    log = read_log(str(log_path))
    st, tr = log.state, log.truth
    common, i_s, i_t = np.intersect1d(st["seq"], tr["seq"], return_indices=True)
    assert len(common) > 1000, "too few state samples paired with the truth"
    y = tr["xdd"].reshape(-1, 3)[i_t]
    assert np.ptp(y[:, 0]) > 20.0, "the robot did not run the rectangle"
    res = {"paired": int(len(common))}
    for key, col in (("ekf", "xdd_ekf"), ("numeric", "xdd_numeric")):
        n, s = nrmse_snr(y, st[col].reshape(-1, 3)[i_s])
        res[key] = {"nrmse": n, "snr_db": s}
    return res


def show(name: str, f: dict) -> None:
    for key in ("ekf", "numeric"):
        n, s = f[key]["nrmse"], f[key]["snr_db"]
        print(f"{name:>24} {key:>7}: NRMSE x {n[0]:.4f} y {n[1]:.4f} phi {n[2]:.4f} | "
              f"SNR x {s[0]:.1f} y {s[1]:.1f} phi {s[2]:.1f} dB")


def test_default_meets_fig4_on_every_seed(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    # two runs at a time (lockstep: the figures do not depend on the machine's load)
    with ThreadPoolExecutor(2) as ex:
        res = list(ex.map(lambda sd: run(tmp_path, f"seed{sd}", scen_sets=[f"seed={sd}"]), SEEDS))
    for sd, f in zip(SEEDS, res):
        show(f"default, seed {sd}", f)
    nrmse = np.array([f["ekf"]["nrmse"][:2] for f in res])    # seeds x (x, y)
    snr = np.array([f["ekf"]["snr_db"][:2] for f in res])
    worst = int(np.argmax(nrmse.max(axis=1)))
    print(f"default over {len(SEEDS)} seeds: NRMSE median {np.median(nrmse):.4f}, worst "
          f"{nrmse.max():.4f} (seed {SEEDS[worst]}); SNR median {np.median(snr):.1f} dB, worst "
          f"{snr.min():.1f} dB")
    assert nrmse.max() < 0.012
    assert snr.min() >= 25.0
    assert np.median(nrmse) <= 0.003
    for f in res:
        for a in (0, 1):
            assert f["numeric"]["nrmse"][a] > 3 * f["ekf"]["nrmse"][a]
            assert f["numeric"]["snr_db"][a] < f["ekf"]["snr_db"][a] - 10
        assert f["ekf"]["nrmse"][2] is not None  # phi reported


def test_paper_filter_for_comparison(tmp_path):
    paper = run(tmp_path, "paper", est_config=PAPER_PROFILE)
    show("paper EKF, seed 1", paper)
    for a in (0, 1):
        assert paper["ekf"]["nrmse"][a] < 0.012
        assert paper["ekf"]["snr_db"][a] >= 25.0
    # seed 3 draws an accelerometer bias that costs the paper's filter its margin in y
    paper3 = run(tmp_path, "paper3", scen_sets=["seed=3"], est_config=PAPER_PROFILE)
    default3 = run(tmp_path, "default3", scen_sets=["seed=3"])
    show("paper EKF, seed 3", paper3)
    show("default, seed 3", default3)
    assert max(default3["ekf"]["nrmse"][:2]) < 0.5 * max(paper3["ekf"]["nrmse"][:2])


@pytest.mark.skipif(os.environ.get("REFLEX_EST_FULL") != "1", reason="set REFLEX_EST_FULL=1")
def test_imu_delay_3ms(tmp_path):
    d = ["sim.imu.delay_ms=3"]
    paper = run(tmp_path, "paper_d3", scen_sets=d, est_sets=["pairing.imu_delay_ms=3"],
                est_config=PAPER_PROFILE)
    bias = run(tmp_path, "bias_d3", scen_sets=d, est_sets=["pairing.imu_delay_ms=3"])
    show("paper EKF, delay 3 ms", paper)
    show("bias states, delay 3 ms", bias)
    for a in (0, 1):
        # The newest 3 ms are extrapolated with constant acceleration: worse than on time, but the
        # EKF stays well ahead of the baseline.
        assert paper["ekf"]["nrmse"][a] < 0.02
        assert paper["ekf"]["nrmse"][a] < 0.5 * paper["numeric"]["nrmse"][a]
