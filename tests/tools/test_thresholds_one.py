"""One threshold derivation (issue 17): `reflex-calib thresholds` (core::ThresholdAccumulator via
services/detector/threshold_logs.cpp) is the implementation; the suite's
analysis.derive_thresholds and the campaign's derive() call it. Same logs -> the same numbers,
exactly, from every entry point; the config it writes keeps every other key of the one it merges
into; `reflex-detector derive-thresholds` names where it went."""
import json
import subprocess

import numpy as np
import pytest
import yaml

import synth
from reflex_tools import analysis, campaign, paths


@pytest.fixture(scope="module")
def calib_exe():
    exe = paths.service_exe("calib")
    if not exe.exists():
        pytest.skip(f"reflex-calib not built ({exe})")
    return exe


METHODS = ("direct_ekf", "direct_numeric", "mo_k135")


def write_free_log(path, seed, n=800, t0_us=3_000_000):
    """A contact-free REFLEX_WRENCH log: noise per method and axis (seeded), a start-up of 1e3 N
    estimates in the first 0.2 s (must be skipped), one NaN sample (left out)."""
    import lcm

    t = paths.ensure_types()
    rng = np.random.default_rng(seed)
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(n):
        w = t.wrench_t()
        w.utime = t0_us + 1000 * k; w.seq = k; w.answers_seq = k; w.publish_mono_us = 0
        for j, m in enumerate(METHODS):
            e = t.wrench_entry_t()
            e.method = m
            e.wrench = [1e3, -1e3, 1e2] if k < 150 else list(rng.normal(0.0, 1.0 + j, 3))
            if k == 400:
                e.wrench = [float("nan")] * 3
            e.threshold = [1e9] * 3
            w.methods.append(e)
        w.n_methods = len(w.methods)
        log.write_event(w.utime, paths.CH_WRENCH, w.encode())
    log.close()


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("thr")
    out = []
    for seed in (1, 2):   # different noise: the maxima of the two logs differ per axis
        p = d / f"free{seed}.lcmlog"
        write_free_log(p, seed, t0_us=3_000_000 * seed)
        out.append(p)
    out.append(d / "step.lcmlog")   # and the step log with a known answer
    synth.write_step_log(str(out[-1]))
    return out


