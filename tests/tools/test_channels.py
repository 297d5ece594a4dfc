"""The LCM channel names are written once on each side: in C++ in namespace channel of
services/common/include/reflex/service/runtime.h, in Python in reflex_tools.paths.CHANNELS (and the
CH_* names derived from it). These tests keep the two equal and the rest of reflex_tools free of
literal channel names."""
import ast
import re
from pathlib import Path

from reflex_tools import paths

REPO = Path(__file__).resolve().parents[2]
RUNTIME_H = REPO / "services" / "common" / "include" / "reflex" / "service" / "runtime.h"
TOOLS = REPO / "tools" / "reflex_tools"


def cpp_channels() -> dict:
    """{"joints": "REFLEX_JOINTS", ...} from `namespace channel { inline constexpr const char* kJoints
    = "REFLEX_JOINTS"; ... }` of runtime.h (kJoints -> "joints")."""
    text = RUNTIME_H.read_text()
    m = re.search(r"namespace channel \{(.*?)\}\s*// namespace channel", text, re.S)
    assert m, f"{RUNTIME_H}: no `namespace channel {{ ... }}  // namespace channel` block"
    block = m.group(1)
    decl = re.compile(r'inline\s+constexpr\s+const\s+char\s*\*\s*k(\w+)\s*=\s*"([^"]*)"\s*;')
    found = decl.findall(block)
    # every declaration of the block is one the pattern read (none skipped by a changed spelling)
    assert len(found) == block.count("constexpr"), f"{RUNTIME_H}: unparsed declarations in {block!r}"
    out = {name.lower(): value for name, value in found}
    assert len(out) == len(found), f"{RUNTIME_H}: a channel declared twice"
    return out


def test_python_channels_equal_the_cpp_ones():
    cpp = cpp_channels()
    assert cpp, f"{RUNTIME_H}: no channel names found"
    assert paths.CHANNELS == cpp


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
