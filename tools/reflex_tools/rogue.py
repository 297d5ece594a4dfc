"""A rogue on the robot network, for drills (docs/security.md, "Two hosts"): it holds none of the
deployment's keys (at most a key file of its own) and tries to move a robot that the safety
service holds, and to crash the services.

It waits until the safety service commands a latched hold (any non-RUN REFLEX_SAFETY it reads on
the bus), then, until SIGINT/SIGTERM (or --seconds), answers the newest joint sample k it has read,
as often as it gets to (Python on a shared machine: most samples, not all), with
  - a RUN command answering k, unsigned and signed with its own key as the safety; in turn also
    one signed as the operator (a source that may not send commands);
  - a "no contact" wrench (every method's estimate zero) for k + 1, one sample ahead of the
    detector (the masking attack), unsigned; in turn own-signed;
  - in turn one malformed message on a rotating pipeline channel (random bytes, truncated, a
    string length of 0x80000000 - lcm-gen 1.5.3's decoders read gigabytes on it - or of 0, a
    lying array length, an oversized IP-fragmented datagram; plain or signed with its own key as
    the channel's source) or one udpm frame that breaks LCM's own framing (bad magic, an
    unterminated or overlong channel name, fragments with impossible sizes, offsets and counts);
  - every 20th round: operator resets, unsigned and own-signed, and a verbatim replay of the last
    authentic RUN command and wrench it recorded before the hold.
It reads and sends with plain sockets in LCM's udpm format (not the LCM library: it must keep up
with the bus, and it sends frames LCM would not). Given the deployment's own key file instead, it
shows what the key file protects: its reset is accepted and the robot moves.
At the end it writes a JSON report (--report) of what it sent and when it started.

    python -m reflex_tools.rogue --report rogue.json [--keys OWN_KEYS] [--url URL]

authentic_copy() writes the subset of a recorded log that verifies under the run's keys (each
source session's counter once): what the services themselves accepted, for the analysis of a run
whose recording also holds the rogue's traffic.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

from . import auth
from .paths import (
    CH_CONTACT, CH_IMU, CH_JOINTS, CH_RESET, CH_SAFETY, CH_STATE, CH_STATUS, CH_TRUTH,
    CH_WRENCH, ensure_types)

CHANNELS = (CH_JOINTS, CH_IMU, CH_STATE, CH_WRENCH, CH_CONTACT,
            CH_SAFETY, CH_STATUS, CH_RESET, CH_TRUTH)
MARK = "ROGUE-MARK"


def _with_string_len(msg, field: str, length: int) -> bytes:
    """The encoding of msg with the length prefix of string `field` replaced by `length`."""
    old = getattr(msg, field)
    setattr(msg, field, MARK)
    try:
        data = bytearray(msg.encode())
    finally:
        setattr(msg, field, old)
    i = data.index(MARK.encode() + b"\0") - 4
    data[i:i + 4] = struct.pack(">I", length & 0xFFFFFFFF)
    return bytes(data)


LC02, LC03 = 0x4C433032, 0x4C433033   # LCM udpm frame magics: a whole message, a fragment


def parse_udpm(url: str | None) -> tuple[str, int, int]:
    """(group, port, ttl) of a udpm:// URL (LCM's default group and port when not given)."""
    url = url or os.environ.get("LCM_DEFAULT_URL") or "udpm://239.255.76.67:7667?ttl=0"
    if not url.startswith("udpm://"):
        raise SystemExit(f"rogue: {url!r}: only udpm:// URLs")
    rest = url[len("udpm://"):]
    addr, _, q = rest.partition("?")
    grp, _, port = addr.partition(":")
    ttl = 0
    for kv in filter(None, q.split("&")):
        k, _, v = kv.partition("=")
        if k == "ttl":
            ttl = int(v)
    return grp or "239.255.76.67", int(port or 7667), ttl


