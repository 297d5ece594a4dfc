"""The scenario's sample_period_s and the estimator's ekf.sample_time_s must agree: `reflex
scenario run` refuses a run where they differ, before starting anything."""
from pathlib import Path

import pytest

from reflex_tools.paths import REPO
from reflex_tools.scenario import check_sample_periods

SCEN = REPO / "config" / "scenarios" / "platform_collision.yaml"
EST = REPO / "config" / "estimator.yaml"


def test_shipped_configs_agree():
    check_sample_periods(SCEN, [], EST, [])
    check_sample_periods(SCEN, [], None, [])  # the estimator's built-in default: 1 ms


def test_a_changed_period_on_one_side_is_refused_naming_both():
    with pytest.raises(SystemExit) as e:
        check_sample_periods(SCEN, ["sample_period_s=0.002"], EST, [])
    msg = str(e.value)
    assert "sample_period_s (0.002 s" in msg and "ekf.sample_time_s (0.001 s" in msg
    with pytest.raises(SystemExit):
        check_sample_periods(SCEN, [], EST, ["ekf.sample_time_s=0.0005"])


def test_both_changed_together_pass(tmp_path: Path):
    check_sample_periods(SCEN, ["sample_period_s=0.002"], EST, ["ekf.sample_time_s=0.002"])
    est = tmp_path / "est.yaml"
    est.write_text("ekf:\n  sample_time_s: 0.002\n")
    check_sample_periods(SCEN, ["sample_period_s=0.002"], est, [])
