"""The LCM channel names are written once: lcmtypes/channels.txt. The build generates the C++
namespace channel from it (build/lcmgen/reflex/channels.h, lcmtypes/channels.cmake), and
reflex_tools.paths reads it at import (CHANNELS, CH_*, CHANNEL_TYPES). These tests check that both
sides are that list, and keep the rest of reflex_tools free of literal channel names."""
import ast
import os
import re
from pathlib import Path

import pytest

from reflex_tools import paths

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("REFLEX_BUILD", REPO / "build"))
CHANNELS_H = BUILD / "lcmgen" / "reflex" / "channels.h"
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
    table = re.findall(r'\{"(\w+)", "(REFLEX_\w+)", "(\w+)"\}', text)
    assert [(n, c) for n, c, _ in table] == list(out.items()), f"{header}: kAll differs from the constants"
    return out


def test_python_channels_equal_the_cpp_ones():
    cpp = cpp_channels()
    assert cpp, f"{CHANNELS_H}: no channel names found"
    assert paths.CHANNELS == cpp


def test_both_sides_are_the_list():
    listed = paths.read_channels()
    assert [n for n, _, _ in listed] == list(paths.CHANNELS)
    assert {c: t for _, c, t in listed} == paths.CHANNEL_TYPES
    for typ in paths.CHANNEL_TYPES.values():
        assert (REPO / "lcmtypes" / f"{typ}.lcm").exists(), typ
    # the hand-written C++ keeps no names of its own
    assert "REFLEX_" not in RUNTIME_H.read_text().split("namespace reflex::service {", 1)[1].split(
        "kSampleQueueCapacity", 1)[0]


def test_a_bad_list_line_is_refused(tmp_path):
    f = tmp_path / "channels.txt"
    f.write_text("joints REFLEX_JOINTS joints_t\nimu REFLEX_IMU\n")
    with pytest.raises(SystemExit, match=r"channels.txt:2: expected `name REFLEX_CHANNEL type_t`"):
        paths.read_channels(f)
    f.write_text("joints REFLEX_JOINTS joints_t\njoints REFLEX_J2 joints_t\n")
    with pytest.raises(SystemExit, match="each name once"):
        paths.read_channels(f)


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
