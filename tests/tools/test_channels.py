"""The LCM channel names, and who may publish on each, are written once: lcmtypes/channels.txt.
The build generates the C++ namespace channel from it (build/lcmgen/reflex/channels.h,
lcmtypes/channels.cmake; the Authenticator enforces its publisher column), and reflex_tools.paths
reads it at import (CHANNELS, CH_*, CHANNEL_TYPES, CHANNEL_PUBLISHERS -> auth.CHANNEL_SOURCES).
These tests check that both sides are that list, that an unknown publisher is refused on both,
and keep the rest of reflex_tools free of literal channel names."""
import ast
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from reflex_tools import auth, paths

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("REFLEX_BUILD", REPO / "build"))
CHANNELS_H = BUILD / "lcmgen" / "reflex" / "channels.h"
CHANNELS_CMAKE = REPO / "lcmtypes" / "channels.cmake"
# The generated table's rows: {"joints", "REFLEX_JOINTS", "joints_t", "bridge", 2u},
ROW = re.compile(r'\{"(\w+)", "(REFLEX_\w+)", "(\w+)", "([a-z,]+)", (\d+)u\}')
RUNTIME_H = REPO / "services" / "common" / "include" / "reflex" / "service" / "runtime.h"
TOOLS = REPO / "tools" / "reflex_tools"


def cpp_channels(header: Path = CHANNELS_H) -> dict:
    """{"joints": "REFLEX_JOINTS", ...} from the generated `namespace reflex::service::channel {
    inline constexpr const char* kJoints = "REFLEX_JOINTS"; ... }` (kJoints -> "joints")."""
    if not header.exists():
        pytest.skip(f"{header} not generated: build the project (make build)")
    text = header.read_text()
    decl = re.compile(r'inline\s+constexpr\s+const\s+char\s*\*\s*k(\w+)\s*=\s*"([^"]*)"\s*;')
    found = decl.findall(text)
    # kBenchLatency -> bench_latency
    out = {re.sub(r"(?<!^)([A-Z])", r"_\1", name).lower(): value for name, value in found}
    assert len(out) == len(found), f"{header}: a channel declared twice"
    table = ROW.findall(text)
    assert [(n, c) for n, c, *_ in table] == list(out.items()), f"{header}: kAll differs from the constants"
    return out


def test_python_channels_equal_the_cpp_ones():
    cpp = cpp_channels()
    assert cpp, f"{CHANNELS_H}: no channel names found"
    assert paths.CHANNELS == cpp


def cpp_publishers(header: Path = CHANNELS_H) -> tuple[dict, tuple]:
    """({"REFLEX_JOINTS": ("bridge", 2), ...}, source names) from the generated header's kAll and
    kSourceNames."""
    cpp_channels(header)  # skips when not generated; checks the table's form
    text = header.read_text()
    rows = {c: (pubs, int(bits)) for _, c, _, pubs, bits in ROW.findall(text)}
    m = re.search(r"kSourceNames\[kNumSources\]\s*=\s*\{([^}]*)\}", text)
    assert m, f"{header}: no kSourceNames"
    return rows, tuple(re.findall(r'"(\w+)"', m.group(1)))


def test_both_sides_are_the_list():
    listed = paths.read_channels()
    assert [n for n, _, _, _ in listed] == list(paths.CHANNELS)
    assert {c: t for _, c, t, _ in listed} == paths.CHANNEL_TYPES
    assert {c: p for _, c, _, p in listed} == paths.CHANNEL_PUBLISHERS
    for typ in paths.CHANNEL_TYPES.values():
        assert (REPO / "lcmtypes" / f"{typ}.lcm").exists(), typ
    # the hand-written C++ keeps no names of its own
    assert "REFLEX_" not in RUNTIME_H.read_text().split("namespace reflex::service {", 1)[1].split(
        "kSampleQueueCapacity", 1)[0]


def test_a_bad_list_line_is_refused(tmp_path):
    f = tmp_path / "channels.txt"
    f.write_text("joints REFLEX_JOINTS joints_t bridge\nimu REFLEX_IMU imu_t\n")
    with pytest.raises(SystemExit, match=r"channels.txt:2: expected `name REFLEX_CHANNEL type_t publisher"):
        paths.read_channels(f)
    f.write_text("joints REFLEX_JOINTS joints_t bridge\njoints REFLEX_J2 joints_t bridge\n")
    with pytest.raises(SystemExit, match="each name once"):
        paths.read_channels(f)


def test_the_publisher_column_is_the_one_auth_enforced_before():
    # CHANNEL_SOURCES as it was written by hand in auth.py (and auth.cpp) before the column.
    before = {
        "REFLEX_JOINTS": {"bridge"}, "REFLEX_IMU": {"bridge"}, "REFLEX_TRUTH": {"bridge"},
        "REFLEX_STATE": {"estimator"}, "REFLEX_WRENCH": {"detector"}, "REFLEX_CONTACT": {"detector"},
        "REFLEX_SAFETY": {"safety"}, "REFLEX_RESET": {"operator"},
        "REFLEX_STATUS": {"bridge", "estimator", "detector", "safety"},
    }
    assert {c: auth.CHANNEL_SOURCES[c] for c in before} == before
    # and a channel added to the list gets exactly its column
    assert auth.CHANNEL_SOURCES == {c: set(p) for c, p in paths.CHANNEL_PUBLISHERS.items()}
    assert auth.SOURCES is paths.SOURCES


