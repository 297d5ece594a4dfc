"""The paper's measurement protocol (issue 13, item 3): `--protocol paper` starts the reaction from
the lowest momentum-observer gain, so a faster method's reaction no longer cuts the others short.
Under the default protocol direct_ekf releases the clamp before MO k=135 sees it."""
from reflex_tools import methods
from tools_helpers import reflex, summary


def test_paper_primary_is_the_lowest_gain():
    assert methods.paper_protocol_primary() == methods.mo_name(min(methods.mo_gains()))
    assert methods.paper_protocol_primary() == "mo_k20"


def test_paper_protocol_lets_every_method_see_the_clamp(need_services, tmp_path):
    default = tmp_path / "default"
    paper = tmp_path / "paper"
    reflex("scenario", "run", "chain_clamping", "--out", default)
    reflex("scenario", "run", "chain_clamping", "--out", paper, "--protocol", "paper")
    d, p = summary(default), summary(paper)
    assert d["methods"]["mo_k135"]["latency_ms"] is None, d["methods"]["mo_k135"]   # cut short
    assert "by direct_ekf" in d["reaction"]["reason"], d["reaction"]
    assert "by mo_k20" in p["reaction"]["reason"], p["reaction"]
    lat = {m: v["latency_ms"] for m, v in p["methods"].items()}
    for m in ("direct_ekf", "direct_numeric", "mo_k20", "mo_k100", "mo_k135"):
        assert lat[m] is not None, lat
    # the reaction waits for the slowest of them; the detections themselves are the same samples
    assert lat["direct_ekf"] == d["methods"]["direct_ekf"]["latency_ms"]
    assert lat["direct_ekf"] < lat["mo_k135"], lat
