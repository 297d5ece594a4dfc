"""Reads a recorded LCM log (lcm-logger format) into numpy arrays, one table per channel.

Malformed or foreign messages (wrong fingerprint, truncated) are counted per channel and skipped,
as the services do. Messages answering the same sample twice keep the first copy.

The event framing is read here, not by lcm.EventLog: its C reader trusts each event's length fields
(a data length of 0x7fffffff overflows its allocation and the process dies). Every length is checked
against the file size before anything is read, and a file that is not a complete LCM log is refused
with LogError naming the file and what is wrong: missing, empty, not an LCM log, corrupt at byte N,
truncated at byte N. A truncated last event (a recording cut short by a crash) is an error unless
the caller allows it (`reflex report --allow-truncated`); the complete events before it are then
used and Log.truncated says what was dropped.
"""
from __future__ import annotations

import mmap
import os
import stat
import struct
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from .paths import (
    CH_CONTACT, CH_IMU, CH_JOINTS, CH_RESET, CH_SAFETY, CH_STATE, CH_STATUS, CH_TRUTH,
    CH_WRENCH, ensure_types)

def mode_names() -> dict:
    """safety_cmd_t mode -> name, from the message type's own constants (lcmtypes/safety_cmd_t.lcm:
    the one definition; the C++ side static_asserts core::SafetyMode against the same constants)."""
    t = ensure_types().safety_cmd_t
    return {v: k for k, v in vars(t).items() if k.isupper() and isinstance(v, int)}

# lcm-logger's event framing (big-endian): sync word, event number, timestamp [us], channel length,
# data length, then the channel name and the data.
SYNC = 0xEDA1DA01
SYNC_BYTES = SYNC.to_bytes(4, "big")
_HEADER = struct.Struct(">Iqqii")
MAX_CHANNEL_LEN = 999     # lcm's own reader refuses longer channel names too


class InputError(Exception):
    """An input file a tool refuses; the message names the file and what is wrong (one line)."""


class LogError(InputError):
    """A log file that is missing, empty, not an LCM log, corrupt, truncated, or lacks what the
    tool needs. kind: missing | empty | not_lcm | corrupt | truncated | foreign."""

    def __init__(self, msg: str, kind: str):
        super().__init__(msg)
        self.kind = kind


