"""`reflex report`: figures from a log built here, and the IMU measurement model (eqs. 8-9) behind
the calibration figure on known answers."""
import math
import subprocess
import sys

import numpy as np
import pytest

from reflex_tools import report

import synth  # tests/tools/synth.py: logs with known answers


def test_report_writes_figures(tmp_path):
    log = tmp_path / "step.lcmlog"
    synth.write_step_log(str(log))
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "report", str(log), "--out", str(tmp_path / "rep")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    for f in ("accel.png", "forces.png", "report_summary.json"):
        p = tmp_path / "rep" / f
        assert p.exists() and p.stat().st_size > 1000, f
    assert b"\x89PNG" == (tmp_path / "rep" / "forces.png").read_bytes()[:4]
    assert "direct_ekf" in r.stdout


def test_imu_model_known_answers():
    # at rest, sensor aligned with E: the accelerometer sees +g up (specific force), no rate
    x = np.zeros((1, 3)); xd = np.zeros((1, 3)); xdd = np.zeros((1, 3))
    f, w = report.imu_model(x, xd, xdd, [0, 0, 0], [0, 0, 0])
    assert f[0] == pytest.approx([0, 0, 9.81]) and w[0] == pytest.approx([0, 0, 0])
    # spinning at omega about z with the sensor at r = 0.1 m on E's x axis: centripetal -omega^2 r
    om = 2.0
    f, w = report.imu_model(x, np.array([[0, 0, om]]), xdd, [0.1, 0, 0], [0, 0, 0])
    assert f[0] == pytest.approx([-om ** 2 * 0.1, 0, 9.81]) and w[0] == pytest.approx([0, 0, om])
    # angular acceleration alpha: tangential alpha r along E's y
    f, _ = report.imu_model(x, xd, np.array([[0, 0, 3.0]]), [0.1, 0, 0], [0, 0, 0])
    assert f[0] == pytest.approx([0, 0.3, 9.81])
    # sensor yawed by 90 deg about z: world x acceleration appears on -y of S
    f, _ = report.imu_model(x, xd, np.array([[1.0, 0, 0]]), [0, 0, 0], [0, 0, 90])
    assert f[0] == pytest.approx([0, -1.0, 9.81], abs=1e-12)
    # platform turned by phi: world y acceleration on E's x when phi = 90 deg
    f, _ = report.imu_model(np.array([[0, 0, math.pi / 2]]), xd, np.array([[0, 2.0, 0]]), [0, 0, 0], [0, 0, 0])
    assert f[0] == pytest.approx([2.0, 0, 9.81], abs=1e-12)
