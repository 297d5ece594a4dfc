"""lcm-spy under Xvfb against a running scenario: every project type is decoded (no unknown-type
rows), judged by lcm-spy's own type database (lcm.spy.LCMTypeDatabase on the same CLASSPATH) for
every fingerprint seen on the REFLEX_* channels, plus its 'Found N LCM types' line; screenshot saved."""
import json
import shutil

import pytest

from reflex_tools import paths

from tools_helpers import reflex


def test_spy_decodes_every_type(need_services, tmp_path):
    if shutil.which("Xvfb") is None or shutil.which("javac") is None:
        pytest.skip("Xvfb or javac missing (tools/setup.sh installs xvfb and openjdk-17-jdk)")
    assert paths.types_jar() is not None, "build/share/java/reflex_lcmtypes.jar not built"
    r = reflex("spy", "--check", tmp_path, "--scenario", "platform_collision", "--mode", "realtime",
               check=False, timeout=300)
    res = json.loads((tmp_path / "spy_check.json").read_text())
    assert res["spy_found_types"] is not None and res["spy_found_types"] >= 10, r.stdout
    for ch in ("REFLEX_JOINTS", "REFLEX_IMU", "REFLEX_STATE", "REFLEX_WRENCH", "REFLEX_SAFETY",
               "REFLEX_TRUTH", "REFLEX_STATUS"):
        assert ch in res["decoded"], res["channels"]
    assert res["unknown_rows"] == {}, res["unknown_rows"]
    assert res["decoded"]["REFLEX_JOINTS"] == ["reflex.joints_t"]
    assert res["screenshot"] and (tmp_path / "spy.png").stat().st_size > 1000
    assert r.returncode == 0


def test_spy_lookup_can_fail(tmp_path):
    """The type lookup reports a foreign fingerprint as unknown (the check can fail)."""
    if shutil.which("javac") is None or paths.types_jar() is None:
        pytest.skip("javac or build/share/java/reflex_lcmtypes.jar missing")
    from reflex_tools.spy_check import jar_fingerprints, spy_lookup

    fps = jar_fingerprints(paths.types_jar())
    joints = fps["reflex.joints_t"]
    res = spy_lookup([joints, 1234567], tmp_path)
    assert res[joints] == "reflex.joints_t"
    assert res[1234567] == "UNKNOWN"