def test_python_publishers_equal_the_cpp_table():
    rows, names = cpp_publishers()
    assert names == paths.SOURCES, f"{CHANNELS_H}: kSourceNames {names} differ from paths.SOURCES"
    assert set(rows) == set(paths.CHANNEL_PUBLISHERS)
    for chan, pubs in paths.CHANNEL_PUBLISHERS.items():
        assert rows[chan][0] == ",".join(pubs), chan
        assert rows[chan][1] == sum(1 << paths.SOURCES.index(p) for p in pubs), chan


def test_the_check_refuses_a_publisher_outside_the_list():
    # e.g. `auth.verify` of a message signed by a source the column does not name
    keys = {"keys": {s: bytes([i]) * auth.KEY_BYTES for i, s in enumerate(auth.PIPELINE_SOURCES, 1)}}
    for chan, pubs in auth.CHANNEL_SOURCES.items():
        for s in auth.PIPELINE_SOURCES:
            ok, why = auth.verify(keys, chan, auth.Signer(keys, s).sign(chan, b"a message body"))
            assert ok == (s in pubs), (chan, s, why)
            if not ok:
                assert why == f"{s} may not publish on {chan}"


BAD_PUBLISHER = "joints REFLEX_JOINTS joints_t bridge\n# a comment\nimu REFLEX_IMU imu_t bridge,robot\n"


def test_an_unknown_publisher_fails_the_import(tmp_path):
    f = tmp_path / "channels.txt"
    f.write_text(BAD_PUBLISHER)
    with pytest.raises(SystemExit) as e:
        paths.read_channels(f)
    assert str(e.value) == (f"{f}:3: channel REFLEX_IMU: publisher 'robot': expected one of "
                            "bridge, estimator, detector, safety, operator")
    f.write_text("joints REFLEX_JOINTS joints_t bridge,bridge\n")
    with pytest.raises(SystemExit, match=r"channels.txt:1: channel REFLEX_JOINTS: a publisher twice"):
        paths.read_channels(f)


def run_generator(tmp_path, text):
    cmake = shutil.which("cmake")
    if not cmake:
        pytest.skip("cmake not found")
    f = tmp_path / "channels.txt"
    f.write_text(text)
    out = tmp_path / "channels.h"
    r = subprocess.run([cmake, f"-DLIST={f}", f"-DOUT={out}", f"-DTYPES_DIR={REPO / 'lcmtypes'}",
                        "-P", str(CHANNELS_CMAKE)], capture_output=True, text=True, timeout=60)
    return r, f, out


def test_an_unknown_publisher_fails_the_build(tmp_path):
    # the build's generator itself (lcmtypes/channels.cmake, as CMake runs it at configure time)
    r, f, out = run_generator(tmp_path, BAD_PUBLISHER)
    assert r.returncode != 0 and not out.exists()
    msg = " ".join(r.stderr.split())
    assert f"{f}:3: channel REFLEX_IMU: publisher 'robot': expected one of bridge, estimator, " \
           "detector, safety, operator" in msg, r.stderr
    # the same generator on the real list writes the header the build has
    r, _, out = run_generator(tmp_path, paths.CHANNELS_FILE.read_text())
    assert r.returncode == 0, r.stderr
    if CHANNELS_H.exists():
        assert out.read_text() == CHANNELS_H.read_text()


def test_channel_constants_come_from_the_table():
    consts = {n[len("CH_"):].lower(): v for n, v in vars(paths).items() if n.startswith("CH_")}
    assert consts == paths.CHANNELS


def literal_channels(source: str, names) -> list:
    """(line, channel) of each string literal naming a channel: quoted in the text (grep-style), or a
    string constant of the parsed source equal to one (implicit concatenation, f-string parts)."""
    names = set(names)
    quoted = re.compile(r"""(["'])(%s)\1""" % "|".join(map(re.escape, sorted(names))))
    hits = {(source.count("\n", 0, m.start()) + 1, m.group(2)) for m in quoted.finditer(source)}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
            hits.add((node.lineno, node.value))
    return sorted(hits)


def test_the_check_finds_a_literal():
    names = paths.CHANNELS.values()
    assert literal_channels('lc.subscribe("REFLEX_JOINTS", f)\n', names) == [(1, "REFLEX_JOINTS")]
    assert literal_channels("x = ('REFLEX_' 'IMU')\n", names) == [(1, "REFLEX_IMU")]
    assert literal_channels('lc.subscribe(CH_JOINTS, f)  # REFLEX_JOINTS\n"$REFLEX_KEYS"\n', names) == []


def test_no_literal_channel_names_outside_paths():
    files = sorted(p for p in TOOLS.rglob("*.py") if p.resolve() != Path(paths.__file__).resolve())
    assert files
    found = [f"{p.relative_to(REPO)}:{line}: {name!r}"
             for p in files for line, name in literal_channels(p.read_text(), paths.CHANNELS.values())]
    assert not found, "literal channel names (use paths.CH_* / paths.CHANNELS):\n" + "\n".join(found)
