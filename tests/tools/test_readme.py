"""The README's tables against the code: every REFLEX_* environment variable the C++, Python, shell
or CMake code reads is in the environment-variable table (and the table names none that nothing
reads); the channel table's channels, types, publishers and subscribers are those of the sources."""
from __future__ import annotations

import re
from pathlib import Path

from reflex_tools import paths

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
SCAN = ("services", "calib", "tools", "tests", "lcmtypes", "cmake")
SUFFIXES = {".py", ".cpp", ".h", ".hpp", ".sh", ".cmake", ".txt"}
SCRIPTS = ("tools/netns-run", "Makefile", ".ci/run")

# the ways the code reads an environment variable
READS = [
    re.compile(r'getenv\(\s*"(REFLEX_[A-Z0-9_]+)"'),                                   # C++, os.getenv
    re.compile(r'environ(?:\.get|\.setdefault|\.pop)?\s*[\[(]\s*"(REFLEX_[A-Z0-9_]+)"'),  # Python
    re.compile(r'"(REFLEX_[A-Z0-9_]+)"\s+(?:not\s+)?in\s+os\.environ'),
    re.compile(r'\$\{(REFLEX_[A-Z0-9_]+):?[-=]'),                                        # shell with default
    re.compile(r'\$ENV\{(REFLEX_[A-Z0-9_]+)\}'),                                         # CMake
    re.compile(r'^\s*(REFLEX_[A-Z0-9_]+)\s*\?=', re.M),                                  # make
]


def code_files():
    for top in SCAN:
        for p in (REPO / top).rglob("*"):
            if p.is_file() and p.suffix in SUFFIXES and "__pycache__" not in p.parts:
                yield p
    for s in SCRIPTS:
        if (REPO / s).exists():
            yield REPO / s


def env_reads() -> dict:
    """{variable: [files that read it]}."""
    out: dict = {}
    for p in code_files():
        if p == Path(__file__):
            continue
        text = p.read_text(errors="replace")
        for rx in READS:
            for v in rx.findall(text):
                out.setdefault(v, set()).add(str(p.relative_to(REPO)))
    return out


def readme_table(heading: str) -> list[list[str]]:
    text = README.read_text()
    m = re.search(rf"^## {re.escape(heading)}\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert m, f"{README}: no section '## {heading}'"
    rows = [l for l in m.group(1).splitlines() if l.startswith("|")]
    assert len(rows) > 2, f"{README}: section '{heading}' has no table"
    return [[c.strip() for c in r.strip("|").split("|")] for r in rows[2:]]


def test_every_environment_variable_read_is_in_the_readme_table():
    used = env_reads()
    assert {"REFLEX_KEYS", "REFLEX_DATA_DIR", "REFLEX_LCM_FILTER", "REFLEX_BIN"} <= set(used), sorted(used)
    table = {re.sub(r"`", "", r[0]) for r in readme_table("Environment variables")}
    missing = {v: sorted(f) for v, f in used.items() if v not in table}
    assert not missing, f"read by the code but not in the README's table: {missing}"
    stale = sorted(table - set(used))
    assert not stale, f"in the README's table but read nowhere: {stale}"


def test_the_scan_finds_a_variable_in_each_language(tmp_path):
    """The patterns themselves: one read per language, so a missing row cannot hide behind them."""
    samples = {'std::getenv("REFLEX_A")': "REFLEX_A", 'os.environ.get("REFLEX_B", "1")': "REFLEX_B",
               'os.environ["REFLEX_C"]': "REFLEX_C", 'PY="${REFLEX_D:-python3}"': "REFLEX_D",
               'if(DEFINED $ENV{REFLEX_E})': "REFLEX_E", '"REFLEX_F" in os.environ': "REFLEX_F"}
    for text, var in samples.items():
        assert [v for rx in READS for v in rx.findall(text)] == [var], text


# ---- channels --------------------------------------------------------------------------------

NODE_SOURCES = {"bridge": "services/robot/robot_loop.cpp", "estimator": "services/estimator/estimator_node.cpp",
                "detector": "services/detector/detector_node.cpp", "safety": "services/safety/safety_node.cpp"}


def node_channels(path: Path, verb: str) -> set:
    text = path.read_text()
    calls = re.findall(rf"{verb}\w*\s*\([^;]*?channel::k(\w+)", text)
    return {paths.CHANNELS[c.lower()] for c in calls}


def test_channel_table_matches_the_code():
    rows = readme_table("Channels")
    by = {r[0].strip("`"): r for r in rows}
    assert set(by) == set(paths.CHANNELS.values())
    for ch, (_, typ, rate, pub, subs) in by.items():
        t = re.match(r"`(\w+)`", typ).group(1)
        assert (REPO / "lcmtypes" / f"{t}.lcm").exists(), f"{ch}: type {t} has no lcmtypes/{t}.lcm"
        for svc, src in NODE_SOURCES.items():
            publishes = ch in node_channels(REPO / src, "publish")
            subscribes = ch in node_channels(REPO / src, "subscribe")
            assert publishes == (svc in pub), f"{ch}: README publisher '{pub}', {src} publishes: {publishes}"
            assert subscribes == bool(re.search(rf"\b{svc}\b", subs)), \
                f"{ch}: README subscribers '{subs}', {src} subscribes: {subscribes}"
    # every service publishes its status (services/common/src/runtime.cpp)
    assert paths.CHANNELS["status"] in node_channels(REPO / "services/common/src/runtime.cpp", "publish")
    assert "every service" in by[paths.CHANNELS["status"]][3]