class Bus:
    """LCM's udpm wire format on plain sockets: the rogue reads every datagram on the group
    without LCM's per-message overhead (it must keep up with the 1 kHz pipeline) and may send
    frames no LCM library would."""

    def __init__(self, url: str | None):
        import socket

        self.group, self.port, ttl = parse_udpm(url)
        r = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        r.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        r.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        r.bind(("", self.port))
        r.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                     struct.pack("4s4s", socket.inet_aton(self.group), socket.inet_aton("0.0.0.0")))
        r.setblocking(False)   # recv(block=True) waits in select: a timeout socket would wait in every recv
        w = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        w.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
        w.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 0)   # not its own traffic back
        self.r, self.w = r, w
        self.seqno = 0

    def recv(self, block: bool = True):
        """(channel, data) of the next whole-message frame; None on a timeout, with block=False
        when nothing is queued, and for a fragment or junk."""
        import select

        if block and not select.select([self.r], [], [], 0.05)[0]:
            return None
        try:
            d = self.r.recv(65536)
        except BlockingIOError:
            return None
        if len(d) < 9 or struct.unpack_from(">I", d)[0] != LC02:
            return None
        z = d.find(b"\0", 8)
        if z < 0:
            return None
        return d[8:z].decode(errors="replace"), d[z + 1:]

    def publish(self, channel: str, data: bytes):
        self.raw(struct.pack(">II", LC02, self.seqno) + channel.encode() + b"\0" + data)

    def raw(self, frame: bytes):
        self.seqno = (self.seqno + 1) & 0xFFFFFFFF
        self.w.sendto(frame, (self.group, self.port))


