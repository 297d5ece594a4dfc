"""Campaign specs (tools/reflex_tools/campaign_spec.py): every error names the file, the key, what
was expected and what was found; the sampling is what it says; the contact position moves the
obstacle along the body the scenario's own obstacle touches."""
import textwrap

import numpy as np
import pytest

from reflex_tools.campaign_spec import SpecError, load_spec
from reflex_tools.paths import REPO

BASE = """
name: t
contact:
  scenarios: [platform_collision]
  sampling: {kind: grid}
  parameters:
    approach_speed_mps: {range: [0.2, 0.6], steps: 3}
"""


def spec(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def err(tmp_path, text):
    p = spec(tmp_path, text)
    with pytest.raises(SpecError) as e:
        load_spec(p)
    msg = str(e.value)
    assert msg.startswith(str(p) + ": "), msg   # names the file
    return msg


def test_bad_key_names_file_key_expected_actual(tmp_path):
    msg = err(tmp_path, BASE + "colour: red\n")
    assert "colour: expected one of" in msg and "'colour'" in msg
    msg = err(tmp_path, BASE.replace("approach_speed_mps", "approach_sped_mps"))
    assert "contact.parameters.approach_sped_mps: expected one of seed, approach_speed_mps" in msg


def test_bad_range(tmp_path):
    msg = err(tmp_path, BASE.replace("[0.2, 0.6]", "[0.6, 0.2]"))
    assert "contact.parameters.approach_speed_mps.range: expected lo <= hi, got [0.6, 0.2]" in msg
    msg = err(tmp_path, BASE.replace("[0.2, 0.6]", "[0.2, 7.0]"))
    assert "approach_speed_mps.range: expected within [0.01, 3], got [0.2, 7.0]" in msg
    msg = err(tmp_path, BASE.replace("{range: [0.2, 0.6], steps: 3}", "{range: [0.2, 0.6]}"))
    assert "approach_speed_mps.steps: expected an integer >= 1 (a grid needs steps for a range)" in msg


def test_unknown_scenario_sampling_and_values(tmp_path):
    msg = err(tmp_path, BASE.replace("[platform_collision]", "[platfrom_collision]"))
    assert "contact.scenarios[0]: expected a scenario of" in msg and "'platfrom_collision'" in msg
    msg = err(tmp_path, BASE.replace("{kind: grid}", "{kind: sobol, n: 4}"))
    assert "contact.sampling.kind: expected grid | random | lhs, got 'sobol'" in msg
    msg = err(tmp_path, BASE.replace("{kind: grid}", "{kind: lhs}"))
    assert "contact.sampling.n: expected an integer >= 1" in msg
    msg = err(tmp_path, BASE + "    obstacle.contact_law: [kelvin_voigt, hertz]\n")
    assert "obstacle.contact_law[1]: expected kelvin_voigt | hunt_crossley, got 'hertz'" in msg
    msg = err(tmp_path, BASE + "    estimator_config: [config/no_such_estimator.yaml]\n")
    assert "estimator_config[0]: expected an existing file" in msg
    msg = err(tmp_path, BASE + "contact_free: {seeds: {first: 1, count: 0}}\n")
    assert "contact_free.seeds: expected {first: int, count: int >= 1}" in msg
    msg = err(tmp_path, BASE + "thresholds: {source: contact_free}\n")
    assert "thresholds.source: expected contact_free runs" in msg


def test_grid_random_lhs(tmp_path):
    sp = load_spec(spec(tmp_path, BASE + "    contact_position: [0.0, 0.5]\n"))
    assert [r["params"] for r in sp.runs] == [
        {"approach_speed_mps": v, "contact_position": c} for v in (0.2, 0.4, 0.6) for c in (0.0, 0.5)]
    lhs = load_spec(spec(tmp_path, BASE.replace("{kind: grid}", "{kind: lhs, n: 8, seed: 3}"), "l.yaml"))
    v = np.sort([r["params"]["approach_speed_mps"] for r in lhs.runs])
    # a Latin hypercube puts exactly one sample in each of the n equal strata of the range
    assert list(np.floor((v - 0.2) / 0.4 * 8).astype(int)) == list(range(8))
    again = load_spec(spec(tmp_path, BASE.replace("{kind: grid}", "{kind: lhs, n: 8, seed: 3}"), "l2.yaml"))
    assert [r["run_id"] for r in again.runs] == [r["run_id"] for r in lhs.runs]   # same spec, same runs
    rnd = load_spec(spec(tmp_path, BASE.replace("{kind: grid}", "{kind: random, n: 5, seed: 1}"), "r.yaml"))
    assert len(rnd.runs) == 5 and all(0.2 <= r["params"]["approach_speed_mps"] <= 0.6 for r in rnd.runs)


def test_shipped_specs_load():
    small = load_spec(REPO / "config" / "campaigns" / "small.yaml")
    assert small.runs and not any(r.get("geometry_error") for r in small.runs)
    big = load_spec(REPO / "config" / "campaigns" / "acceptance.yaml")
    contact = [r for r in big.runs if r["kind"] == "contact"]
    free = [r for r in big.runs if r["kind"] == "free"]
    assert len(contact) >= 1000 and {r["scenario"] for r in contact} == {
        "platform_collision", "link1_collision", "link2_collision", "chain_clamping"}
    # >= 10 minutes of contact-free motion after each run's first 0.2 s
    dur = big.free["duration_s"]
    assert len(free) * (dur - 0.2) >= 600
    bad = [r for r in contact if r.get("geometry_error")]
    assert len(bad) < 0.02 * len(contact), bad[:3]


def test_contact_position_out_of_the_body_is_a_run_failure_not_a_crash(tmp_path):
    sp = load_spec(spec(tmp_path, BASE.replace("platform_collision", "link2_collision")
                        + "    contact_position: [0.5, 1.0]\n"))
    errs = [r.get("geometry_error") for r in sp.runs]
    assert all(e is None for e, r in zip(errs, sp.runs) if r["params"]["contact_position"] == 0.5)
    assert all(e and "contact geometry:" in e for e, r in zip(errs, sp.runs) if r["params"]["contact_position"] == 1.0)
