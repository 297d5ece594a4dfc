"""Issue 5's acceptance on the simulated bench, through every process over LCM (lockstep, the
bench's sensor specs, thresholds 2x the contact-free peak): the full suite, then >= 60 s of
contact-free trajectories over 5 further seeds with the suite's thresholds."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
from reflex_tools import paths  # noqa: E402
from reflex_tools.paper import PAPER_T3 as PAPER_REDUCTION  # noqa: E402 (Table III [%])

CONTACT = ["platform_collision", "link1_collision", "link2_collision", "chain_clamping"]
FP_SEEDS = [2, 3, 4, 5, 6]


def reflex(*args, timeout=900, ok=(0,)):
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, env=env)
    assert r.returncode in ok, f"reflex {args} -> {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    missing = paths.have_services()
    if missing:
        pytest.skip(f"service executables missing in {paths.bin_dir()}: {missing}")
    out = tmp_path_factory.mktemp("suite")
    # exit 1: every run ended normally and some report check failed (judged by the tests below)
    reflex("scenario", "suite", "--out", out, "--no-figures", ok=(0, 1))
    return out


def summary(out, name):
    return json.loads((out / name / "summary.json").read_text())


@pytest.mark.parametrize("name", CONTACT)
def test_direct_ekf_detects_isolates_and_reacts(suite, name):
    s = summary(suite, name)
    assert s["contact"]["occurred"]
    d = s["methods"]["direct_ekf"]
    assert d["detected"], s["methods"]
    assert d["false_positives"] == 0
    mo = s["methods"]["mo_k135"]
    # faster than the MO with its own factor-2 threshold (or the MO does not detect at all),
    # and at least the paper's reduction
    if mo["detected"]:
        assert d["latency_ms"] < mo["latency_ms"]
        red = 100.0 * (mo["latency_ms"] - d["latency_ms"]) / mo["latency_ms"]
        assert red >= PAPER_REDUCTION[name]
    # the oracle (the true wrench at t_k against the same threshold) is the physical limit, up to
    # the simulated IMU's window: it averages over [t_k - T/2, t_k + T/2], so the estimate of
    # sample k may already hold a contact that the instantaneous true wrench shows at k + 1
    assert s["methods"]["oracle"]["detected"]
    assert d["latency_ms"] >= s["methods"]["oracle"]["latency_ms"] - 1.0 - 1e-9
    # reaction: the robot comes to rest and the stop stays latched (HOLD until reset)
    assert s["reaction"]["triggered"] and s["reaction"]["stopped_s"] is not None
    assert s["reaction"]["latched"]
    assert s["contact"]["peak_force_n"] > 0
    # isolation names the body ground truth names (collisions; the clamp touches two bodies)
    assert s["isolation"]["correct"], s["isolation"]
    # classification (collision vs clamping) drives the reaction: a clamp must be released
    assert s["isolation"]["class_correct"], s["isolation"]
    if name == "chain_clamping":
        assert s["reaction"]["final_mode"] == "RELEASE", s["reaction"]


def test_platform_collision_within_2ms(suite):
    s = summary(suite, "platform_collision")
    assert s["methods"]["direct_ekf"]["latency_ms"] <= 2.0


def test_no_false_positives_over_60s_five_seeds(suite, tmp_path):
    det_cfg = suite / "detector_thresholds.yaml"
    assert det_cfg.exists()
    total_s = 0.0
    for seed in FP_SEEDS:
        out = tmp_path / f"free_{seed}"
        reflex("scenario", "run", "contact_free_rectangle", "--out", out, "--seed", seed,
               "--set", "duration_s=12.4", "--set", "trajectory.laps=6", "--detector-config", det_cfg)
        s = json.loads((out / "summary.json").read_text())
        assert not s["contact"]["occurred"]
        assert s["methods"]["direct_ekf"]["false_positives"] == 0, (seed, s["methods"]["direct_ekf"])
        assert not s["reaction"]["triggered"], (seed, s["reaction"])
        total_s += s["duration_s"]
    assert total_s >= 60.0
