"""The analysis on a log built here with a known force step: known onset, crossing and latency,
and the summary schema."""
import json
import math

import numpy as np
import pytest

from reflex_tools import analysis
from reflex_tools.logread import read_log

import synth  # tests/tools/synth.py: logs with known answers


@pytest.fixture(scope="module")
def step(tmp_path_factory):
    p = tmp_path_factory.mktemp("step") / "step.lcmlog"
    exp = synth.write_step_log(str(p))
    return str(p), exp


def test_known_onset_crossing_latency(step):
    path, exp = step
    s = analysis.analyse(path, scenario="synthetic", seed=0, mode="lockstep", wall_s=0.25)
    assert s["samples"] == exp["samples"]
    assert s["duration_s"] == pytest.approx(1.0)
    assert s["contact"]["occurred"] is True
    assert s["contact"]["onset_s"] == pytest.approx(exp["onset_s"])
    assert s["contact"]["bodies"] == ["platform"]
    assert s["contact"]["peak_force_n"] == pytest.approx(50.0)
    m = s["methods"]
    assert m["direct_ekf"]["detect_s"] == pytest.approx(exp["direct_ekf_detect_s"])
    assert m["direct_ekf"]["latency_ms"] == pytest.approx(exp["direct_ekf_latency_ms"])
    # first-order MO response (eq. 4): crossing 29 N of a 50 N step at -ln(1 - 29/50)/135 s = 6.43 ms
    t_cross_ms = -math.log(1 - 29 / 50) / 135 * 1e3
    assert m["mo_k135"]["latency_ms"] == pytest.approx(math.ceil(t_cross_ms))
    assert m["mo_k135"]["latency_ms"] == pytest.approx(exp["mo_k135_latency_ms"])
    assert m["oracle"]["latency_ms"] == pytest.approx(0.0)
    assert m["oracle"]["threshold"] == [20.0, 20.0, 2.0]
    assert m["direct_ekf"]["false_positives"] == 0
    assert m["direct_numeric"]["false_positives"] == exp["numeric_false_positives"]
    assert m["mo_k20"]["detected"] is False and m["mo_k20"]["present"] is False


def test_estimation_metrics(step):
    path, exp = step
    s = analysis.analyse(path)
    y = exp["xdd"]
    # yhat = 1.1 y: SNR = 10 log10(sum y^2 / sum (0.1 y)^2) = 20 dB; NRMSE = 0.1 rms(y) / range(y)
    for i in range(3):
        assert s["estimation"]["ekf"]["snr_db"][i] == pytest.approx(20.0, abs=1e-9)
        want = 0.1 * np.sqrt(np.mean(y[:, i] ** 2)) / np.ptp(y[:, i])
        assert s["estimation"]["ekf"]["nrmse"][i] == pytest.approx(want, rel=1e-9)
    assert s["estimation"]["numeric"]["snr_db"][0] < 15
    assert s["estimation"]["filter"] == {"kind": "ekf", "n_states": 0}


def test_estimation_names_the_filter(tmp_path):
    # state_t.filter_kind: the summary and its one-screen form say which filter made xdd_ekf
    import reflex

    p = tmp_path / "ukf.lcmlog"
    synth.write_step_log(str(p), n=300, onset_k=150, stop_k=200, filter_kind=reflex.state_t.UKF)
    s = analysis.analyse(str(p))
    assert s["estimation"]["filter"] == {"kind": "ukf", "n_states": 0}
    assert "estimation UKF " in analysis.one_screen(s)


def test_reaction_and_isolation(step):
    path, exp = step
    s = analysis.analyse(path, scenario="synthetic")
    r = s["reaction"]
    assert r["triggered"] and r["mode"] == "STOP"
    assert r["trigger_s"] == pytest.approx(exp["trigger_s"])
    assert r["stopped_s"] == pytest.approx(exp["stopped_s"], abs=0.002)
    assert r["final_mode"] == "HOLD" and r["latched"] is True
    assert s["isolation"]["predicted"] == "platform" and s["isolation"]["truth"] == "platform"
    assert s["isolation"]["class_truth"] == "collision" and s["isolation"]["class_correct"] is True


def test_malformed_counted_not_fatal(step):
    path, _ = step
    log = read_log(path)
    assert log.malformed == {"REFLEX_STATE": 1}
    assert log.counts["REFLEX_STATE"] == 1000


def test_summary_schema(step, tmp_path):
    path, _ = step
    s = analysis.analyse(path, scenario="synthetic", seed=3, mode="lockstep", wall_s=0.5)
    assert analysis.validate_summary(s) == []
    # survives a JSON round trip (no NaN, numpy types)
    s2 = json.loads(json.dumps(s, allow_nan=False))
    assert analysis.validate_summary(s2) == []
    for m in analysis.METHODS + ["oracle"]:
        assert set(s2["methods"][m]) >= {"detected", "detect_s", "latency_ms", "false_positives", "threshold"}
    assert s2["pipeline"]["realtime_factor"] == pytest.approx(2.0)
    # the check can fail
    bad = json.loads(json.dumps(s))
    del bad["contact"]["onset_s"]
    bad["methods"]["mo_k135"]["threshold"] = [1.0]
    errs = analysis.validate_summary(bad)
    assert "contact.onset_s: missing" in errs and any("mo_k135.threshold" in e for e in errs)


