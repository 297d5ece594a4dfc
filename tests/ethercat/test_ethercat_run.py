"""The emulated run's IMU delay hand-over (reflex_tools.ethercat_run): the world's
sim.imu.delay_ms goes to the bridge as hardware.imu.delay_ms, and the emulator refuses a run where
what the bridge is told differs from the world it resolved (no namespace needed)."""
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
from reflex_tools import ethercat_run, paths  # noqa: E402

SCEN = REPO / "config" / "scenarios" / "platform_collision.yaml"
HW = REPO / "config" / "hardware" / "imes_bench.yaml"


def test_world_delay_from_profile_and_sets():
    assert ethercat_run.world_imu_delay_ms(SCEN) == 0
    assert ethercat_run.world_imu_delay_ms(SCEN, ["sim.profile=bench"]) == ethercat_run.BENCH_PROFILE_IMU_DELAY_MS
    assert ethercat_run.world_imu_delay_ms(SCEN, ["sim.profile=bench", "sim.imu.delay_ms=4"]) == 4
    assert ethercat_run.world_imu_delay_ms(SCEN, ["sim.imu.delay_ms=2"]) == 2
    args = ethercat_run.bridge_args(str(HW), 3)
    assert args[-2:] == ["--set", "hardware.imu.delay_ms=3"]


def _emu(*extra):
    exe = paths.service_exe("ethercat-emu")
    if not exe.exists():
        pytest.skip(f"{exe} not built")
    return subprocess.run([str(exe), "--config", str(HW), "--interface", "ecs0", "--scenario", str(SCEN), *extra],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("told,sets", [(0, ["sim.profile=bench"]), (3, [])])
def test_emulator_refuses_a_delay_the_world_does_not_have(told, sets):
    extra = ["--imu-delay-ms", str(told)]
    for s in sets:
        extra += ["--set", s]
    r = _emu(*extra)
    assert r.returncode == 2, (r.returncode, r.stderr)
    world = 3 if sets else 0
    assert f"--imu-delay-ms {told} (the bridge's imu.delay_ms) differs from the world's sim.imu.delay_ms {world}" \
        in r.stderr, r.stderr


def test_emulator_refuses_nan_joints_with_the_reason():
    r = _emu("--set", "sim.faults.nan_joints_s=[0.3]")
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "sim.faults.nan_joints_s: a NaN current cannot come over the bus" in r.stderr, r.stderr
