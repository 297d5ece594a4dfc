"""Plays a recorded log's channels at the recorded pace (x speed), re-signed as the source that
recorded them (authentication, docs/security.md): the recording's own trailers belong to an old
session of another key and are refused by fresh services, as any replayed traffic must be. This is
`reflex replay`'s player in place of lcm-logplayer, which can only send the datagrams verbatim.

  python -m reflex_tools.player [--speed S] [--channels REGEX] LOG     (keys from $REFLEX_KEYS)
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import time

from . import auth
from .logread import LogError, iter_events


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="reflex-player", description=__doc__.split("\n\n")[0])
    ap.add_argument("log")
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--channels", default=".*", help="regex of channels to play")
    ap.add_argument("--lcm-url", default=None)
    a = ap.parse_args(argv)
    if not a.speed > 0:
        print(f"reflex-player: --speed: expected > 0, got {a.speed}", file=sys.stderr)
        return 2
    import lcm

    keys_path = os.environ.get("REFLEX_KEYS")
    if not keys_path:
        print("reflex-player: no key file: set REFLEX_KEYS", file=sys.stderr)
        return 2
    try:
        keys = auth.load_key_file(keys_path)
    except auth.KeyError_ as e:
        print(f"reflex-player: {e}", file=sys.stderr)
        return 2
    signers: dict[str, auth.Signer] = {}
    pat = re.compile(a.channels)
    lc = lcm.LCM(a.lcm_url) if a.lcm_url else lcm.LCM()
    t0_wall = None
    t0_log = None
    n = 0
    try:
        events = list(iter_events(a.log))  # framing checked before anything is played
    except LogError as e:
        print(f"reflex-player: {e}", file=sys.stderr)
        return 2
    for ts, channel, data in events:
        if not pat.fullmatch(channel):
            continue
        srcs = auth.CHANNEL_SOURCES.get(channel)
        if not srcs or len(srcs) != 1:
            continue   # only single-source measurement channels are replayed
        src = next(iter(srcs))
        if src not in signers:
            signers[src] = auth.Signer(keys, src)
        if t0_wall is None:
            t0_wall, t0_log = time.monotonic(), ts
        due = t0_wall + (ts - t0_log) / 1e6 / a.speed
        d = due - time.monotonic()
        if d > 0:
            time.sleep(d)
        msg, _ = auth.split(bytes(data))
        lc.publish(channel, signers[src].sign(channel, msg))
        n += 1
    print(f"reflex-player: {n} messages played", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
