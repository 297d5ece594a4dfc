"""`reflex keys` (deployment key file) and `reflex reset` (the operator's authenticated reset).
docs/security.md says what is authenticated and what an attacker on the network can and cannot do.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from . import auth
from .paths import CH_RESET, CH_STATUS, ensure_types


def main_keys(args) -> int:
    out = Path(args.out)
    if out.exists() and not args.force:
        print(f"reflex keys: {out} exists (use --force to replace it)", file=sys.stderr)
        return 2
    sources = args.only.split(",") if args.only else auth.PIPELINE_SOURCES
    try:
        auth.write_key_file(out, sources, window_ms=args.window_ms)
    except (auth.KeyError_, OSError) as e:
        print(f"reflex keys: {e}", file=sys.stderr)
        return 2
    print(f"reflex keys: wrote {out} (mode 0600) with keys for {', '.join(sources)}")
    return 0


def send_reset(url: str | None, keys_path: str, operator_name: str, reason: str, timeout_s: float = 2.0):
    """Publishes one signed reset_t and waits for the safety's status that answers it.
    Returns (accepted: bool | None (no answer), the safety's detail)."""
    import lcm

    t = ensure_types()
    keys = auth.load_key_file(keys_path)
    signer = auth.Signer(keys, "operator")
    lc = lcm.LCM(url) if url else lcm.LCM()
    answer = {}

    def on_status(ch, data):
        try:
            m = t.status_t.decode(auth.split(data)[0])
        except Exception:
            return
        ok, _ = auth.verify(keys, ch, data) if keys["keys"].get("safety") else (True, "")
        if ok and m.service == "safety" and f"reset by '{operator_name}'" in m.detail:
            answer["detail"] = m.detail

    lc.subscribe(CH_STATUS, on_status)
    r = t.reset_t()
    r.utime = time.time_ns() // 1000
    r.seq = 0
    r.publish_mono_us = time.monotonic_ns() // 1000
    r.operator_name = operator_name
    r.reason = reason
    lc.publish(CH_RESET, signer.sign(CH_RESET, r.encode()))
    end = time.monotonic() + timeout_s
    while "detail" not in answer and time.monotonic() < end:
        lc.handle_timeout(50)
    if "detail" not in answer:
        return None, ""
    return " accepted" in answer["detail"], answer["detail"]


def main_reset(args) -> int:
    keys = args.keys or os.environ.get("REFLEX_KEYS")
    if not keys:
        print("reflex reset: no key file: pass --keys FILE (with the operator's key) or set REFLEX_KEYS",
              file=sys.stderr)
        return 2
    try:
        ok, detail = send_reset(args.lcm_url, keys, args.operator, args.reason, args.timeout)
    except auth.KeyError_ as e:
        print(f"reflex reset: {e}", file=sys.stderr)
        return 2
    if ok is None:
        print(f"reflex reset: no answer from the safety service within {args.timeout:g} s", file=sys.stderr)
        return 3
    print(detail)
    return 0 if ok else 1
