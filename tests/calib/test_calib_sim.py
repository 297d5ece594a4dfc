"""reflex-calib acceptance on logs the sim produced (issue 7). Every log is recorded once per
session through the real pipeline (reflex scenario run: lockstep, private network namespace,
detector thresholds 1e9 so that no false positive stops the robot), then reflex-calib runs on it
as a user would.

Logs (20 s of sample time each):
  rect1   contact_free_rectangle, 6 laps, true IMU 1 mounting (scenario default)
  rect2   the same with IMU 2: [75, 54, -97] mm, [2.2, 3.1, 2.8] deg
  exid    excitation_ident (config/scenarios/excitation_ident.yaml)
Short (4 s) contact_free_rectangle runs with the services given a robot file of ours
(`reflex scenario run --robot FILE`: the estimator and the detector assume it):
  rt_cal  calibrated IMU mounting, true dynamics      -> EKF figures, direct_ekf residual (true)
  rt_nom  nominal mounting [0, 0, -0.1] m, 0 deg      -> EKF figures
  rt_id   calibrated mounting, identified dynamics    -> direct_ekf residual (identified)

Asserted (issue 7's acceptance) where the sim lets it hold. Active viscous friction, which 20 s do
not determine (1 sigma of the order of the values), is asserted with issue 13's rule instead of
issue 7's 10 %: within 3 sigma of the truth (also on an RK4 recording, exid_rk4). theta4 is not
identifiable from torques (calib/include/reflex/calib/dyn_ident.h): it is held at the robot
file's value and theta1..3, 5 plus the base parameters are asserted. (IMU 2's position was off by
-1.6 mm in y while the sim's IMU read the acceleration at the instant of each torque update; it
samples the window mean now, see docs/design.md.)

Needs the four services and reflex-calib in $REFLEX_BIN (default build/bin); skipped otherwise.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("REFLEX_BIN", REPO / "build" / "bin"))
CALIB = Path(os.environ.get("REFLEX_CALIB", BIN / "reflex-calib"))
SERVICES = ("bridge", "estimator", "detector", "safety")
NOMINAL_ROBOT = REPO / "config" / "robots" / "imes_bench.yaml"
TRUE_ROBOT = REPO / "config" / "robots" / "imes_bench_sim.yaml"

IMU1 = ([-0.005, 0.001], [2.8, -5.2, 2.3])
IMU2 = ([0.075, 0.054], [2.2, 3.1, 2.8])
RECT20 = ["duration_s=20", "trajectory.laps=6"]

pytestmark = pytest.mark.skipif(
    any(not os.access(BIN / f"reflex-{s}", os.X_OK) for s in SERVICES)
    or not os.access(CALIB, os.X_OK),
    reason=f"service executables or reflex-calib missing in {BIN}")


# ---------------------------------------------------------------------------------------------
# recording


@pytest.fixture(scope="session")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("calib_sim")


@pytest.fixture(scope="session")
def detector_off(work) -> Path:
    """config/detector.yaml with every threshold 1e9: contact-free runs must not stop on a false
    positive (the residual figures come from peak |estimate|, not from detections)."""
    text = (REPO / "config" / "detector.yaml").read_text()
    head, sep, rest = text.partition("\nthresholds:")
    assert sep, "config/detector.yaml has no thresholds: key"
    lines = rest.split("\n")
    out = [lines[0]]
    i = 1
    while i < len(lines) and lines[i].startswith("  "):
        out.append(re.sub(r"\[.*\]", "[1e9, 1e9, 1e9]", lines[i]))
        i += 1
    path = work / "detector_off.yaml"
    path.write_text(head + sep + "\n".join(out + lines[i:]))
    return path


def record(work: Path, name: str, scenario: str, sets=(), detector_config=None,
           robot: Path | None = None) -> Path:
    out = work / name
    cmd = [sys.executable, "-m", "reflex_tools.cli", "scenario", "run", scenario, "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    if detector_config:
        cmd += ["--detector-config", str(detector_config)]
    if robot:
        cmd += ["--robot", str(robot)]
    env = dict(os.environ, REFLEX_BIN=str(BIN))
    p = subprocess.run(cmd, cwd=REPO, env=env, timeout=300, capture_output=True, text=True)
    log = out / "run.lcmlog"
    assert log.exists(), f"no log from {' '.join(cmd)}:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
    summary = json.loads((out / "summary.json").read_text())
    reaction = summary.get("reaction") or {}
    assert not reaction.get("triggered"), \
        f"{name}: the robot reacted in a contact-free run: {reaction}"
    return out


def summary_of(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


@pytest.fixture(scope="session")
def rect1(work, detector_off) -> Path:
    return record(work, "rect1", "contact_free_rectangle", RECT20, detector_off)


@pytest.fixture(scope="session")
def rect2(work, detector_off) -> Path:
    sets = RECT20 + ["sim.imu.position_m=[0.075,0.054,-0.097]", "sim.imu.euler_xyz_deg=[2.2,3.1,2.8]"]
    return record(work, "rect2", "contact_free_rectangle", sets, detector_off)


@pytest.fixture(scope="session")
def exid(work, detector_off) -> Path:
    return record(work, "exid", str(REPO / "config" / "scenarios" / "excitation_ident.yaml"),
                  (), detector_off)


def calib(*args) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    p = subprocess.run([str(CALIB), *map(str, args)], capture_output=True, text=True, timeout=120)
    return p, time.monotonic() - t0


def imu_fit(run_dir: Path, work: Path, name: str) -> tuple[dict, float, str]:
    out = work / f"{name}.yaml"
    p, wall = calib("imu", "--log", run_dir / "run.lcmlog", "--robot", NOMINAL_ROBOT, "--out", out,
                    "--bias", "--quiet")
    assert p.returncode == 0, p.stderr
    return yaml.safe_load(out.read_text())["imu"], wall, p.stdout


# ---------------------------------------------------------------------------------------------
# IMU mounting


def check_mounting(fit: dict, truth) -> tuple[list, list]:
    dp_mm = [1e3 * (fit["position_m"][k] - truth[0][k]) for k in range(2)]
    de_deg = [fit["euler_xyz_deg"][k] - truth[1][k] for k in range(3)]
    return dp_mm, de_deg


def test_imu1_mounting_from_20s_rectangle(rect1, work):
    fit, wall, report = imu_fit(rect1, work, "imu1")
    dp, de = check_mounting(fit, IMU1)
    print(f"IMU 1: position error {dp} mm, angle error {de} deg, wall {wall:.2f} s\n{report}")
    assert max(map(abs, dp)) < 1.0
    assert max(map(abs, de)) < 0.1
    assert wall < 10.0


def test_imu2_angles_from_20s_rectangle(rect2, work):
    fit, wall, report = imu_fit(rect2, work, "imu2")
    dp, de = check_mounting(fit, IMU2)
    print(f"IMU 2: position error {dp} mm, angle error {de} deg, wall {wall:.2f} s\n{report}")
    assert max(map(abs, de)) < 0.1
    assert wall < 10.0
    # Position: must converge near the truth from the nominal mounting (75 mm away).
    assert max(map(abs, dp)) < 3.0


def test_imu2_position_within_1mm(rect2, work):
    fit, _, _ = imu_fit(rect2, work, "imu2b")
    dp, _ = check_mounting(fit, IMU2)
    assert max(map(abs, dp)) < 1.0, f"IMU 2 position error {dp} mm"


# ---------------------------------------------------------------------------------------------
# dynamics


def true_dynamics() -> tuple[list, list]:
    """theta from the sim robot's mass properties (core::minimal_inertial, mean l1) and its
    friction, as reflex-calib's loader derives them for a robot file without `inertial`."""
    r = yaml.safe_load(TRUE_ROBOT.read_text())
    m, c = r["mass"], r["com"]
    l1 = sum(ch["l1_m"] for ch in r["chains"]) / 3.0
    th2 = m["I2_kgm2"] + m["m2_kg"] * c["s2_m"] ** 2
    theta = [m["I1_kgm2"] + m["m1_kg"] * c["s1_m"] ** 2 + m["m2_kg"] * l1 ** 2 + th2, th2,
             m["m2_kg"] * l1 * c["s2_m"], m["mP_kg"], m["IP_kgm2"]]
    return theta, r["dynamics"]["friction"]