def tool(exe, logs, *extra):
    r = subprocess.run([str(exe), "thresholds", "--log", ",".join(map(str, logs)), *map(str, extra)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r


def test_every_entry_point_gives_the_same_thresholds(calib_exe, logs, tmp_path):
    js = tmp_path / "t.json"
    tool(calib_exe, logs, "--json", js, "--quiet")
    ref = json.loads(js.read_text())
    assert set(ref["methods"]) == set(METHODS)
    # each log's first 0.2 s of sample time skipped (800 + 800 + 1000 samples, 200 each)
    assert ref["used"] == 600 + 600 + 800 and ref["skipped"] == 3 * 200
    assert ref["non_finite"] == 2 * len(METHODS)
    one = [analysis.threshold_tool([p]) for p in logs]
    # the known answer: the step log's 50 N step x 2 (its maxima are above the noise logs')
    assert one[2]["methods"]["direct_ekf"]["thresholds"][0] == 100.0
    # the noise logs' maxima differ (else the combination below proves nothing), none is the start-up's
    a, b = (o["methods"]["mo_k135"]["max_abs"] for o in one[:2])
    assert a != b and max(a + b) < 100.0
    # 1. the suite's entry (analysis.derive_thresholds on all logs)
    suite = analysis.derive_thresholds([str(p) for p in logs], factor=2.0)
    assert suite == {m: v["thresholds"] for m, v in ref["methods"].items()}
    # 2. the campaign's: each run's max (what run_here stores) combined by derive()
    results = [{"run_id": f"r{i}", "threshold_max_abs": {m: v["max_abs"] for m, v in o["methods"].items()}}
               for i, o in enumerate(one)]
    camp = campaign.derive(results, 2.0, list(ref["methods"]))
    assert camp == suite
    # 3. the complete config written by --out: the same numbers (the file has 17 digits)
    cfg = tmp_path / "base.yaml"
    cfg.write_text("mo_gains_per_s: [135]\n")
    assert suite != {m: [2 * x for x in v["max_abs"]] for m, v in one[2]["methods"].items()}  # the noise counts
    out = tmp_path / "det.yaml"
    tool(calib_exe, logs, "--config", cfg, "--out", out, "--quiet")
    written = yaml.safe_load(out.read_text())["thresholds"]
    for m, v in suite.items():
        assert written[m] == [x if x > 1e-6 else 1e-6 for x in v], m
    # the old Python derivation (numpy, per method) on the same logs: the same maxima
    for p, o in zip(logs, one):
        lg = analysis.read_log(str(p))
        for m, ser in lg.methods.items():
            keep = (ser.utime - ser.utime[0] >= 0.2e6) & np.all(np.isfinite(ser.wrench), axis=1)
            assert keep.sum() == o["methods"][m]["samples"]
            assert list(np.max(np.abs(ser.wrench[keep]), axis=0)) == o["methods"][m]["max_abs"], m


def test_the_written_config_keeps_every_other_key(calib_exe, logs, tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text("mo_gains_per_s: [135]\nprimary_method: mo_k135\ncoulomb_smoothing_radps: 0.05\n"
                    "isolation_delay_s: 0.004\nupstream_stop_window_s: 0.25\n"
                    "isolation: {noise_fraction: 0.3}\nclassification: {speed_weight: 2.5}\n"
                    "window: {max_seq_jump: 500}\n")
    out = tmp_path / "det.yaml"
    tool(calib_exe, logs, "--config", base, "--out", out, "--quiet")
    doc = yaml.safe_load(out.read_text())
    assert doc["mo_gains_per_s"] == [135.0] and doc["primary_method"] == "mo_k135"
    assert doc["coulomb_smoothing_radps"] == 0.05 and doc["isolation_delay_s"] == 0.004
    assert doc["upstream_stop_window_s"] == 0.25 and doc["isolation"]["noise_fraction"] == 0.3
    assert doc["classification"]["speed_weight"] == 2.5 and doc["window"]["max_seq_jump"] == 500
    assert set(doc["thresholds"]) == {"direct_ekf", "direct_numeric", "mo_k135"}
    # the shipped config as the default base: its tuned keys survive (Coulomb 0.03, not the struct's 0)
    out2 = tmp_path / "det2.yaml"
    r = subprocess.run([str(calib_exe), "thresholds", "--log", str(logs[0]), "--out", str(out2)],
                       capture_output=True, text=True, timeout=60)
    # the shipped bank has mo_k20.. which the log lacks: refused, naming the method, nothing written
    assert r.returncode == 1 and "method 'mo_k20'" in r.stderr and not out2.exists(), r.stderr
    shipped = yaml.safe_load((paths.REPO / "config" / "detector.yaml").read_text())
    shipped_bank = tmp_path / "shipped3.yaml"
    shipped["mo_gains_per_s"] = [135]
    shipped["thresholds"] = {m: shipped["thresholds"][m] for m in ("direct_ekf", "direct_numeric", "mo_k135")}
    shipped_bank.write_text(yaml.safe_dump(shipped))
    tool(calib_exe, logs, "--config", shipped_bank, "--out", out2, "--quiet")
    doc2 = yaml.safe_load(out2.read_text())
    for k in ("coulomb_smoothing_radps", "isolation_delay_s", "episode_clear_s", "isolation", "classification"):
        assert doc2[k] == shipped[k], k


def test_detector_derive_thresholds_names_where_it_went():
    exe = paths.service_exe("detector")
    if not exe.exists():
        pytest.skip(f"reflex-detector not built ({exe})")
    r = subprocess.run([str(exe), "derive-thresholds", "--log", "x.lcmlog", "--out", "y.yaml"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "reflex-calib thresholds" in r.stderr, r.stderr