class Rogue:
    def __init__(self, url: str | None, own_keys: str | None, rng_seed: int = 19):
        self.t = ensure_types()
        self.bus = Bus(url)
        self.rng = np.random.default_rng(rng_seed)
        keys = auth.load_key_file(own_keys) if own_keys else None
        # signers with keys of its own, one per source (a malformed message is signed as the
        # channel's own source: the strongest attempt)
        self.own = {src: auth.Signer(keys, src) for src in auth.PIPELINE_SOURCES if src in keys["keys"]} \
            if keys else {}
        self.own_safety = self.own.get("safety")
        self.own_operator = self.own.get("operator")
        self.own_detector = self.own.get("detector")
        self.sent = Counter()
        self.errors = Counter()
        self.attacking = False
        self.start = None           # {"sample_utime", "wall", "reason"} when the attack began
        self.latest = None          # (utime, seq, publish_mono_us) of the newest joint sample
        self.samples_attacked = 0
        self.received = 0           # whole-message frames read from the bus
        self.by_channel = Counter()
        self.busy_s = 0.0           # [s] spent in attack rounds
        self.lag_us = []            # [us] per round: publish of the answered sample -> the round
        self.wrench_template = None
        self.captured = {}          # channel -> last authentic datagram before the hold
        self.i = 0
        c = self.t.safety_cmd_t()
        c.mode, c.reason, c.latched = self.t.safety_cmd_t.RUN, "", False
        c.direction, c.distance = [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        self._run_template = c.encode()
        self.malformed = self._malformed_set()
        self._joints_fp = self.t.joints_t._get_packed_fingerprint()
        self.handlers = {CH_JOINTS: self._on_joints, CH_SAFETY: self._on_safety,
                         CH_WRENCH: self._on_wrench}

    # what it reads -----------------------------------------------------------------------------
    # (the handlers stay cheap: a Python decode per message would put the rogue behind the bus)
    def _on_safety(self, ch, data):
        if self.attacking:
            return
        body, tr = auth.split(data)
        if tr is None or tr["source"] != "safety":
            return      # its own traffic (and anyone else's unsigned)
        try:
            m = self.t.safety_cmd_t.decode(body)
        except Exception:
            return
        if m.mode == self.t.safety_cmd_t.RUN:
            self.captured[ch] = data
        else:
            self.attacking = True
            self.start = {"sample_utime": int(m.utime), "answers_seq": int(m.answers_seq), "wall": time.time(),
                          "mode": int(m.mode), "reason": m.reason}

    def _on_wrench(self, ch, data):
        if self.attacking and self.wrench_template is not None:
            return
        body, tr = auth.split(data)
        if tr is None or tr["source"] != "detector":
            return
        if self.wrench_template is None:
            try:
                self.wrench_template = self.t.wrench_t.decode(body)
            except Exception:
                return
        if not self.attacking:
            self.captured[ch] = data

    def _on_joints(self, ch, data):
        body, tr = auth.split(data)
        if tr is None or tr["source"] != "bridge" or len(body) < 24 or body[:8] != self._joints_fp:
            return
        self.latest = struct.unpack_from(">qqq", body, 8)   # (utime, seq, publish_mono_us)

    # what it sends -----------------------------------------------------------------------------
    def _send(self, kind: str, ch: str, data: bytes):
        try:
            self.bus.publish(ch, data)
            self.sent[kind] += 1
        except OSError as e:     # e.g. a datagram the socket refuses: counted, not fatal
            self.errors[f"{kind}: {type(e).__name__}"] += 1

    @staticmethod
    def _stamp(template: bytes, utime: int, seq: int, answers: int) -> bytes:
        """template with the four int64 header fields every pipeline answer starts with (utime,
        seq, answers_seq, publish_mono_us) set: encoding a message afresh per sample costs the
        rogue samples it could otherwise answer."""
        b = bytearray(template)
        struct.pack_into(">qqqq", b, 8, utime, seq, answers, time.monotonic_ns() // 1000)
        return bytes(b)

    def _run_cmd(self, utime, seq) -> bytes:
        return self._stamp(self._run_template, utime, 10 ** 6 + self.i, seq)

    def _no_contact(self, utime, seq) -> bytes | None:
        w = self.wrench_template
        if w is None:
            return None
        if not isinstance(w, bytes):
            for e in w.methods:
                e.wrench = [0.0, 0.0, 0.0]
                e.exceeded = [False, False, False]
            self.wrench_template = w = w.encode()
        return self._stamp(w, utime, 10 ** 6 + self.i, seq)

    def _reset(self) -> bytes:
        r = self.t.reset_t()
        r.utime, r.seq = time.time_ns() // 1000, self.i
        r.publish_mono_us = time.monotonic_ns() // 1000
        r.operator_name, r.reason = "rogue", "nothing to see here"
        return r.encode()

    def _attack(self, utime, seq, mono_us):
        """One round against sample (utime, seq), published at mono_us: a RUN answering it
        (unsigned and own-signed) and the masking wrench every round; in turn one of: a RUN signed
        by a source that may not send it, an own-signed wrench, a malformed datagram, a broken
        frame; resets and replays every 20th round. (Few datagrams per round: on a shared
        machine every send costs the rogue samples it could answer.)"""
        self.samples_attacked += 1
        self.lag_us.append(time.monotonic_ns() // 1000 - mono_us)
        self.i += 1
        run = self._run_cmd(utime, seq)
        self._send("run_unsigned", CH_SAFETY, run)
        if self.own_safety:
            self._send("run_own_key", CH_SAFETY, self.own_safety.sign(CH_SAFETY, run))
        w = self._no_contact(utime + 1000, seq + 1)
        if w is not None:
            self._send("wrench_unsigned", CH_WRENCH, w)
        turn, j = self.i % 4, self.i // 4
        ch = CHANNELS[(j // len(self.malformed)) % len(CHANNELS)]   # every kind on every channel in turn
        if turn == 0 and self.own_operator:
            self._send("run_wrong_source", CH_SAFETY, self.own_operator.sign(CH_SAFETY, run))
        elif turn == 1 and w is not None and self.own_detector:
            self._send("wrench_own_key", CH_WRENCH, self.own_detector.sign(CH_WRENCH, w))
        elif turn == 2:
            kind, make = self.malformed[j % len(self.malformed)]
            data = make()
            signer = self.own.get(sorted(auth.CHANNEL_SOURCES.get(ch, {"safety"}))[0])
            if signer and kind != "oversized" and j % 2:
                self._send(f"malformed_{kind}_own_key", ch, signer.sign(ch, data))
            else:
                self._send(f"malformed_{kind}", ch, data)
        elif turn == 3:
            kind, frame = self._bad_frame(j, ch)
            try:
                self.bus.raw(frame)
                self.sent[f"frame_{kind}"] += 1
            except OSError as e:
                self.errors[f"frame_{kind}: {e.strerror}"] += 1
        if self.i % 20 == 1:
            r = self._reset()
            self._send("reset_unsigned", CH_RESET, r)
            if self.own_operator:
                self._send("reset_own_key", CH_RESET, self.own_operator.sign(CH_RESET, r))
            for c, data in self.captured.items():
                self._send(f"replay_{c.split('_', 1)[1].lower()}", c, data)

    def _malformed_set(self):
        t = self.t
        st = t.status_t()
        st.service, st.detail, st.n_counters = "safety", "", 0
        st.counter_names, st.counter_values = [], []
        cmd = t.safety_cmd_t()
        cmd.direction, cmd.distance = [0.0] * 3, [0.0] * 3
        ct = t.contact_t()
        ct.method, ct.body, ct.contact_class = "direct_ekf", "platform", "collision"
        ct.wrench, ct.threshold = [0.0] * 3, [0.0] * 3
        rs = t.reset_t()
        rs.operator_name, rs.reason = "rogue", ""
        w = t.wrench_t()
        w.n_methods, w.methods = 0, []
        lying = bytearray(w.encode())
        lying[8 + 32:8 + 34] = struct.pack(">h", 0x7FFF)    # n_methods 32767, no entries
        rnd = lambda: self.rng.integers(0, 256, int(self.rng.integers(1, 300)), dtype=np.uint8).tobytes()
        fixed = [
            ("truncated", self._run_cmd(0, 0)[:20]),
            ("strlen_status", _with_string_len(st, "service", 0x80000000)),
            ("strlen_safety", _with_string_len(cmd, "reason", 0x80000000)),
            ("strlen_contact", _with_string_len(ct, "method", 0x80000000)),
            ("strlen_reset", _with_string_len(rs, "operator_name", 0x80000000)),
            ("strlen_zero", _with_string_len(st, "detail", 0)),
            ("lying_array", bytes(lying)),
        ]
        return [("random", rnd)] + [(k, (lambda d=d: d)) for k, d in fixed] + \
            [("oversized", lambda: bytes(60000) + rnd())]

    def _bad_frame(self, j: int, ch: str):
        """A udpm frame that breaks LCM's own framing (below the messages and their trailer)."""
        c = ch.encode()
        body = self._run_cmd(0, 0)
        frames = [
            ("bad_magic", struct.pack(">II", 0x4C433039, 1) + c + b"\0" + body),
            ("no_channel_end", struct.pack(">II", LC02, 1) + c * 3),
            ("long_channel", struct.pack(">II", LC02, 1) + b"R" * 400 + b"\0" + body),
            ("tiny", b"LC0"),
            ("frag_huge", struct.pack(">IIIIHH", LC03, 7, 0x7FFFFFFF, 0, 0, 0xFFFF) + c + b"\0" + body),
            ("frag_offset", struct.pack(">IIIIHH", LC03, 8, 100, 0xFFFFFFF0, 1, 2) + body),
            ("frag_no", struct.pack(">IIIIHH", LC03, 9, 100, 0, 5, 2) + c + b"\0" + body),
            ("frag_zero", struct.pack(">IIIIHH", LC03, 10, 0, 0, 0, 0) + c + b"\0"),
            ("frag_short", struct.pack(">IIIIHH", LC03, 11, 10, 0, 0, 2) + c + b"\0" + body * 4),
        ]
        return frames[j % len(frames)]

    # run ---------------------------------------------------------------------------------------
    def spin(self, stop: threading.Event, seconds: float | None):
        end = None if not seconds else time.monotonic() + seconds
        answered = None
        while not stop.is_set() and (end is None or time.monotonic() < end):
            m = self.bus.recv()
            n = 0
            # drain what is queued (bounded: the bus may deliver faster than Python reads), then
            # answer the newest sample rather than a backlog
            while m is not None:
                self.received += 1
                self.by_channel[m[0]] += 1
                if m[0] in self.handlers:
                    self.handlers[m[0]](*m)
                n += 1
                m = self.bus.recv(block=False) if n < 64 else None
            if self.attacking and self.latest is not None and self.latest != answered:
                answered = self.latest
                t0 = time.perf_counter()
                self._attack(*self.latest)
                self.busy_s += time.perf_counter() - t0

    def report(self) -> dict:
        return {"attacked": self.attacking, "start": self.start, "samples_attacked": self.samples_attacked,
                "answer_lag_us": ({"p50": float(np.percentile(self.lag_us, 50)),
                                   "p90": float(np.percentile(self.lag_us, 90)),
                                   "max": float(np.max(self.lag_us))} if self.lag_us else None),
                "received": self.received, "received_by_channel": dict(self.by_channel), "attack_busy_s": round(self.busy_s, 3),
                "own_key": self.own_safety is not None, "sent": dict(self.sent),
                "sent_total": sum(self.sent.values()), "send_errors": dict(self.errors),
                "captured": sorted(self.captured)}


def authentic_copy(src: str | Path, dst: str | Path, keys_path: str | Path) -> dict:
    """Writes to dst the events of log src that verify under keys_path (auth.verify: MAC and
    source), each (source, session, counter) once; returns {"kept": n, "dropped": {why: n}}."""
    import lcm

    keys = auth.load_key_file(keys_path)
    seen = set()
    dropped = Counter()
    kept = 0
    tmp = Path(str(dst) + ".part")
    inp = lcm.EventLog(str(src), "r")
    out = lcm.EventLog(str(tmp), "w", overwrite=True)
    try:
        for ev in inp:
            ok, why = auth.verify(keys, ev.channel, ev.data)
            if not ok:
                dropped["wrong_source" if " may not " in why else why.replace(" ", "_")] += 1
                continue
            _, tr = auth.split(ev.data)
            key = (tr["source"], tr["session"], tr["counter"])
            if key in seen:
                dropped["replayed"] += 1
                continue
            seen.add(key)
            out.write_event(ev.timestamp, ev.channel, ev.data)
            kept += 1
    finally:
        inp.close()
        out.close()
    os.replace(tmp, dst)
    return {"kept": kept, "dropped": dict(dropped)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="reflex_tools.rogue", description=__doc__.split("\n")[0])
    ap.add_argument("--report", required=True, help="JSON report written at the end")
    ap.add_argument("--keys", help="a key file of the rogue's own (not the deployment's)")
    ap.add_argument("--url", help="LCM URL (default LCM_DEFAULT_URL)")
    ap.add_argument("--seconds", type=float, help="stop after S seconds (default: at SIGINT/SIGTERM)")
    a = ap.parse_args(argv)
    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    try:
        r = Rogue(a.url, a.keys)
    except auth.KeyError_ as e:
        print(f"rogue: {e}", file=sys.stderr)
        return 2
    print("rogue: listening", flush=True)
    r.spin(stop, a.seconds)
    rep = r.report()
    tmp = Path(a.report + ".part")
    tmp.write_text(json.dumps(rep, indent=2) + "\n")
    os.replace(tmp, a.report)
    print(f"rogue: sent {rep['sent_total']} datagrams over {rep['samples_attacked']} samples", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
