"""Generated Python and Java message types: round trip, truncated and foreign buffers."""
import glob
import os
import struct
import zipfile

import pytest

import reflex  # the LCM package generated at build time (build/lcmgen)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TYPES = ["joints_t", "imu_t", "state_t", "wrench_entry_t", "wrench_t", "contact_t",
         "safety_cmd_t", "reset_t", "status_t", "truth_t"]


def sample(name):
    m = getattr(reflex, name)()
    if name == "state_t":
        m.n_states = 9
        m.p_diag = [0.1] * 9
    if name == "wrench_t":
        e = reflex.wrench_entry_t()
        e.method = "direct_ekf"
        e.wrench = [1.0, -2.0, 0.5]
        m.n_methods = 1
        m.methods = [e]
    if name == "status_t":
        m.service = "estimator"
        m.n_counters = 1
        m.counter_names = ["samples"]
        m.counter_values = [42]
    if name == "truth_t":
        m.n_bodies = 1
        m.bodies = ["platform"]
    if hasattr(m, "utime"):
        m.utime = 123000
    return m


@pytest.mark.parametrize("name", TYPES)
def test_round_trip(name):
    cls = getattr(reflex, name)
    buf = sample(name).encode()
    back = cls.decode(buf)
    assert back.encode() == buf


@pytest.mark.parametrize("name", TYPES)
def test_truncated_and_foreign_buffers_fail_cleanly(name):
    cls = getattr(reflex, name)
    buf = sample(name).encode()
    lenient = 0
    for n in range(len(buf)):
        # lcm-gen's Python decoder reads a string's bytes without checking that they are all
        # there, so a cut inside the last string can decode; everything else must raise one
        # of the decoder's clean errors (a handler catches them), never crash.
        try:
            cls.decode(buf[:n])
            lenient += 1
        except (ValueError, struct.error, IndexError, UnicodeDecodeError):
            pass
    assert lenient <= 8
    other = sample("imu_t" if name != "imu_t" else "joints_t").encode()
    with pytest.raises(ValueError):
        cls.decode(other)


def test_java_jar_has_every_type():
    jars = glob.glob(os.path.join(ROOT, "build", "share", "java", "reflex_lcmtypes.jar"))
    assert jars, "build/share/java/reflex_lcmtypes.jar missing: the build makes it"
    names = zipfile.ZipFile(jars[0]).namelist()
    for t in TYPES:
        assert f"reflex/{t}.class" in names