def test_threshold_override_and_derivation(step):
    path, _ = step
    # with a threshold above the step, direct_ekf never detects
    s = analysis.analyse(path, thresholds={"direct_ekf": [60.0, 60.0, 5.0]})
    assert s["methods"]["direct_ekf"]["detected"] is False
    assert s["methods"]["oracle"]["detected"] is False
    thr = analysis.derive_thresholds(path, factor=2.0)
    assert thr["direct_ekf"] == [100.0, 0.0, 0.0]
    assert thr["mo_k135"][0] == pytest.approx(2 * 50.0, rel=1e-6)


def test_contact_free_counts_false_positives(tmp_path):
    p = tmp_path / "free.lcmlog"
    synth.write_step_log(str(p), onset_k=10**6, fp_numeric_k=100)  # contact never starts
    s = analysis.analyse(str(p))
    assert s["contact"]["occurred"] is False and s["contact"]["onset_s"] is None
    assert s["methods"]["direct_numeric"]["false_positives"] == 1
    assert s["methods"]["direct_ekf"]["false_positives"] == 0
    assert analysis.validate_summary(s) == []


def test_not_evaluated_samples_and_the_stop_after_the_last_sample(tmp_path):
    """Samples the detector did not evaluate (NaN estimate: a rejected sensor sample, braking on a
    stop it did not cause) are neither detections nor false positives; the safety's STOP on the
    silence after the last joints sample (the stream ended) is no reaction of the run."""
    import lcm

    from reflex_tools.paths import ensure_types

    t = ensure_types()
    path = tmp_path / "ne.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    n = 300
    for k in range(n):
        u = k * 1000
        j = t.joints_t(); j.utime = u; j.seq = k; j.publish_mono_us = 1000 + u
        log.write_event(u, "REFLEX_JOINTS", j.encode())
        w = t.wrench_t(); w.utime = u; w.seq = k; w.answers_seq = k; w.publish_mono_us = 1200 + u
        e = t.wrench_entry_t(); e.method = "direct_ekf"; e.threshold = [7.5, 7.5, 0.5]
        # not evaluated (NaN) where the values would have crossed, one real crossing at 200..202
        val = math.nan if 100 <= k < 150 else (20.0 if 200 <= k < 203 else 1.0)
        e.wrench = [val, 0.0, 0.0]
        e.exceeded = [bool(abs(val) > 7.5), False, False]
        w.methods = [e]; w.n_methods = 1
        log.write_event(u, "REFLEX_WRENCH", w.encode())
        s = t.safety_cmd_t(); s.utime = u; s.seq = k; s.answers_seq = k; s.publish_mono_us = 1300 + u
        s.mode = 0; s.reason = ""
        log.write_event(u, "REFLEX_SAFETY", s.encode())
    s = t.safety_cmd_t(); s.utime = (n - 1) * 1000; s.seq = n; s.answers_seq = n; s.mode = 1
    s.latched = True; s.reason = "no joints sample for 8000 us wall time after seq 299 (budget 8000 us)"
    log.write_event(n * 1000 + 8000, "REFLEX_SAFETY", s.encode())
    log.close()
    r = analysis.analyse(str(path))
    m = r["methods"]["direct_ekf"]
    assert m["not_evaluated"] == 50
    assert m["false_positives"] == 1 and m["first_fp_s"] == pytest.approx(0.2)
    re = r["reaction"]
    assert not re["triggered"] and re["final_mode"] == "RUN", re
    assert re["after_last_sample"]["answers_seq"] == n and re["after_last_sample"]["mode"] == "STOP", re
    assert "no joints sample" in re["after_last_sample"]["reason"]
    assert analysis.validate_summary(r) == []


def _scenario(tmp_path, name, text):
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    return f


def test_contact_class_from_the_scenario_file(step, tmp_path):
    """The ground-truth class is the scenario's own `contact_class` (the synthetic run touches one
    body, and its event says collision): the key decides over the name and over the bodies."""
    path, _ = step
    f = _scenario(tmp_path, "synthetic", "duration_s: 1.0\ncontact_class: clamping\n")
    s = analysis.analyse(path, scenario="synthetic", scenario_file=f)
    assert s["contact"]["staged_class"] == "clamping"
    assert s["contact"]["class_source"] == "scenario contact_class"
    assert s["isolation"]["class_truth"] == "clamping" and s["isolation"]["class_correct"] is False
    f = _scenario(tmp_path, "a_clamp_named_collision", "contact_class: collision\n")
    s = analysis.analyse(path, scenario="a_clamp_named_collision", scenario_file=f)
    assert s["isolation"]["class_truth"] == "collision" and s["isolation"]["class_correct"] is True
    assert analysis.validate_summary(s) == []


