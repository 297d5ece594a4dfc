"""Every summary the tools write during a test is checked against its published JSON Schema
(docs/schema/, tools/reflex_tools/schema.py) when the test ends, whichever test made it (scenario
runs in module fixtures included): a run's summary.json (the ones beside their run.lcmlog; tests
that hand-write partial summaries for a reader leave no log beside them), report_summary.json and
replay.json anywhere under pytest's temporary directories. A file that does not validate fails the
test's teardown with the file and the problems."""
import os
import sys
from pathlib import Path

import pytest

_TOOLS = Path(__file__).resolve().parents[1] / "tools"
if str(_TOOLS) not in sys.path:
    sys.path.insert(0, str(_TOOLS))

_checked: dict = {}     # path -> mtime_ns already validated


def _tool_written(root: Path):
    for d, _, files in os.walk(root):
        for f in files:
            if f in ("report_summary.json", "replay.json") or (f == "summary.json" and "run.lcmlog" in files):
                yield Path(d) / f


@pytest.fixture(autouse=True)
def _summaries_match_schema(tmp_path_factory):
    yield
    try:
        base = tmp_path_factory.getbasetemp()
    except Exception:   # no temporary directory in this session: nothing written
        return
    from reflex_tools import schema

    problems = []
    for p in _tool_written(base):
        try:
            m = p.stat().st_mtime_ns
        except OSError:
            continue
        if _checked.get(p) == m:
            continue
        _checked[p] = m
        problems += schema.check_file(p)
    if problems:
        pytest.fail("summaries that do not match docs/schema/:\n" + "\n".join(problems[:20]), pytrace=False)
