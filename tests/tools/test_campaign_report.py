"""The campaign report's statistics (tools/reflex_tools/campaign_report.py) on known data; the
report of real runs: tests/tools/test_campaign.py::test_report."""
import pytest

from reflex_tools.campaign_report import iso_limits, iso_region, poisson_upper


def test_crossvalidated_false_positives_judge_each_half_by_the_other():
    import numpy as np

    from reflex_tools.campaign_report import _crossvalidated_fp

    # run 0 peaks at 1.0, run 1 at 3.0 (two separate excursions), runs 2 and 3 at 0.5
    def sig(peaks):
        w = np.zeros((1000, 3), np.float32)
        w[:, 0] = 0.1
        for i, p in enumerate(peaks):
            w[100 + 200 * i, 0] = p
        return {"w_direct_ekf": w}
    free = [{"index": i} for i in range(4)]
    sigs = {id(free[0]): sig([1.0]), id(free[1]): sig([3.0, 3.0]), id(free[2]): sig([0.5]), id(free[3]): sig([0.5])}
    # even runs (0, 2) -> threshold 2 x 1.0 = 2: run 1's two excursions of 3.0 cross, run 3 not;
    # odd runs (1, 3) -> 2 x 3.0 = 6: nothing of runs 0, 2 crosses
    assert _crossvalidated_fp(free, sigs, "direct_ekf", 2.0) == 2
    # factor 0.4: thresholds 0.4 (even) and 1.2 (odd): run 1 (2) + run 3 (1) + run 0 (0: 1.0 < 1.2) + run 2 (0)
    assert _crossvalidated_fp(free, sigs, "direct_ekf", 0.4) == 3


def test_poisson_bound_and_iso_region():
    assert poisson_upper(0, 1.0) == pytest.approx(2.9957, abs=1e-4)    # the rule of three
    assert poisson_upper(0, 0.5) == pytest.approx(2 * 2.9957, abs=1e-3)
    assert poisson_upper(5, 1.0) == pytest.approx(10.513, abs=1e-3)    # chi2(0.95, 12) / 2
    assert iso_region(75000) == "hand" and iso_region(40000) == "forearm"
    assert iso_region(30000) == "upper_arm" and iso_region(33000) == "upper_arm"
    assert iso_region(75000, "abdomen") == "abdomen"   # the run's obstacle.body_region wins
    # The limits come from the repository's one table (ISO/TS 15066 Table A.2, our reading).
    assert iso_limits("hand") == (140.0, 280.0) and iso_limits("forearm") == (160.0, 320.0)
    assert iso_limits("face") == (65.0, None)          # transient contact not permitted