def identify(exid: Path, out: Path, *flags) -> tuple[dict, str]:
    p, _ = calib("dynamics", "--log", exid / "run.lcmlog", "--robot", NOMINAL_ROBOT, "--out", out,
                 *flags, "--quiet")
    assert p.returncode == 0, p.stderr
    return yaml.safe_load(out.read_text())["dynamics"], p.stdout


@pytest.fixture(scope="session")
def identified(exid, work) -> tuple[dict, str]:
    # The bridge logs the torque command it then holds over the next 1 ms sample (zero-order
    # hold): its timing is estimated from the log (test_dynamics_torque_hold checks it).
    return identify(exid, work / "dyn.yaml", "--torque-hold", "auto")


def test_dynamics_validation_nrmse(identified):
    dyn, report = identified
    print(report)
    m = re.search(r"validation NRMSE \(mean\) ([0-9.eE+-]+)", report)
    assert m, report
    per_joint = [float(v) for v in re.findall(r"joint \d\s+[0-9.]+\s+([0-9.]+)", report)]
    assert len(per_joint) == 3
    assert max(per_joint) <= 0.03


def test_dynamics_coulomb_active_within_10pct(identified):
    dyn, _ = identified
    _, fr = true_dynamics()
    for i in range(3):
        assert dyn["friction"][i][2] == pytest.approx(fr[i][2], rel=0.10)


