"""The published JSON Schemas (docs/schema/, draft 2020-12) of what the tools write, and their
validation (the `jsonschema` package):
- summary:  a run's summary.json (scenario run, suite and campaign runs, bench-latency runs):
            the analysis, `run` (with `version`: the project version and commit) and `record`;
- analysis: the analysis alone, as `reflex report` writes it (report_summary.json);
- replay:   `reflex replay`'s replay.json.
`python -m reflex_tools.schema FILE...` checks files (the kind from the file name); the tests check
every such file the tools write during a test (tests/conftest.py)."""
from __future__ import annotations

import json
import sys
from functools import lru_cache
from pathlib import Path

from .paths import REPO

SCHEMA_DIR = REPO / "docs" / "schema"
FILES = {"summary": "summary.schema.json", "analysis": "summary.schema.json",
         "replay": "replay.schema.json"}
KIND_OF_FILE = {"summary.json": "summary", "report_summary.json": "analysis", "replay.json": "replay"}


@lru_cache(maxsize=None)
def schema(kind: str) -> dict:
    """The schema of `kind` (summary, analysis, replay); analysis is summary.schema.json's
    $defs/analysis."""
    if kind not in FILES:
        raise ValueError(f"schema kind {kind!r}: expected one of {', '.join(FILES)}")
    doc = json.loads((SCHEMA_DIR / FILES[kind]).read_text())
    if kind == "analysis":
        doc = {"$schema": doc["$schema"], "$defs": doc["$defs"], "$ref": "#/$defs/analysis"}
    return doc


@lru_cache(maxsize=None)
def _validator(kind: str):
    import jsonschema

    s = schema(kind)
    jsonschema.Draft202012Validator.check_schema(s)
    return jsonschema.Draft202012Validator(s)


def errors(doc, kind: str) -> list[str]:
    """The problems of a document against the schema of `kind`: 'path: message', [] when valid."""
    out = []
    for e in sorted(_validator(kind).iter_errors(doc), key=lambda e: list(map(str, e.absolute_path))):
        where = ".".join(str(p) for p in e.absolute_path) or "(top)"
        out.append(f"{where}: {e.message}")
    return out


def _no_constant(name):
    raise ValueError(f"{name} is not JSON (a non-finite number written as {name})")


def check_file(path, kind: str | None = None, strict_json: bool = True) -> list[str]:
    """errors() of a JSON file (kind from its name unless given); strict_json: NaN / Infinity
    (which Python's json writes, and other readers refuse) are problems too."""
    p = Path(path)
    kind = kind or KIND_OF_FILE.get(p.name)
    if kind is None:
        return [f"{p}: no schema for a file named {p.name} (expected one of {', '.join(KIND_OF_FILE)})"]
    try:
        doc = json.loads(p.read_text(), parse_constant=_no_constant if strict_json else None)
    except (OSError, ValueError) as e:
        return [f"{p}: {e}"]
    return [f"{p}: {e}" for e in errors(doc, kind)]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m reflex_tools.schema FILE... (summary.json, report_summary.json, replay.json)",
              file=sys.stderr)
        return 2
    bad = 0
    for f in argv:
        errs = check_file(f)
        bad += bool(errs)
        print("\n".join(errs) if errs else f"{f}: valid")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
