"""The paper's figures are written once, in reflex_tools.paper; the suite uses the module's own
objects (no copy)."""
from reflex_tools import compare, paper, suite


def test_the_suites_copy_equals_the_paper_module():
    for name in ("PAPER_THR", "PAPER_T2", "PAPER_SIM", "PAPER_T3", "ROW_NAME", "ISO_MIN", "ISO_MAX",
                 "ISO_UPPER_LIMB"):
        assert getattr(suite, name) is getattr(paper, name), name


def test_known_figures():
    # Table II/III of the paper (docs/testbench.md): spot checks that a typo cannot pass
    assert paper.PAPER_T2["chain_clamping"]["direct_ekf"] == 39
    assert paper.PAPER_THR["mo_k135"] == (29, 2.6)
    assert paper.PAPER_T3 == {"platform_collision": 50, "link1_collision": 40, "link2_collision": 32,
                              "chain_clamping": 17}
    assert (paper.EKF_NRMSE_MAX, paper.EKF_SNR_MIN_DB, paper.SAFETY_FACTOR) == (0.012, 25.0, 2.0)
    assert compare.PAPER_T2 is paper.PAPER_T2