def base_parameters(theta: list) -> list:
    """What motor torques determine (calib/include/reflex/calib/dyn_ident.h): theta4 (platform
    mass) trades against mass at the three link-2 tips, theta + a (l1^2 + l2^2, l2^2, l1 l2, -3,
    -3 r^2) giving the same torques; the invariants are theta_j + theta4 v_j / 3 for j = 1, 2, 3, 5."""
    r = yaml.safe_load(TRUE_ROBOT.read_text())
    l1 = sum(ch["l1_m"] for ch in r["chains"]) / 3.0
    l2 = sum(ch["l2_m"] for ch in r["chains"]) / 3.0
    rp = r["platform"]["joint_radius_m"]
    t1, t2, t3, t4, t5 = theta
    return [t1 + t4 * (l1 ** 2 + l2 ** 2) / 3.0, t2 + t4 * l2 ** 2 / 3.0, t3 + t4 * l1 * l2 / 3.0,
            t5 - t4 * rp ** 2]


def test_dynamics_base_parameters_within_2pct(identified):
    """Independent of the theta4 reflex-calib holds: the identifiable combinations."""
    dyn, _ = identified
    theta, _ = true_dynamics()
    err = [e / t - 1.0 for e, t in zip(base_parameters(dyn["inertial"]), base_parameters(theta))]
    print(f"base parameter relative errors {err}")
    assert max(map(abs, err)) <= 0.02, f"base parameter relative errors {err}"


def test_dynamics_inertial_within_2pct(identified):
    """theta4 is held at the robot file's value (imes_bench.yaml has the sim's platform mass, as
    if weighed); theta1, 2, 3, 5 are identified from the excitation log."""
    dyn, _ = identified
    theta, _ = true_dynamics()
    nominal = yaml.safe_load(NOMINAL_ROBOT.read_text())["dynamics"]["inertial"]
    assert dyn["inertial"][3] == pytest.approx(nominal[3], rel=1e-9)
    err = [dyn["inertial"][k] / theta[k] - 1.0 for k in range(5)]
    print(f"theta relative errors {err}")
    assert max(map(abs, err)) <= 0.02, f"theta relative errors {err}"


def test_dynamics_torque_hold(identified):
    """The torque timing the log gives matches the sim's discretisation: with S substeps per sample
    and tau_k held over [t_k, t_k+1], the second difference of the pose sampled at t_k weights the
    substep accelerations triangularly around t_k, so tau_k enters with (S + 1) / 2S and
    tau_(k-1) with (S - 1) / 2S: the shift is (S - 1) / 2S (0.375 at S = 4; 0.5 as S -> inf)."""
    _, report = identified
    m = re.search(r"torque hold ([0-9.]+) samples \(estimated", report)
    assert m, report
    S = yaml.safe_load((REPO / "config" / "scenarios" / "excitation_ident.yaml").read_text())["sim"]["substeps"]
    expected = (S - 1) / (2 * S)
    print(f"torque hold estimated {m.group(1)} samples, expected {expected} (S = {S})")
    assert float(m.group(1)) == pytest.approx(expected, abs=0.02)


def friction_errors(dyn, kinds):
    _, fr = true_dynamics()
    bad = []
    for i in range(3):
        for k in kinds:
            t = fr[i][k]
            e = dyn["friction"][i][k]
            if (t == 0 and abs(e) > 0.005) or (t != 0 and abs(e / t - 1) > 0.10):
                bad.append((i, k, t, e))
    return bad


def test_dynamics_friction_within_10pct_but_active_viscous(identified):
    """Coulomb (active, passive) and passive viscous friction: within 10 % (true zeros: < 0.005)."""
    dyn, _ = identified
    bad = friction_errors(dyn, (1, 2, 3))
    assert not bad, f"(chain, index, true, identified): {bad}"


