"""Estimator acceptance on logs the sim produced (issue 4): the whole pipeline runs the
contact_free_rectangle scenario in lockstep (reflex scenario run, private network namespace),
and the project's analysis code (reflex_tools.analysis.nrmse_snr, logread) computes, from the
recorded log alone, NRMSE = RMSE / range(true) and SNR = 10 log10(sum y^2 / sum (y - yhat)^2) of
the EKF and the numerical baseline against the ground truth.

Asserted: the paper's EKF (config/estimator.yaml) NRMSE < 0.012 and SNR >= 25 dB for x and y;
the baseline far worse; bias states (config/estimator_bias.yaml) not worse than off on the
default seed and better than off on a seed whose drawn accelerometer bias hurts the paper's
filter. REFLEX_EST_FULL=1 adds the IMU-delay runs (sim.imu.delay_ms = 3).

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
BIAS_PROFILE = REPO / "config" / "estimator_bias.yaml"
# Scenario name or path (default: the shipped contact_free_rectangle).
SCENARIO = os.environ.get("REFLEX_EST_SCENARIO", "contact_free_rectangle")

pytestmark = pytest.mark.skipif(
    any(not os.access(BIN / f"reflex-{s}", os.X_OK) for s in SERVICES),
    reason=f"service executables missing in {BIN}")


def bias_profile_sets() -> list[str]:
    """The bias profile as --set overrides (the scenario runner passes sets, not files)."""
    import yaml

    ekf = yaml.safe_load(BIAS_PROFILE.read_text())["ekf"]
    out = []
    for k, v in ekf.items():
        val = "[" + ",".join(repr(float(x)) for x in v) + "]" if isinstance(v, list) else str(v).lower()
        out.append(f"ekf.{k}={val}")
    return out


def run(tmp: Path, name: str, scen_sets=(), est_sets=()) -> dict:
    out = tmp / name
    cmd = [sys.executable, "-m", "reflex_tools.cli", "scenario", "run", SCENARIO,
           "--out", str(out)]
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
    from reflex_tools.analysis import nrmse_snr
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


def test_paper_ekf_meets_fig4_and_bias_states(tmp_path):
    paper = run(tmp_path, "paper")
    show("paper EKF, seed 1", paper)
    for a in (0, 1):
        assert paper["ekf"]["nrmse"][a] < 0.012
        assert paper["ekf"]["snr_db"][a] >= 25.0
        assert paper["numeric"]["nrmse"][a] > 3 * paper["ekf"]["nrmse"][a]
        assert paper["numeric"]["snr_db"][a] < paper["ekf"]["snr_db"][a] - 10
    assert paper["ekf"]["nrmse"][2] is not None  # phi reported

    bias = run(tmp_path, "bias", est_sets=bias_profile_sets())
    show("bias states, seed 1", bias)
    # seed 3 draws an accelerometer bias that costs the paper's filter its margin in y
    paper3 = run(tmp_path, "paper3", scen_sets=["seed=3"])
    bias3 = run(tmp_path, "bias3", scen_sets=["seed=3"], est_sets=bias_profile_sets())
    show("paper EKF, seed 3", paper3)
    show("bias states, seed 3", bias3)
    for a in (0, 1):
        assert bias["ekf"]["nrmse"][a] <= 1.05 * paper["ekf"]["nrmse"][a]
        assert bias3["ekf"]["nrmse"][a] <= 1.05 * paper3["ekf"]["nrmse"][a]
        assert bias3["ekf"]["nrmse"][a] < 0.012
    assert max(bias3["ekf"]["nrmse"][:2]) < 0.5 * max(paper3["ekf"]["nrmse"][:2])


@pytest.mark.skipif(os.environ.get("REFLEX_EST_FULL") != "1", reason="set REFLEX_EST_FULL=1")
def test_imu_delay_3ms(tmp_path):
    d = ["sim.imu.delay_ms=3"]
    paper = run(tmp_path, "paper_d3", scen_sets=d, est_sets=["pairing.imu_delay_ms=3"])
    bias = run(tmp_path, "bias_d3", scen_sets=d,
               est_sets=["pairing.imu_delay_ms=3"] + bias_profile_sets())
    show("paper EKF, delay 3 ms", paper)
    show("bias states, delay 3 ms", bias)
    for a in (0, 1):
        # The newest 3 ms are extrapolated with constant acceleration: worse than on time, but the
        # EKF stays well ahead of the baseline.
        assert paper["ekf"]["nrmse"][a] < 0.02
        assert paper["ekf"]["nrmse"][a] < 0.5 * paper["numeric"]["nrmse"][a]
