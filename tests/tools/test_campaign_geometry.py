"""The contact geometry (tools/reflex_tools/campaign_geometry.py): the first touch along a p2p
move and the obstacle moved along the touched body, checked against the distances themselves
(the simulator's agreement: tests/tools/test_campaign.py)."""
import numpy as np
import pytest
import yaml

from reflex_tools import campaign_geometry as geo
from reflex_tools.paths import REPO


@pytest.mark.parametrize("name", ["platform_collision", "link1_collision", "link2_collision", "chain_clamping"])
def test_contact_position_moves_along_the_body(name):
    doc = yaml.safe_load((REPO / "config" / "scenarios" / f"{name}.yaml").read_text())
    ref = geo.first_touch(doc)
    # the scenario's own obstacle is where its own contact position puts it (identity)
    o, t = geo.place_obstacle(doc, ref.position)
    assert np.allclose(o, doc["obstacle"]["position_m"], atol=1e-9) and t.body == ref.body
    for s in ((0.45, 0.8) if ref.body == "platform" else (0.25, 0.45)):
        o, t = geo.place_obstacle(doc, s)
        assert t.body == ref.body and abs(t.position - s) < 0.01
        # independent check of the touch: the obstacle is at contact distance from the body's
        # segment at the pose found, and clear of every body a little earlier on the path
        chains, _ = geo.load_robot(doc["robot"])
        x0, x1 = geo.waypoints(doc)
        r = geo.radii(doc)
        seg = geo.bodies_at(chains, t.pose)[t.body]
        rb = r["platform" if t.body == "platform" else t.body[-5:]]
        assert abs(geo.closest(*seg, o)[1] - (doc["obstacle"]["radius_m"] + rb)) < 2e-3
        early = geo.bodies_at(chains, x0 + (t.path_s - 0.01) * (x1 - x0))
        for b, sg in early.items():
            rb = r["platform" if b == "platform" else b[-5:]]
            assert geo.closest(*sg, o)[1] > doc["obstacle"]["radius_m"] + rb


def test_move_time_is_the_p2p_profile():
    """P2PMove (trajectory.cpp): a move long enough to cruise takes Ta = 2V/A to reach V, then
    cruises; the fraction at time t in the cruise is V^2/A + V (t - Ta) of the unit path."""
    doc = {"approach_speed_mps": 0.5, "trajectory": {"max_accel_mps2": 5.0}}
    x0, x1 = np.array([0.0, 0.0, 0.0]), np.array([0.2, 0.0, 0.0])
    V, A = 0.5 / 0.2, 5.0 / 0.2
    Ta = 2 * V / A
    for t in (Ta + 0.01, Ta + 0.05):
        s = V * V / A + V * (t - Ta)
        assert geo.move_time(doc, x0, x1, s) == pytest.approx(t, abs=1e-9)