def test_dynamics_active_viscous_within_3_sigma(identified):
    """Active viscous friction is not determined by 20 s of this sim's excitation (issue 7 asked
    for 10 %; the Euler sim's own discretisation and soft loop closures move chains 2 and 3 by
    -0.0007 / -0.0005 Nm s/rad even from ground truth, test_dynamics_from_truth, and the torque
    and encoder noise give 1 sigma of the order of the values themselves). Issue 13's rule for
    such a parameter: reported with its standard deviation (reflex-calib's report) and accepted
    within 3 sigma of the truth."""
    dyn, report = identified
    rows = viscous_z(dyn, report)
    print("active viscous (chain, true, identified, std, z):", rows)
    assert all(abs(z) <= 3.0 for *_, z in rows), rows


@pytest.fixture(scope="session")
def exid_rk4(work, detector_off) -> Path:
    """The identification excitation simulated with MuJoCo's RK4 (sim.integrator: rk4)."""
    return record(work, "exid_rk4", str(REPO / "config" / "scenarios" / "excitation_ident.yaml"),
                  ("sim.integrator=rk4",), detector_off)


def param_std(report: str, name: str) -> float:
    """1-sigma of a parameter from reflex-calib's report table (value, std, rel std)."""
    m = re.search(rf"^\s*{re.escape(name)}\s+\S+\s+([0-9.eE+-]+)", report, re.M)
    assert m, f"no {name} in the report:\n{report}"
    return float(m.group(1))


def viscous_z(dyn, report) -> list:
    """(chain, true, identified, std, z) of the active viscous friction, z in the report's sigma."""
    _, fr = true_dynamics()
    rows = []
    for i in range(3):
        sd = param_std(report, f"chain{i + 1}.viscous_active")
        rows.append((i, fr[i][0], dyn["friction"][i][0], sd, (dyn["friction"][i][0] - fr[i][0]) / sd))
    return rows


def test_dynamics_active_viscous_rk4_within_3_sigma(exid_rk4, work):
    """Issue 13 item 6: the same identification on a recording simulated with MuJoCo's RK4. RK4
    does not remove the sim's own apparent active viscous friction (from truth: chain 1 +0.0002,
    chains 2, 3 -0.0007 / -0.0004 Nm s/rad against Euler's -0.0004 / -0.0007 / -0.0005: what is
    left is not the integrator, see docs/bench-profile.md "RK4"); identified from the encoders and
    torques each chain lies within 3 sigma of the truth (the issue's rule for a parameter the data
    do not determine)."""
    truth_dyn, _ = identify(exid_rk4, work / "dyn_rk4_truth.yaml", "--signals", "truth")
    _, fr = true_dynamics()
    print("RK4 active viscous from truth:", [truth_dyn["friction"][i][0] for i in range(3)],
          "true:", [fr[i][0] for i in range(3)])
    dyn, report = identify(exid_rk4, work / "dyn_rk4.yaml", "--torque-hold", "auto")
    rows = viscous_z(dyn, report)
    print("RK4 active viscous (chain, true, identified, std, z):", rows)
    assert all(abs(z) <= 3.0 for *_, z in rows), rows


@pytest.fixture(scope="session")
def identified_truth(exid, work) -> tuple[dict, str]:
    return identify(exid, work / "dyn_truth.yaml", "--signals", "truth")


def test_dynamics_from_truth(identified_truth):
    """The model's own floor on the sim: identified from REFLEX_TRUTH (state at t_k and the torque
    applied from t_k, no filter, no timing). Inertial parameters within 0.1 % and passive friction
    within 2 % (measured 0.04 % and 1.0 %: the core model with each chain's own th1, th3 matches
    the simulated bodies; sharing them had cost passive viscous friction 2-6 %). The active
    viscous values are printed: the sim's Euler steps leave an apparent -0.0004 / -0.0007 /
    -0.0005 Nm s/rad there at 4 substeps (-0.0001 / -0.00015 / -0.0001 at 20), which bounds what any
    identification from this sim's logs can reach."""
    dyn, report = identified_truth
    theta, fr = true_dynamics()
    err = [dyn["inertial"][k] / theta[k] - 1.0 for k in (0, 1, 2, 4)]
    print(f"theta relative errors from truth {err}")
    assert max(map(abs, err)) <= 1e-3, report
    rmse = [float(v) for v in re.findall(r"joint \d\s+[0-9.]+\s+[0-9.]+\s+([0-9.]+)", report)]
    assert len(rmse) == 3 and max(rmse) < 0.003, report
    bad = [(i, k, fr[i][k], dyn["friction"][i][k]) for i in range(3) for k in (1, 2, 3)
           if abs(dyn["friction"][i][k] - fr[i][k]) > (0.02 * fr[i][k] if fr[i][k] else 0.001)]
    assert not bad, f"(chain, index, true, identified): {bad}"
    print("active viscous from truth:", [dyn["friction"][i][0] for i in range(3)],
          "true:", [fr[i][0] for i in range(3)])