def check_input_file(path, what: str = "a file") -> int:
    """Size of `path` [bytes]; LogError unless it is an existing, readable regular file (`what`,
    e.g. "an LCM log file", says in the message what was expected)."""
    p = str(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise LogError(f"{p}: no such file (expected {what})", "missing") from None
    except OSError as e:
        raise LogError(f"{p}: cannot read: {e.strerror}", "missing") from None
    if stat.S_ISDIR(st.st_mode):
        raise LogError(f"{p}: is a directory, not {what}", "missing")
    if not stat.S_ISREG(st.st_mode):
        raise LogError(f"{p}: not a regular file (expected {what})", "missing")
    if not os.access(p, os.R_OK):
        raise LogError(f"{p}: cannot read: permission denied", "missing")
    return st.st_size


def _show(b: bytes) -> str:
    return repr(bytes(b[:16]))


def iter_events(path, allow_truncated: bool = False, info: dict | None = None):
    """Yields (timestamp_us, channel, data) of every event of an LCM log file, checking the framing
    first (LogError otherwise). With allow_truncated an incomplete last event ends the iteration
    and info["truncated"] describes it; info["events"], info["size"] are filled in as well."""
    p = str(path)
    size = check_input_file(p, "an LCM log file")
    info = {} if info is None else info
    info.update(size=size, events=0, truncated=None)
    if size == 0:
        raise LogError(f"{p}: empty file (0 bytes), not an LCM log", "empty")
    with open(p, "rb") as f:
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        off, k, hn = 0, 0, _HEADER.size
        while off < size:
            rem = size - off
            head = mm[off:off + min(4, rem)]
            if head != SYNC_BYTES[:len(head)]:
                if off == 0:
                    raise LogError(f"{p}: not an LCM log (no event sync word 0xEDA1DA01 at byte 0; "
                                   f"starts with {_show(mm[:16])})", "not_lcm")
                raise LogError(f"{p}: corrupt at byte {off}: {rem} bytes after event {k - 1} are not "
                               f"an LCM event (no sync word; {_show(mm[off:off + 16])})", "corrupt")
            if rem < hn:
                why = f"an incomplete event header ({rem} of {hn} bytes)"
                cut = (off, why)
            else:
                _, _, ts, cl, dl = _HEADER.unpack_from(mm, off)
                if not 0 < cl <= MAX_CHANNEL_LEN:
                    raise LogError(f"{p}: corrupt at byte {off}: event {k} has channel length {cl} "
                                   f"(expected 1..{MAX_CHANNEL_LEN})", "corrupt")
                if dl < 0:
                    raise LogError(f"{p}: corrupt at byte {off}: event {k} has data length {dl}",
                                   "corrupt")
                end = off + hn + cl + dl
                cut = None
                if end > size:
                    # the file ends inside this event: a cut recording, unless more events follow
                    # (then the length field itself is wrong)
                    nxt = mm.find(SYNC_BYTES, off + hn)
                    if nxt != -1:
                        raise LogError(f"{p}: corrupt at byte {off}: event {k} claims {cl} + {dl} "
                                       f"bytes, beyond the end of the file ({rem - hn} left), yet "
                                       f"another event starts at byte {nxt}", "corrupt")
                    cut = (off, f"event {k} claims {cl} + {dl} bytes, only {rem - hn} remain")
            if cut is not None:
                at, why = cut
                msg = (f"{p}: truncated at byte {at}: {why} (a recording cut short?); "
                       f"{k} complete events before it")
                if not allow_truncated or k == 0:
                    raise LogError(msg, "truncated")
                info["truncated"] = {"at_byte": at, "complete_events": k, "dropped_bytes": rem,
                                     "message": msg}
                break
            raw = mm[off + hn:off + hn + cl]
            try:
                ch = raw.decode("ascii")
            except UnicodeDecodeError:
                ch = ""
            if not ch.isprintable() or not ch:
                raise LogError(f"{p}: corrupt at byte {off}: event {k}'s channel name is not text "
                               f"({_show(raw)})", "corrupt")
            data = mm[off + hn + cl:end]
            off = end
            k += 1
            info["events"] = k
            yield ts, ch, data
    finally:
        mm.close()


@dataclass
class MethodSeries:
    seq: np.ndarray         # answered sample k
    utime: np.ndarray       # [us]
    wrench: np.ndarray      # (N, 3) [N, N, Nm]
    threshold: np.ndarray   # (N, 3) [N, N, Nm] as the detector had it


@dataclass
class Log:
    path: str = ""
    counts: dict = field(default_factory=dict)          # channel -> decoded messages
    malformed: dict = field(default_factory=dict)       # channel -> undecodable messages
    duplicates: dict = field(default_factory=dict)      # channel -> repeated answers_seq
    joints: dict = field(default_factory=dict)          # seq, utime, publish_mono_us, tau_m
    imu: dict = field(default_factory=dict)             # seq, utime, publish_mono_us
    truth: dict = field(default_factory=dict)           # seq, utime, xd, xdd, wext, force, bodies
    state: dict = field(default_factory=dict)           # seq(answers), utime, xdd_ekf, xdd_numeric, flags, filter_kind, n_states
    methods: dict = field(default_factory=dict)         # method -> MethodSeries
    wrench_mono: dict = field(default_factory=dict)     # seq, publish_mono_us of wrench_t
    safety: dict = field(default_factory=dict)          # seq(answers), utime, mode, reason, latched, mono
    contacts: list = field(default_factory=list)        # contact_t events as dicts
    status: dict = field(default_factory=dict)          # service -> last status as dict
    status_states: dict = field(default_factory=dict)   # service -> list of (utime, state, detail)
    events: dict = field(default_factory=dict)          # channel -> events in the file (any content)
    size: int = 0                                       # [bytes] file size
    truncated: dict | None = None                       # incomplete last event dropped (allow_truncated)


def _status_dict(m):
    return {
        "utime": m.utime,
        "state": m.state,
        "detail": m.detail,
        "counters": dict(zip(m.counter_names, m.counter_values)),
        "cycle_time_us_max": m.cycle_time_us_max,
        "overruns": m.overruns,
    }


def _arr(rows, n=None):
    if not rows:
        return np.zeros((0,) if n is None else (0, n))
    return np.asarray(rows, dtype=float)


def _decoders() -> dict:
    """channel -> generated Python type."""
    t = ensure_types()
    return {CH_JOINTS: t.joints_t, CH_IMU: t.imu_t, CH_STATE: t.state_t,
            CH_WRENCH: t.wrench_t, CH_CONTACT: t.contact_t, CH_SAFETY: t.safety_cmd_t,
            CH_TRUTH: t.truth_t, CH_STATUS: t.status_t, CH_RESET: t.reset_t}


def read_log(path: str, allow_truncated: bool = False) -> Log:
    """The log's tables. LogError (naming the file) if it is missing, empty, not an LCM log,
    corrupt, or truncated (unless allow_truncated: see the module's note). Which channels a tool
    needs is its own check (require_channels)."""
    decoders = _decoders()
    log = Log(path=str(path))
    info: dict = {}
    counts = defaultdict(int)
    bad = defaultdict(int)
    dup = defaultdict(int)
    seen = defaultdict(set)
    J = defaultdict(list)
    I = defaultdict(list)
    T = defaultdict(list)
    S = defaultdict(list)
    W = defaultdict(lambda: defaultdict(list))
    WM = defaultdict(list)
    C = defaultdict(list)

    def first(ch, key):
        if key in seen[ch]:
            dup[ch] += 1
            return False
        seen[ch].add(key)
        return True

    events = defaultdict(int)
    for _, ch, data in iter_events(path, allow_truncated, info):
        events[ch] += 1
        dec = decoders.get(ch)
        if dec is None:
            counts[ch] += 1
            continue
        try:
            m = dec.decode(data)
        except Exception:
            bad[ch] += 1
            continue
        counts[ch] += 1
        if ch == CH_JOINTS:
            if first(ch, m.seq):
                J["seq"].append(m.seq); J["utime"].append(m.utime); J["mono"].append(m.publish_mono_us)
                J["tau_m"].append(list(m.tau_m_Nm)); J["q_a"].append(list(m.q_a_rad))
        elif ch == CH_IMU:
            if first(ch, m.seq):
                I["seq"].append(m.seq); I["utime"].append(m.utime); I["mono"].append(m.publish_mono_us)
                I["f"].append(list(m.f_S_mps2)); I["omega"].append(list(m.omega_S_radps))
        elif ch == CH_TRUTH:
            if first(ch, m.seq):
                T["seq"].append(m.seq); T["utime"].append(m.utime)
                T["x"].append(list(m.x_E)); T["xd"].append(list(m.xd_E)); T["xdd"].append(list(m.xdd_E))
                T["wext"].append(list(m.wrench_ext_x)); T["force"].append(m.contact_force_n)
                T["force_window"].append(m.contact_force_window_n)
                T["bodies"].append(list(m.bodies)); T["loop_err"].append(m.loop_closure_err_m)
        elif ch == CH_STATE:
            if first(ch, m.answers_seq):
                S["seq"].append(m.answers_seq); S["utime"].append(m.utime); S["mono"].append(m.publish_mono_us)
                S["xdd_ekf"].append(list(m.xdd_ekf)); S["xdd_numeric"].append(list(m.xdd_numeric))
                S["flags"].append(m.flags); S["imu_fresh"].append(bool(m.imu_fresh))
                S["imu_seq"].append(m.imu_seq)
                S["filter_kind"].append(m.filter_kind); S["n_states"].append(m.n_states)
        elif ch == CH_WRENCH:
            if first(ch, m.answers_seq):
                WM["seq"].append(m.answers_seq); WM["mono"].append(m.publish_mono_us)
                for e in m.methods:
                    d = W[e.method]
                    d["seq"].append(m.answers_seq); d["utime"].append(m.utime)
                    d["wrench"].append(list(e.wrench)); d["threshold"].append(list(e.threshold))
        elif ch == CH_SAFETY:
            if first(ch, m.answers_seq):
                C["seq"].append(m.answers_seq); C["utime"].append(m.utime); C["mode"].append(m.mode)
                C["reason"].append(m.reason); C["latched"].append(bool(m.latched))
                C["mono"].append(m.publish_mono_us)
        elif ch == CH_CONTACT:
            log.contacts.append({
                "utime": m.utime, "seq": m.answers_seq, "method": m.method, "primary": bool(m.primary),
                "axis": m.axis, "wrench": list(m.wrench), "threshold": list(m.threshold),
                "body": m.body, "body_confidence": m.body_confidence,
                "contact_class": m.contact_class, "class_confidence": m.class_confidence,
            })
        elif ch == CH_STATUS:
            log.status[m.service] = _status_dict(m)
            lst = log.status_states.setdefault(m.service, [])
            if not lst or lst[-1][1] != m.state or lst[-1][2] != m.detail:
                lst.append((m.utime, m.state, m.detail))

    def np_i(lst):
        return np.asarray(lst, dtype=np.int64)

    def sort_by_seq(d, keys_float, keys_obj=()):
        if not d.get("seq"):
            return {"seq": np.zeros(0, dtype=np.int64), "utime": np.zeros(0, dtype=np.int64)}
        seq = np_i(d["seq"])
        order = np.argsort(seq, kind="stable")
        out = {"seq": seq[order], "utime": np_i(d["utime"])[order]}
        for k in keys_float:
            out[k] = np.asarray(d[k], dtype=float)[order]
        for k in keys_obj:
            out[k] = [d[k][i] for i in order]
        return out

    log.joints = sort_by_seq(J, ["mono", "tau_m", "q_a"])
    log.imu = sort_by_seq(I, ["mono", "f", "omega"])
    log.truth = sort_by_seq(T, ["x", "xd", "xdd", "wext", "force", "force_window", "loop_err"], ["bodies"])
    log.state = sort_by_seq(S, ["xdd_ekf", "xdd_numeric", "flags", "imu_fresh", "imu_seq", "mono",
                                "filter_kind", "n_states"])
    log.safety = sort_by_seq(C, ["mode", "latched", "mono"], ["reason"])
    log.wrench_mono = sort_by_seq({**WM, "utime": WM.get("seq", [])}, ["mono"])
    for name, d in W.items():
        s = sort_by_seq(d, ["wrench", "threshold"])
        log.methods[name] = MethodSeries(s["seq"], s["utime"], s["wrench"].reshape(-1, 3),
                                         s["threshold"].reshape(-1, 3))
    log.counts = dict(counts)
    log.malformed = dict(bad)
    log.duplicates = dict(dup)
    log.events = dict(events)
    log.size = info["size"]
    log.truncated = info["truncated"]
    return log


def scan_log(path: str, channels=(), allow_truncated: bool = False) -> Log:
    """The framing check of read_log without reading the tables (fast: for a tool's input check
    before it starts anything): Log.events per channel, and for each of `channels` whether one of
    its messages decodes (Log.counts 1, else Log.malformed counts the failures)."""
    types = _decoders()
    log = Log(path=str(path))
    info: dict = {}
    events = defaultdict(int)
    todo = {ch: types[ch] for ch in channels if ch in types}
    for _, ch, data in iter_events(path, allow_truncated, info):
        events[ch] += 1
        dec = todo.get(ch)
        if dec is None:
            continue
        try:
            dec.decode(data)
        except Exception:
            log.malformed[ch] = log.malformed.get(ch, 0) + 1
            continue
        log.counts[ch] = 1
        del todo[ch]
    log.events = dict(events)
    log.size = info["size"]
    log.truncated = info["truncated"]
    return log


def require_channels(log: Log, channels, purpose: str):
    """LogError unless the log has REFLEX_* channels and a decodable message on each of
    `channels` (`purpose` says what they are needed for, in the message)."""
    ours = {c: n for c, n in log.events.items() if c.startswith("REFLEX_")}
    if not ours:
        other = sorted(log.events.items(), key=lambda kv: -kv[1])
        names = ", ".join(f"{c} ({n})" for c, n in other[:4]) + (", ..." if len(other) > 4 else "")
        raise LogError(f"{log.path}: no REFLEX_* channels (a valid LCM log of {sum(log.events.values())} "
                       f"events on {len(other)} other channel(s): {names}): not a reflex recording",
                       "foreign")
    for ch in channels:
        if log.counts.get(ch, 0) > 0:
            continue
        if log.malformed.get(ch):
            raise LogError(f"{log.path}: channel {ch} has {log.malformed[ch]} message(s) but none "
                           f"decodes as its reflex type (foreign or other version), needed for "
                           f"{purpose}", "foreign")
        has = ", ".join(sorted(ours))
        raise LogError(f"{log.path}: lacks channel {ch} (has: {has}), needed for {purpose}", "foreign")
