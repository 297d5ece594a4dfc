"""`reflex report`: figures from a log built here, and the IMU measurement model (eqs. 8-9) behind
the calibration figure on known answers."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from reflex_tools import paths, report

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


@pytest.fixture
def need_calib():
    """The IMU model is the C++ one (reflex-calib imu-model): skipped only where it is not built."""
    if not os.access(paths.service_exe("calib"), os.X_OK):
        pytest.skip(f"reflex-calib not built (missing in {paths.bin_dir()})")


def test_imu_model_known_answers(need_calib):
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


def _static_log(path, n=20, pose=(0.01, -0.02, 0.3), f_meas=(0.0, 1.0, 9.0)):
    """A log of n samples of the platform at rest at `pose` (truth) with IMU samples f_meas."""
    import lcm

    t = paths.ensure_types()
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(n):
        u = 1000 * (k + 1)
        tr = t.truth_t(); tr.utime = u; tr.seq = k; tr.x_E = list(pose)
        im = t.imu_t(); im.utime = u; im.seq = k; im.f_S_mps2 = list(f_meas)
        log.write_event(u, paths.CH_TRUTH, tr.encode())
        log.write_event(u, paths.CH_IMU, im.encode())
    log.close()


def test_report_models_the_imu_with_the_cpp_model(need_calib, tmp_path):
    """Known answer: at rest the modelled specific force is -g rotated into S, whatever the pose's
    phi and the sensor's offset; g is the robot file's (here 9.7 m/s², not the 9.81 of the bench),
    the rotation its mounting (10 deg about x): [0, 9.7 sin 10 deg, 9.7 cos 10 deg], no rate."""
    log = tmp_path / "rest.lcmlog"
    _static_log(log)
    doc = yaml.safe_load(report.ASSUMED_ROBOT.read_text())
    doc["imu"] = {"position_m": [0.02, 0.01, -0.097], "euler_xyz_deg": [10.0, 0.0, 0.0]}
    doc["dynamics"]["gravity_mps2"] = [0.0, 0.0, -9.7]
    robot = tmp_path / "robot.yaml"
    robot.write_text(yaml.safe_dump(doc))
    utime, f, w = report.modelled_imu(log, robot)
    assert list(utime) == [1000 * (k + 1) for k in range(20)]
    s, c = math.sin(math.radians(10)), math.cos(math.radians(10))
    assert np.allclose(f, [0.0, 9.7 * s, 9.7 * c], rtol=0, atol=1e-12)
    assert np.allclose(w, 0.0, rtol=0, atol=1e-15)
    # the calibration figure draws exactly these signals beside the measured ones
    png = report.fig_calib(str(log), str(robot), None, tmp_path)
    assert png.read_bytes()[:4] == b"\x89PNG"
    # a log without the simulator's states is refused, naming the channel
    with pytest.raises(report.InputError, match="REFLEX_TRUTH"):
        report.modelled_imu(_no_truth(tmp_path), robot)


def _no_truth(tmp_path):
    import lcm

    t = paths.ensure_types()
    p = tmp_path / "imu_only.lcmlog"
    log = lcm.EventLog(str(p), "w", overwrite=True)
    im = t.imu_t(); im.utime = 1000
    log.write_event(1000, paths.CH_IMU, im.encode())
    log.close()
    return p
