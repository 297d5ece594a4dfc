"""`reflex config merge BASE.yaml RESULT.yaml... --out NEW.yaml`: a complete config file (a robot
file, typically) with the keys of calibration results (`reflex-calib dynamics|imu` fragments)
put in, every other key of BASE kept, in BASE's order. The one merge of the project: `reflex
scenario suite --calibrate` writes its robot_calibrated.yaml with it too.

Rules: mappings merge key by key; anything else (a list, a number) in a result replaces BASE's
value whole. A result key BASE does not have is refused, naming the result file and the dotted key
(a typo would otherwise add a key no service reads and leave the real one as it was), and so is a
mapping put where BASE has a value or the other way round. The output is written atomically (a
temporary file renamed over NEW), so it is complete or absent.
"""
from __future__ import annotations

import sys
from pathlib import Path

import yaml

from . import atomic


class MergeError(ValueError):
    pass


def _load(path: Path, what: str) -> dict:
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except OSError as e:
        raise MergeError(f"{path}: cannot read {what} ({e.strerror})") from e
    except yaml.YAMLError as e:
        raise MergeError(f"{path}: not valid YAML ({e})") from e
    if not isinstance(doc, dict):
        raise MergeError(f"{path}: expected a mapping of keys at the top ({what}), got "
                         f"{type(doc).__name__}")
    return doc


def merge(base: dict, result: dict, source: str = "result", prefix: str = "") -> tuple[dict, list[str]]:
    """(base with result's values put in, the dotted keys changed). base is not modified."""
    out = dict(base)   # keeps base's key order; replaced values stay where they were
    changed = []
    for k, v in result.items():
        key = f"{prefix}{k}"
        if k not in base:
            have = ", ".join(map(str, base)) or "none"
            raise MergeError(f"{source}: key '{key}' is not in the base file (typo?); the base has "
                             f"{('under ' + prefix.rstrip('.') + ': ') if prefix else ''}{have}")
        b = base[k]
        if isinstance(b, dict) != isinstance(v, dict):
            raise MergeError(f"{source}: key '{key}': expected "
                             f"{'a mapping' if isinstance(b, dict) else 'a value'} as in the base file, got "
                             f"{'a mapping' if isinstance(v, dict) else type(v).__name__}")
        if isinstance(b, dict):
            out[k], ch = merge(b, v, source, key + ".")
            changed += ch
        else:
            out[k] = v
            if v != b:
                changed.append(key)
    return out, changed


def merge_files(base_path, result_paths, out_path, header: str | None = None, sets=None) -> list[str]:
    """Merges each result file into base in turn and writes out_path atomically; sets: {dotted key:
    value} applied last (e.g. the suite's name). Returns the dotted keys whose value changed."""
    base_path = Path(base_path)
    doc = _load(base_path, "the base file")
    changed = []
    for r in result_paths:
        doc, ch = merge(doc, _load(Path(r), "a result"), source=str(r))
        changed += [c for c in ch if c not in changed]
    for dotted, v in (sets or {}).items():
        parts = dotted.split(".")
        frag = v
        for p in reversed(parts):
            frag = {p: frag}
        doc, ch = merge(doc, frag, source="--set")
        changed += [c for c in ch if c not in changed]
    head = header if header is not None else (
        f"# {base_path.name} with {', '.join(Path(r).name for r in result_paths)} merged in "
        f"(reflex config merge); changed: {', '.join(changed) or 'nothing'}\n")
    atomic.write_text(out_path, head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return changed


def main_config(args) -> int:
    if args.ccmd == "merge":
        try:
            changed = merge_files(args.base, args.results, args.out)
        except MergeError as e:
            print(f"reflex config merge: error: {e}", file=sys.stderr)
            return 2
        print(f"wrote {args.out}: {len(changed)} value(s) changed" + (f" ({', '.join(changed)})" if changed else ""))
        return 0
    return 2