def test_dynamics_active_viscous_small(identified):
    """Where 20 s cannot resolve it, active viscous friction still stays physical and small:
    its torque at 1 rad/s is below 0.01 Nm (the true values are 0.0008-0.0017)."""
    dyn, _ = identified
    for i in range(3):
        assert 0.0 <= dyn["friction"][i][0] < 0.01


# ---------------------------------------------------------------------------------------------
# round trip and direct-method residual


def robot_file(work: Path, name: str, imu: dict | None = None, dynamics: dict | None = None) -> Path:
    r = yaml.safe_load(NOMINAL_ROBOT.read_text())
    if imu is not None:
        r["imu"] = {"position_m": list(imu["position_m"]), "euler_xyz_deg": list(imu["euler_xyz_deg"])}
    if dynamics is not None:
        r["dynamics"].update(dynamics)
    path = work / f"robot_{name}.yaml"
    path.write_text(yaml.safe_dump(r, default_flow_style=None, sort_keys=False))
    return path


def run_with_robot(work, detector_off, name, robot: Path) -> dict:
    d = record(work, name, "contact_free_rectangle", (), detector_off, robot)
    s = summary_of(d)
    est = s["run"]["commands"]["estimator"]
    assert "--robot" in est and est[est.index("--robot") + 1] == str(d / "config" / "robot.yaml")
    assert (d / "config" / "robot.yaml").read_text() == robot.read_text()
    return s


@pytest.fixture(scope="session")
def imu1_fit(rect1, work) -> dict:
    return imu_fit(rect1, work, "imu1_rt")[0]


@pytest.fixture(scope="session")
def rt_cal(work, detector_off, imu1_fit) -> dict:
    return run_with_robot(work, detector_off, "rt_cal", robot_file(work, "cal", imu=imu1_fit))


@pytest.fixture(scope="session")
def rt_nom(work, detector_off) -> dict:
    nominal = {"position_m": [0.0, 0.0, -0.1], "euler_xyz_deg": [0.0, 0.0, 0.0]}
    return run_with_robot(work, detector_off, "rt_nom", robot_file(work, "nom", imu=nominal))


@pytest.fixture(scope="session")
def rt_id(work, detector_off, imu1_fit, identified) -> dict:
    dyn, _ = identified
    robot = robot_file(work, "id", imu=imu1_fit,
                       dynamics={"inertial": dyn["inertial"], "friction": dyn["friction"]})
    return run_with_robot(work, detector_off, "rt_id", robot)


def test_round_trip_calibrated_vs_nominal_mounting(rt_cal, rt_nom):
    cal, nom = rt_cal["estimation"]["ekf"], rt_nom["estimation"]["ekf"]
    print(f"EKF calibrated: NRMSE {cal['nrmse']} SNR {cal['snr_db']} dB\n"
          f"EKF nominal:    NRMSE {nom['nrmse']} SNR {nom['snr_db']} dB")
    for a in (0, 1):  # the estimator issue's figures: NRMSE < 0.012, SNR >= 25 dB in x and y
        assert cal["nrmse"][a] < 0.012
        assert cal["snr_db"][a] >= 25.0
        # nominal measurably worse
        assert nom["nrmse"][a] > 1.5 * cal["nrmse"][a]
        assert nom["snr_db"][a] < cal["snr_db"][a] - 3.0


def test_direct_residual_identified_vs_true(rt_cal, rt_id):
    true_peak = rt_cal["methods"]["direct_ekf"]["peak_abs_estimate"]
    id_peak = rt_id["methods"]["direct_ekf"]["peak_abs_estimate"]
    ratio = [i / t for i, t in zip(id_peak, true_peak)]
    print(f"direct_ekf peak |estimate| true {true_peak}, identified {id_peak}, ratio {ratio}")
    assert max(ratio) <= 1.2


def test_excitation_recording_with_shipped_config(work):
    """An identification recording as a user makes it: excitation_ident with
    config/detector_excitation.yaml (thresholds for that trajectory) runs to its end without a
    reaction on a seed the thresholds were not derived from. With config/detector.yaml (the
    rectangle's) direct_ekf's phi residual exceeds 0.678 Nm and the robot retracts at 1.77 s."""
    run = record(work, "exid_shipped", str(REPO / "config" / "scenarios" / "excitation_ident.yaml"),
                 ("seed=4",), REPO / "config" / "detector_excitation.yaml")
    s = summary_of(run)
    assert s["duration_s"] >= 19.9
    for m, v in s["methods"].items():
        assert v["false_positives"] == 0, (m, v)
