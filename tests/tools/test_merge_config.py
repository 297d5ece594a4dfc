"""`reflex config merge BASE RESULT... --out NEW`: a complete robot file with the calibration's keys
put in; every other key kept in BASE's order; a key BASE lacks refused with file and key."""
from __future__ import annotations

from pathlib import Path

import yaml

from reflex_tools.config_merge import MergeError, merge
from tools_helpers import reflex

REPO = Path(__file__).resolve().parents[2]
BASE = REPO / "config" / "robots" / "imes_bench.yaml"

# as reflex-calib writes them (services/config/src/robot_yaml.cpp: dynamics_yaml, imu_yaml)
DYN = """# reflex-calib dynamics --log x.lcmlog
dynamics:
  inertial: [0.61, 0.0971, 0.1362, 0.642, 0.00371]   # theta1..theta5
  friction:   # per chain [viscous active, viscous passive, coulomb active, coulomb passive]
    - [0.0017, 0.099, 0.57, 0.0]
    - [0.0008, 0.22, 0.64, 0.038]
    - [0.0011, 0.059, 0.59, 0.0]
"""
IMU = """# gyro bias [rad/s] 0 0 0 (not part of the robot file)
imu:
  position_m: [-0.0051, 0.0012, -0.0968]        # [m] (E)p_S
  euler_xyz_deg: [2.79, -5.21, 2.31]     # [deg] intrinsic x-y-z, S relative to E
"""


def leaves(d, prefix=""):
    """(dotted key, value) of every leaf, in the file's order."""
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += leaves(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def test_merge_keeps_every_key_and_changes_exactly_the_results(tmp_path):
    (tmp_path / "dyn.yaml").write_text(DYN)
    (tmp_path / "imu.yaml").write_text(IMU)
    new = tmp_path / "robot_new.yaml"
    r = reflex("config", "merge", BASE, tmp_path / "dyn.yaml", tmp_path / "imu.yaml", "--out", new)
    assert "4 value(s) changed" in r.stdout, r.stdout
    base, got = yaml.safe_load(BASE.read_text()), yaml.safe_load(new.read_text())
    res = dict(leaves(yaml.safe_load(DYN)) + leaves(yaml.safe_load(IMU)))
    assert set(res) == {"dynamics.inertial", "dynamics.friction", "imu.position_m", "imu.euler_xyz_deg"}
    lb, lg = leaves(base), leaves(got)
    assert [k for k, _ in lg] == [k for k, _ in lb]          # every key, in the base's order
    for (k, vb), (_, vg) in zip(lb, lg):
        assert vg == (res[k] if k in res else vb), k           # the result's values, the rest untouched
    assert list(got) == list(base)
    assert [k for k, v in lb if dict(lg)[k] != v] == ["dynamics.inertial", "dynamics.friction",
                                                      "imu.position_m", "imu.euler_xyz_deg"]
    assert not list(tmp_path.glob(".*tmp*"))                   # no temporary file left


def test_a_key_the_base_lacks_is_refused_with_file_and_key(tmp_path):
    bad = tmp_path / "typo.yaml"
    bad.write_text("dynamics:\n  inertail: [1, 2, 3, 4, 5]\n")
    new = tmp_path / "robot_new.yaml"
    r = reflex("config", "merge", BASE, bad, "--out", new, check=False)
    assert r.returncode == 2
    assert str(bad) in r.stderr and "'dynamics.inertail'" in r.stderr and "inertial" in r.stderr, r.stderr
    assert not new.exists()                                    # nothing written
    top = tmp_path / "top.yaml"
    top.write_text("imus: {position_m: [0, 0, 0]}\n")
    r = reflex("config", "merge", BASE, top, "--out", new, check=False)
    assert r.returncode == 2 and "'imus'" in r.stderr and not new.exists()


def test_merge_refuses_a_mapping_for_a_value():
    base = {"a": {"b": 1, "c": [1, 2]}, "d": 2}
    out, changed = merge(base, {"a": {"c": [3]}}, "r.yaml")
    assert out == {"a": {"b": 1, "c": [3]}, "d": 2} and changed == ["a.c"] and base["a"]["c"] == [1, 2]
    for bad in ({"d": {"x": 1}}, {"a": 5}):
        try:
            merge(base, bad, "r.yaml")
        except MergeError as e:
            assert "r.yaml" in str(e) and "expected" in str(e)
        else:
            raise AssertionError(f"{bad} was merged")


def test_merged_file_is_a_robot_file_the_services_read(tmp_path):
    """The strict C++ reader (reflex-model-check) takes the merged file: the same model checks pass."""
    import os
    import subprocess

    from reflex_tools.paths import service_exe

    exe = service_exe("model-check")
    if not os.access(exe, os.X_OK):
        import pytest
        pytest.skip(f"{exe} not built")
    (tmp_path / "dyn.yaml").write_text(DYN)
    (tmp_path / "imu.yaml").write_text(IMU)
    new = tmp_path / "robot_new.yaml"
    reflex("config", "merge", BASE, tmp_path / "dyn.yaml", tmp_path / "imu.yaml", "--out", new)
    r = subprocess.run([str(exe), "--robot", str(new)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "result: PASS" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
