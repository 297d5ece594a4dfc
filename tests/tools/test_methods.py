"""The detector's method names are kept once (issue 17): the tools take the momentum-observer gains
from the detector's config and name them as the C++ detector does (core::mo_method_name)."""
import yaml

from reflex_tools import analysis, methods, report, suite


def test_names_from_the_shipped_detector_config():
    gains = yaml.safe_load(methods.DETECTOR_CONFIG.read_text())["mo_gains_per_s"]
    assert methods.mo_methods() == [f"mo_k{g}" for g in gains]
    assert analysis.METHODS == ["direct_ekf", "direct_numeric"] + methods.mo_methods()
    assert suite.MO == methods.mo_methods()
    assert set(report.METHOD_STYLE) == set(analysis.METHODS)
    assert suite.COL_HEAD["mo_k135"] == "MO k=135"


def test_a_new_gain_is_one_line_in_the_detector_config(tmp_path):
    cfg = yaml.safe_load(methods.DETECTOR_CONFIG.read_text())
    cfg["mo_gains_per_s"] = list(cfg["mo_gains_per_s"]) + [12.5, 1000]
    p = tmp_path / "detector.yaml"
    p.write_text(yaml.safe_dump(cfg))
    m = methods.methods(p)
    assert m[-2:] == ["mo_k12.5", "mo_k1000"]       # printf %g, as core::mo_method_name writes
    assert methods.label("mo_k12.5") == "MO k=12.5"
    styles = {n: methods.plot_style(n, p)["color"] for n in m}
    assert len(set(styles[n] for n in methods.mo_methods(p) if n != methods.REFERENCE_MO)) == len(m) - 3


def test_a_broken_gain_list_names_file_and_key(tmp_path):
    p = tmp_path / "detector.yaml"
    p.write_text("mo_gains_per_s: []\n")
    try:
        methods.mo_gains(p)
    except ValueError as e:
        assert "mo_gains_per_s" in str(e) and str(p) in str(e)
    else:
        raise AssertionError("accepted an empty gain list")