def test_contact_class_falls_back_to_the_name_with_a_deprecation(step, tmp_path):
    path, _ = step
    f = _scenario(tmp_path, "my_clamping", "duration_s: 1.0\n")
    with pytest.warns(DeprecationWarning, match="contact_class"):
        s = analysis.analyse(path, scenario="my_clamping", scenario_file=f)
    assert s["contact"]["staged_class"] is None and "deprecated" in s["contact"]["class_source"]
    assert s["isolation"]["class_truth"] == "clamping"
    with pytest.warns(DeprecationWarning):
        s = analysis.analyse(path, scenario="synthetic")   # no file at all (reflex report LOG)
    assert s["isolation"]["class_truth"] == "collision"


def test_contact_class_none_and_bad_values(step, tmp_path):
    path, _ = step
    # a contact the scenario does not stage: the truth's bodies alone (one body: a collision)
    f = _scenario(tmp_path, "free_clamp", "contact_class: none\n")
    s = analysis.analyse(path, scenario="free_clamp", scenario_file=f)
    assert s["contact"]["staged_class"] == "none" and s["isolation"]["class_truth"] == "collision"
    from reflex_tools.logread import InputError

    f = _scenario(tmp_path, "bad", "contact_class: pinch\n")
    with pytest.raises(InputError, match=r"bad.yaml: key 'contact_class': expected one of none, collision, "
                                         r"clamping, got 'pinch'"):
        analysis.analyse(path, scenario="bad", scenario_file=f)


def test_staged_contact_without_contact_is_a_missed_contact(tmp_path):
    """A scenario staging a contact whose truth shows none: contact.missed with its reason (issue
    20); with a contact (the step log) or staging none, missed is null. The synthetic platform
    rests at the origin: its disc (0.13 m) stays 0.5 - 0.13 - 0.04 = 0.33 m from an obstacle at
    (0.5, 0) of radius 0.04 m."""
    p = tmp_path / "free.lcmlog"
    synth.write_step_log(str(p), onset_k=10**6)   # contact never starts
    obstacle = "obstacle: {enabled: true, position_m: [0.5, 0.0], radius_m: 0.04}\n"
    f = _scenario(tmp_path, "staged", "contact_class: collision\n" + obstacle)
    s = analysis.analyse(str(p), scenario="staged", scenario_file=f)
    m = s["contact"]["missed"]
    assert m is not None and m["reason"].startswith("contact scenario staged (collision) made no contact")
    assert analysis.validate_summary(s) == []
    # the synthetic truth holds one pose (the origin): the least gap over the bodies there, by the
    # true robot's IK; the platform's own gap is the known 330 mm, a link comes closer
    from reflex_tools import campaign_geometry as geo

    log = read_log(str(p))
    assert np.allclose(log.truth["x"], 0.0)
    chains, _ = geo.load_robot("config/robots/imes_bench_sim.yaml")
    rad = geo.radii({})
    gaps = {n: geo.closest(P0, P1, np.array([0.5, 0.0]))[1] - 0.04 - rad["platform" if n == "platform" else n[-5:]]
            for n, (P0, P1) in geo.bodies_at(chains, np.zeros(3)).items()}
    assert gaps["platform"] == pytest.approx(0.33, abs=1e-12)
    body = min(gaps, key=gaps.get)
    assert m["closest_body"] == body and m["clearance_mm"] == pytest.approx(1e3 * gaps[body], abs=1e-6)
    assert m["clearance_mm"] < 330.0 and "platform still moving" in m["reason"]   # synthetic xd = 0.3 m/s
    bad = json.loads(json.dumps(s))
    bad["contact"]["missed"]["reason"] = ""
    assert "contact.missed.reason: expected the reason of the failed run" in analysis.validate_summary(bad)
    # staging none: no verdict
    f = _scenario(tmp_path, "free", "contact_class: none\n" + obstacle)
    assert analysis.analyse(str(p), scenario="free", scenario_file=f)["contact"]["missed"] is None
    # no obstacle in the sim: the reason says why the distance is unknown
    f = _scenario(tmp_path, "noob", "contact_class: clamping\n")
    m = analysis.analyse(str(p), scenario="noob", scenario_file=f)["contact"]["missed"]
    assert "made no contact (the distance to the obstacle is not known: obstacle.enabled is false)" in m["reason"]


def test_contact_run_has_no_missed_contact(step, tmp_path):
    path, _ = step
    f = _scenario(tmp_path, "synthetic", "contact_class: collision\n")
    assert analysis.analyse(path, scenario="synthetic", scenario_file=f)["contact"]["missed"] is None
