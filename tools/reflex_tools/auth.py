"""Message authentication, the Python side of services/common/include/reflex/service/auth.h
(docs/security.md): key files (`reflex keys`), signing (the operator's reset, replay) and checking.

Trailer after the LCM encoding, 48 bytes: b"RXA1", source (u8), 3 zero bytes, session (u64 LE),
counter (u64 LE), wall_us (i64 LE, CLOCK_REALTIME), mac = keyed BLAKE2b-128 with the source's key
over channel, b"\\0", message, trailer[0:32]. LCM decoders ignore bytes after a message's fields.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import struct
import tempfile
import time
from pathlib import Path

from .paths import CHANNEL_PUBLISHERS, SOURCES

MAGIC = b"RXA1"
TRAILER = 48
KEY_BYTES = 32
PIPELINE_SOURCES = SOURCES[1:]
# The sources allowed per channel: the publisher column of lcmtypes/channels.txt (the C++
# Authenticator reads the same column from the generated reflex/channels.h).
CHANNEL_SOURCES = {chan: set(pubs) for chan, pubs in CHANNEL_PUBLISHERS.items()}


class KeyError_(ValueError):
    pass


def write_key_file(path: str | Path, sources=PIPELINE_SOURCES, window_ms: int | None = None) -> Path:
    """Writes fresh random keys for `sources`, mode 0600, atomically (never a half-written file)."""
    path = Path(path)
    for s in sources:
        if s not in PIPELINE_SOURCES:
            raise KeyError_(f"unknown source {s!r}: expected one of {', '.join(PIPELINE_SOURCES)}")
    lines = ["# reflex deployment keys (reflex keys): keep secret, mode 0600", ]
    lines += [f"{s:<10} {secrets.token_hex(KEY_BYTES)}" for s in sources]
    if window_ms is not None:
        lines.append(f"window_ms  {int(window_ms)}")
    fd, tmp = tempfile.mkstemp(prefix=".keys-", dir=str(path.parent))
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write("\n".join(lines) + "\n")
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def load_key_file(path: str | Path) -> dict:
    """{'keys': {source: bytes}, 'window_us': int, 'takeover_us': int}; KeyError_ naming file and line."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as e:
        raise KeyError_(f"key file {path}: cannot be read ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise KeyError_(f"key file {path}: is not a regular file")
    if st.st_mode & 0o077:
        raise KeyError_(f"key file {path}: mode {st.st_mode & 0o7777:04o} lets group or others read or write it: "
                        "expected 0600 or 0400 (chmod 600)")
    out = {"keys": {}, "window_us": 2_000_000, "takeover_us": 500_000}
    for ln, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].split()
        if not line:
            continue
        if len(line) != 2:
            raise KeyError_(f"key file {path}:{ln}: expected 'NAME VALUE', got {' '.join(line)!r}")
        name, value = line
        if name in ("window_ms", "takeover_ms"):
            out["window_us" if name == "window_ms" else "takeover_us"] = int(value) * 1000
        elif name in PIPELINE_SOURCES:
            try:
                k = bytes.fromhex(value)
            except ValueError:
                raise KeyError_(f"key file {path}:{ln}: {name}: not a hex key") from None
            if len(k) != KEY_BYTES:
                raise KeyError_(f"key file {path}:{ln}: {name}: expected {2 * KEY_BYTES} hex digits")
            out["keys"][name] = k
        else:
            raise KeyError_(f"key file {path}:{ln}: unknown entry {name!r}")
    return out


def _mac(key: bytes, channel: str, msg: bytes, head: bytes) -> bytes:
    h = hashlib.blake2b(key=key, digest_size=16)
    h.update(channel.encode() + b"\0")
    h.update(msg)
    h.update(head)
    return h.digest()


class Signer:
    """Signs messages as one source; one session per Signer (a process start)."""

    def __init__(self, keys: dict, source: str):
        if source not in keys["keys"]:
            raise KeyError_(f"key file has no key for {source!r}, the source this tool signs as")
        self.key = keys["keys"][source]
        self.src = SOURCES.index(source)
        self.session = secrets.randbits(64)
        self.counter = 0

    def sign(self, channel: str, msg: bytes) -> bytes:
        self.counter += 1
        head = MAGIC + bytes([self.src, 0, 0, 0]) + struct.pack("<QQq", self.session, self.counter,
                                                                 time.time_ns() // 1000)
        return msg + head + _mac(self.key, channel, msg, head)


def split(data: bytes):
    """(message, trailer fields or None): the LCM message without the trailer, and
    {'source', 'session', 'counter', 'wall_us', 'head', 'mac'} if a trailer is present."""
    if len(data) < TRAILER + 8 or data[-TRAILER:-TRAILER + 4] != MAGIC:
        return data, None
    t = data[-TRAILER:]
    session, counter, wall = struct.unpack("<QQq", t[8:32])
    src = SOURCES[t[4]] if t[4] < len(SOURCES) else f"#{t[4]}"
    return data[:-TRAILER], {"source": src, "session": session, "counter": counter, "wall_us": wall,
                             "head": t[:32], "mac": t[32:]}


def verify(keys: dict, channel: str, data: bytes) -> tuple[bool, str]:
    """MAC and source check of one datagram (no freshness state): (ok, why not)."""
    msg, tr = split(data)
    if tr is None:
        return False, "unauthenticated"
    if tr["source"] not in CHANNEL_SOURCES.get(channel, ()):
        return False, f"{tr['source']} may not publish on {channel}"
    key = keys["keys"].get(tr["source"])
    if key is None:
        return False, f"no key for {tr['source']}"
    if not hmac.compare_digest(_mac(key, channel, msg, tr["head"]), tr["mac"]):
        return False, "bad mac"
    return True, ""


class EphemeralKeys:
    """A key file for one simulated run in its own namespace: a private directory (0700) holding
    keys.txt (0600), removed by close()."""

    def __init__(self):
        self.dir = Path(tempfile.mkdtemp(prefix="reflex-keys-"))
        self.path = write_key_file(self.dir / "keys.txt")

    def close(self):
        for p in (self.path,):
            try:
                p.unlink()
            except OSError:
                pass
        try:
            self.dir.rmdir()
        except OSError:
            pass
