"""The ISO/TS 15066 body-region table (config/iso_ts15066_regions.yaml) and the summary's
contact.iso section built from it."""
import pytest
import yaml

from reflex_tools import body_regions
from reflex_tools.paths import REPO


def test_table_rows_and_annex_a_figures():
    t = body_regions.load()
    # ISO/TS 15066 Annex A (our reading): spring constants 10 (abdomen) .. 150 N/mm (skull), forces
    # 65 (face) .. 220 N (thighs) quasi-static; transient twice that, 110 .. 420 N over the
    # regions the paper cites (abdomen quasi-static 110, back/shoulders transient 420).
    ks = [r["spring_N_per_mm"] for r in t.values()]
    assert min(ks) == 10 and max(ks) == 150
    assert t["abdomen"]["quasi_static_N"] == 110 and t["back_shoulders"]["transient_N"] == 420
    for key, r in t.items():
        if r["transient_N"] is not None:
            assert r["transient_N"] == 2 * r["quasi_static_N"], key
    assert {k for k, r in t.items() if r["upper_limb"]} == {"hand", "forearm", "upper_arm"}


def test_region_report_from_the_scenario_and_sets(tmp_path):
    scen = tmp_path / "s.yaml"
    scen.write_text(yaml.safe_dump({"obstacle": {"enabled": True, "stiffness_N_per_m": 40000.0}}))
    r = body_regions.region_report(170.0, scen)
    assert r["region"] == "forearm" and r["source"].startswith("nearest")
    assert r["quasi_static_limit_n"] == 160 and r["transient_limit_n"] == 320
    assert r["above_quasi_static"] is True and r["above_transient"] is False
    r = body_regions.region_report(150.0, scen, sets=["obstacle.body_region=hand"])
    assert r["region"] == "hand" and r["source"] == "obstacle.body_region" and r["spring_N_per_mm"] == 75
    assert r["above_quasi_static"] is True and r["mass_kg"] == 0.6
    assert body_regions.region_report(150.0, scen, sets=["obstacle.body_region=face"])["above_transient"] is True
    assert body_regions.region_report(10.0, scen, sets=["obstacle.enabled=false"]) is None
    with pytest.raises(body_regions.RegionError, match="obstacle.body_region"):
        body_regions.region_report(1.0, scen, sets=["obstacle.body_region=elbowx"])


def test_table_is_the_one_the_bridge_reads():
    # The C++ loader resolves config/iso_ts15066_regions.yaml: the same file.
    assert body_regions.TABLE == REPO / "config" / "iso_ts15066_regions.yaml" and body_regions.TABLE.exists()
