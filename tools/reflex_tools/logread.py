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

The events' payloads are decoded per channel in bulk with numpy (see "bulk decoding" below: some
10 times faster than one lcm-gen decode per event); read_log(..., fast=False) is the message by
message reference it is tested against (tests/tools/test_logread_fast.py).
"""
from __future__ import annotations

import mmap
import os
import stat
import struct
import threading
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


def _frames(buf, p: str, size: int, allow_truncated: bool, info: dict):
    """The event framing of an LCM log in `buf` (an mmap of file `p`, `size` bytes): yields
    (timestamp_us, channel, data_start, data_end) of every event after checking its lengths
    (LogError otherwise; see iter_events)."""
    off, k, hn = 0, 0, _HEADER.size
    names: dict = {}    # raw channel bytes -> checked name (a log has a handful of channels)
    while off < size:
        rem = size - off
        head = buf[off:off + min(4, rem)]
        if head != SYNC_BYTES[:len(head)]:
            if off == 0:
                raise LogError(f"{p}: not an LCM log (no event sync word 0xEDA1DA01 at byte 0; "
                               f"starts with {_show(buf[:16])})", "not_lcm")
            raise LogError(f"{p}: corrupt at byte {off}: {rem} bytes after event {k - 1} are not "
                           f"an LCM event (no sync word; {_show(buf[off:off + 16])})", "corrupt")
        if rem < hn:
            why = f"an incomplete event header ({rem} of {hn} bytes)"
            cut = (off, why)
        else:
            _, _, ts, cl, dl = _HEADER.unpack_from(buf, off)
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
                nxt = buf.find(SYNC_BYTES, off + hn)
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
        raw = buf[off + hn:off + hn + cl]
        ch = names.get(raw)
        if ch is None:
            try:
                ch = raw.decode("ascii")
            except UnicodeDecodeError:
                ch = ""
            if not ch.isprintable() or not ch:
                raise LogError(f"{p}: corrupt at byte {off}: event {k}'s channel name is not text "
                               f"({_show(raw)})", "corrupt")
            names[raw] = ch
        start = off + hn + cl
        off = end
        k += 1
        info["events"] = k
        yield ts, ch, start, end


def _open_log(path, info: dict):
    """(path as str, size, read-only mmap) of an LCM log file after the input checks; fills
    info["size"], info["events"], info["truncated"]."""
    p = str(path)
    size = check_input_file(p, "an LCM log file")
    info.update(size=size, events=0, truncated=None)
    if size == 0:
        raise LogError(f"{p}: empty file (0 bytes), not an LCM log", "empty")
    with open(p, "rb") as f:
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    return p, size, mm


def iter_events(path, allow_truncated: bool = False, info: dict | None = None):
    """Yields (timestamp_us, channel, data) of every event of an LCM log file, checking the framing
    first (LogError otherwise). With allow_truncated an incomplete last event ends the iteration
    and info["truncated"] describes it; info["events"], info["size"] are filled in as well."""
    info = {} if info is None else info
    p, size, mm = _open_log(path, info)
    try:
        for ts, ch, a, b in _frames(mm, p, size, allow_truncated, info):
            yield ts, ch, mm[a:b]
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


def read_log(path: str, allow_truncated: bool = False, fast: bool = True) -> Log:
    """The log's tables. LogError (naming the file) if it is missing, empty, not an LCM log,
    corrupt, or truncated (unless allow_truncated: see the module's note). Which channels a tool
    needs is its own check (require_channels). fast=False: the reference decoder (one lcm-gen
    decode per event, ~30 us each); the default decodes each channel in bulk (_read_log_fast) to
    the same Log."""
    if fast:
        lg = _read_log_fast(path, allow_truncated)
    else:
        lg = _read_log_reference(path, allow_truncated)
    kept = getattr(_keep, "logs", None)
    if kept is not None:
        kept.append(lg)
    return lg


def _read_log_reference(path: str, allow_truncated: bool = False) -> Log:
    """read_log by the lcm-gen decoders, message by message: the reference the fast path is
    tested against (tests/tools/test_logread_fast.py)."""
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


# --- bulk decoding -------------------------------------------------------------------------------
# LCM encodes a message as its 8-byte fingerprint, then the fields in .lcm order, big-endian;
# a string is an int32 length L (counting a trailing NUL) and L bytes, a variable array is preceded
# by its count field. Two payloads of one type with the same length and the same bytes wherever
# the layout is decided (fingerprint, string lengths and bytes, array counts) have their numbers
# at the same offsets, so a channel's payloads are grouped that way and each group's numbers are
# read with numpy in one go. The layout of a group is walked from its first payload (the
# "template") after the lcm-gen decoder has accepted that payload; whatever does not fit a group
# is decoded message by message, and a payload the decoder refuses is counted as malformed, as in
# _read_log_reference. (The lcm-gen Python decoder ignores bytes after the last field: so does this.)

_PRIM = {"int8_t": "i1", "int16_t": ">i2", "int32_t": ">i4", "int64_t": ">i8", "float": ">f4",
         "double": ">f8", "byte": "u1", "boolean": "i1"}
_MAX_TEMPLATES = 32     # per channel and payload length; beyond that message by message


class _NoLayout(Exception):
    """The template's layout cannot be walked here (decode that payload message by message)."""


def _fields(cls):
    return zip(cls.__slots__, cls.__typenames__, cls.__dimensions__)


def _subtype(tn: str):
    mod = ensure_types()
    return getattr(mod, tn.rsplit(".", 1)[-1])


def _walk(cls, b: bytes, off: int, prefix: tuple, leaves: list, fixed: list, consts: dict) -> int:
    """Walks one struct of `cls` in payload b from byte off: numeric leaves (path, offset, numpy
    dtype, element count or None for a scalar, is_boolean) go to `leaves`, the byte ranges that
    decide the layout to `fixed`, strings and element counts of struct arrays to `consts`.
    Returns the offset after the struct."""
    dims_used = {d for ds in cls.__dimensions__ if ds for d in ds if isinstance(d, str)}
    ints: dict = {}
    for name, tn, dims in _fields(cls):
        path = prefix + (name,)
        if dims is None:
            n = None
        elif len(dims) == 1:
            n = dims[0] if isinstance(dims[0], int) else ints[dims[0]]
        else:
            raise _NoLayout   # multi-dimensional arrays: none in reflex's types
        if tn in _PRIM:
            dt = np.dtype(_PRIM[tn])
            k = 1 if n is None else n
            if k < 0:
                raise _NoLayout
            end = off + dt.itemsize * k
            if end > len(b):
                raise _NoLayout
            if n is None and dt.kind == "i":
                ints[name] = int(np.frombuffer(b, dt, 1, off)[0])
            if name in dims_used:
                fixed.append((off, end))
            leaves.append((path, off, dt, n, tn == "boolean"))
            off = end
        elif tn == "string":
            strs = []
            for _ in range(1 if n is None else max(n, 0)):
                if off + 4 > len(b):
                    raise _NoLayout
                ln = int.from_bytes(b[off:off + 4], "big")
                if off + 4 + ln > len(b):
                    raise _NoLayout
                strs.append(b[off + 4:off + 4 + ln][:-1].decode("utf-8", "replace"))
                fixed.append((off, off + 4 + ln))
                off += 4 + ln
            consts[path] = strs[0] if n is None else strs
        else:
            sub = _subtype(tn)
            if n is None:
                off = _walk(sub, b, off, path, leaves, fixed, consts)
            else:
                consts[path + ("#",)] = max(n, 0)
                for i in range(max(n, 0)):
                    off = _walk(sub, b, off, path + (i,), leaves, fixed, consts)
    return off


def _layout(cls, b: bytes):
    """(leaves, structural byte mask, consts) of payload b, or None if it cannot be walked."""
    leaves, fixed, consts = [], [(0, 8)], {}
    try:
        _walk(cls, b, 8, (), leaves, fixed, consts)
    except (_NoLayout, KeyError):
        return None
    mask = np.zeros(len(b), dtype=bool)
    for a, e in fixed:
        mask[a:e] = True
    return leaves, mask, consts


@dataclass
class _Block:
    """Messages of one channel decoded alike: pos (their indices among the channel's events),
    vals: path -> array with one row per message (numbers) or one value for all (strings,
    element counts of struct arrays)."""
    pos: np.ndarray
    vals: dict


def _bulk_block(rows: np.ndarray, pos: np.ndarray, leaves, consts) -> _Block:
    vals = dict(consts)
    for path, off, dt, n, is_bool in leaves:
        k = 1 if n is None else n
        a = np.ascontiguousarray(rows[:, off:off + dt.itemsize * k]).view(dt)
        a = a[:, 0] if n is None else a.reshape(len(rows), k)
        if is_bool:
            a = a != 0
        elif dt.kind == "f":
            a = a.astype(np.float64)
        else:
            a = a.astype(np.int64)
        vals[path] = a
    return _Block(pos, vals)


def _flatten(cls, m, prefix: tuple, vals: dict):
    """vals of a _Block of the one decoded message m (as _bulk_block would give)."""
    for name, tn, dims in _fields(cls):
        path, v = prefix + (name,), getattr(m, name)
        if tn in _PRIM:
            dt = bool if tn == "boolean" else (np.float64 if tn in ("float", "double") else np.int64)
            vals[path] = np.array([v if dims is None else list(v)], dtype=dt)
        elif tn == "string":
            vals[path] = v if dims is None else list(v)
        else:
            sub = _subtype(tn)
            if dims is None:
                _flatten(sub, v, path, vals)
            else:
                vals[path + ("#",)] = len(v)
                for i, e in enumerate(v):
                    _flatten(sub, e, path + (i,), vals)


def _decode_channel(cls, buf, starts, ends) -> tuple[list, list]:
    """The channel's payloads (buf[starts[i]:ends[i]]) decoded: (blocks, positions of the
    payloads the decoder refuses)."""
    blocks, bad = [], []
    lens = ends - starts
    for ln in np.unique(lens):
        pos = np.flatnonzero(lens == ln)
        ln = int(ln)
        rows = np.frombuffer(b"".join([buf[a:a + ln] for a in starts[pos].tolist()]),
                             dtype=np.uint8).reshape(len(pos), ln)
        rem = np.arange(len(pos))
        templates = 0
        while len(rem):
            t = int(rem[0])
            payload = rows[t].tobytes()
            try:
                m = cls.decode(payload)
            except Exception:
                bad.append(int(pos[t]))
                rem = rem[1:]
                continue
            lay = _layout(cls, payload) if templates < _MAX_TEMPLATES else None
            if lay is None:
                vals: dict = {}
                _flatten(cls, m, (), vals)
                blocks.append(_Block(pos[t:t + 1], vals))
                rem = rem[1:]
                continue
            templates += 1
            leaves, mask, consts = lay
            cols = np.flatnonzero(mask)
            same = (rows[rem][:, cols] == rows[t, cols]).all(axis=1)
            sel = rem[same]
            blocks.append(_bulk_block(rows[sel], pos[sel], leaves, consts))
            rem = rem[~same]
    return blocks, bad


class _Chan:
    """A channel's decoded messages in file order, column by column."""

    def __init__(self, blocks: list):
        self.blocks = blocks
        pos = np.concatenate([b.pos for b in blocks]) if blocks else np.zeros(0, np.int64)
        self.order = np.argsort(pos, kind="stable")
        self.pos = pos[self.order]          # channel event index of each decoded message
        self.n = len(pos)

    def num(self, *path) -> np.ndarray:
        return np.concatenate([b.vals[path] for b in self.blocks])[self.order]

    def obj(self, *path) -> list:
        out = []
        for b in self.blocks:
            v = b.vals[path]
            out += [list(v) if isinstance(v, list) else v for _ in range(len(b.pos))]
        return [out[i] for i in self.order.tolist()]

    def firsts(self, key: np.ndarray):
        """Indices (file order) of the first message of each key, in key order, and the number of
        repeated ones; the index of the first repeat (None if none)."""
        _, first = np.unique(key, return_index=True)
        rep = np.ones(len(key), dtype=bool)
        rep[first] = False
        reps = np.flatnonzero(rep)
        return first, len(reps), (int(reps[0]) if len(reps) else None)


def _table(ch: _Chan, rows, seq, floats: dict, objs: dict | None = None) -> dict:
    """sort_by_seq of _read_log_reference: rows (the firsts, in seq order) of each column."""
    if ch.n == 0:
        return {"seq": np.zeros(0, dtype=np.int64), "utime": np.zeros(0, dtype=np.int64)}
    out = {"seq": seq[rows].astype(np.int64), "utime": floats.pop("utime")[rows].astype(np.int64)}
    for k, v in floats.items():
        out[k] = v[rows].astype(float)
    for k, v in (objs or {}).items():
        out[k] = [v[i] for i in rows.tolist()]
    return out


def _read_log_fast(path: str, allow_truncated: bool = False) -> Log:
    """read_log, each channel decoded in bulk (see the note above _PRIM)."""
    decoders = _decoders()
    log = Log(path=str(path))
    info: dict = {}
    p, size, mm = _open_log(path, info)
    per: dict = {}        # channel -> ([data start], [data end], [event index in the file])
    chans: dict = {}
    try:
        k = 0
        for _, ch, a, b in _frames(mm, p, size, allow_truncated, info):
            lst = per.get(ch)
            if lst is None:
                lst = per[ch] = ([], [], [])
            lst[0].append(a)
            lst[1].append(b)
            lst[2].append(k)
            k += 1
        bad: dict = {}
        for ch, (st, en, _) in per.items():
            if ch in decoders:
                blocks, badpos = _decode_channel(decoders[ch], mm, np.asarray(st, np.int64),
                                                 np.asarray(en, np.int64))
                chans[ch] = _Chan(blocks)
                bad[ch] = badpos
    finally:
        mm.close()

    # dictionaries in the reference's key order: by the file event that first added each key
    first_event = {}, {}, {}, {}    # events, counts, malformed, duplicates: channel -> (event, n)
    for ch, (_, _, ev) in per.items():
        first_event[0][ch] = (ev[0], len(ev))
        if ch not in decoders:
            first_event[1][ch] = (ev[0], len(ev))
            continue
        c = chans[ch]
        if c.n:
            first_event[1][ch] = (ev[int(c.pos[0])], c.n)
        if bad[ch]:
            first_event[2][ch] = (ev[min(bad[ch])], len(bad[ch]))

    def dedup(ch, key):
        c = chans[ch]
        rows, nrep, rep0 = c.firsts(key)
        if nrep:
            first_event[3][ch] = (per[ch][2][int(c.pos[rep0])], nrep)
        return rows

    empty = _Chan([])
    J = chans.get(CH_JOINTS, empty)
    if J.n:
        seq = J.num("seq")
        r = dedup(CH_JOINTS, seq)
        log.joints = _table(J, r, seq, {"utime": J.num("utime"), "mono": J.num("publish_mono_us"),
                                        "tau_m": J.num("tau_m_Nm"), "q_a": J.num("q_a_rad")})
    else:
        log.joints = _table(J, None, None, {})
    I = chans.get(CH_IMU, empty)
    if I.n:
        seq = I.num("seq")
        r = dedup(CH_IMU, seq)
        log.imu = _table(I, r, seq, {"utime": I.num("utime"), "mono": I.num("publish_mono_us"),
                                     "f": I.num("f_S_mps2"), "omega": I.num("omega_S_radps")})
    else:
        log.imu = _table(I, None, None, {})
    T = chans.get(CH_TRUTH, empty)
    if T.n:
        seq = T.num("seq")
        r = dedup(CH_TRUTH, seq)
        log.truth = _table(T, r, seq, {
            "utime": T.num("utime"), "x": T.num("x_E"), "xd": T.num("xd_E"), "xdd": T.num("xdd_E"),
            "wext": T.num("wrench_ext_x"), "force": T.num("contact_force_n"),
            "force_window": T.num("contact_force_window_n"), "loop_err": T.num("loop_closure_err_m")},
            {"bodies": T.obj("bodies")})
    else:
        log.truth = _table(T, None, None, {})
    S = chans.get(CH_STATE, empty)
    if S.n:
        seq = S.num("answers_seq")
        r = dedup(CH_STATE, seq)
        log.state = _table(S, r, seq, {
            "utime": S.num("utime"), "xdd_ekf": S.num("xdd_ekf"), "xdd_numeric": S.num("xdd_numeric"),
            "flags": S.num("flags"), "imu_fresh": S.num("imu_fresh"), "imu_seq": S.num("imu_seq"),
            "mono": S.num("publish_mono_us"), "filter_kind": S.num("filter_kind"),
            "n_states": S.num("n_states")})
    else:
        log.state = _table(S, None, None, {})
    C = chans.get(CH_SAFETY, empty)
    if C.n:
        seq = C.num("answers_seq")
        r = dedup(CH_SAFETY, seq)
        log.safety = _table(C, r, seq, {"utime": C.num("utime"), "mode": C.num("mode"),
                                        "latched": C.num("latched"), "mono": C.num("publish_mono_us")},
                            {"reason": C.obj("reason")})
    else:
        log.safety = _table(C, None, None, {})

    W = chans.get(CH_WRENCH, empty)
    if W.n:
        seq = W.num("answers_seq")
        r = dedup(CH_WRENCH, seq)
        log.wrench_mono = _table(W, r, seq, {"utime": seq, "mono": W.num("publish_mono_us")})
        # per method: the firsts' entries, ordered by (seq, entry) as the reference's stable sort
        keep = np.zeros(W.n, dtype=bool)
        keep[r] = True
        rank = np.empty(W.n, dtype=np.int64)
        rank[W.order] = np.arange(W.n)      # block row -> file order
        parts = defaultdict(list)            # method -> [(file order, entry, seq, utime, w, thr)]
        at = 0
        for b in W.blocks:
            nb = len(b.pos)
            fo = rank[at:at + nb]
            at += nb
            ok = keep[fo]
            if not ok.any():
                continue
            fo = fo[ok]
            for j in range(b.vals[("methods", "#")]):
                parts[b.vals[("methods", j, "method")]].append(
                    (fo, j, b.vals[("answers_seq",)][ok], b.vals[("utime",)][ok],
                     b.vals[("methods", j, "wrench")][ok], b.vals[("methods", j, "threshold")][ok]))
        first_seen = {nm: min((int(q[0].min()), q[1]) for q in ps) for nm, ps in parts.items()}
        for nm in sorted(parts, key=first_seen.__getitem__):
            ps = parts[nm]
            sq = np.concatenate([q[2] for q in ps]).astype(np.int64)
            ent = np.concatenate([np.full(len(q[0]), q[1]) for q in ps])
            o = np.lexsort((ent, sq))
            log.methods[nm] = MethodSeries(
                sq[o], np.concatenate([q[3] for q in ps]).astype(np.int64)[o],
                np.concatenate([q[4] for q in ps]).astype(float)[o].reshape(-1, 3),
                np.concatenate([q[5] for q in ps]).astype(float)[o].reshape(-1, 3))
    else:
        log.wrench_mono = _table(W, None, None, {})

    K = chans.get(CH_CONTACT, empty)
    if K.n:
        cols = {k: K.num(f).tolist() for k, f in (
            ("utime", "utime"), ("seq", "answers_seq"), ("primary", "primary"), ("axis", "axis"),
            ("wrench", "wrench"), ("threshold", "threshold"), ("body_confidence", "body_confidence"),
            ("class_confidence", "class_confidence"))}
        strs = {k: K.obj(k) for k in ("method", "body", "contact_class")}
        keys = ("utime", "seq", "method", "primary", "axis", "wrench", "threshold", "body",
                "body_confidence", "contact_class", "class_confidence")
        for i in range(K.n):
            log.contacts.append({k: (cols[k][i] if k in cols else strs[k][i]) for k in keys})
    U = chans.get(CH_STATUS, empty)
    msgs = []      # few messages (a few per service and second): one by one, in file order
    for b in U.blocks:
        v = b.vals
        cols = [v[(f,)].tolist() for f in ("utime", "state", "counter_values", "cycle_time_us_max",
                                           "overruns")]
        for i, pos in enumerate(b.pos.tolist()):
            msgs.append((pos, v[("service",)], v[("detail",)], v[("counter_names",)],
                         *(c[i] for c in cols)))
    msgs.sort(key=lambda m: m[0])
    for _, service, detail, names, utime, state, values, cmax, overruns in msgs:
        log.status[service] = {"utime": utime, "state": state, "detail": detail,
                               "counters": dict(zip(names, values)), "cycle_time_us_max": cmax,
                               "overruns": overruns}
        lst = log.status_states.setdefault(service, [])
        if not lst or lst[-1][1] != state or lst[-1][2] != detail:
            lst.append((utime, state, detail))

    def ordered(d):
        return {ch: n for ch, (_, n) in sorted(d.items(), key=lambda kv: kv[1][0])}

    log.events, log.counts, log.malformed, log.duplicates = (ordered(d) for d in first_event)
    log.size = info["size"]
    log.truncated = info["truncated"]
    return log


_keep = threading.local()    # .logs: the list of the innermost keep_logs() of this thread


class keep_logs:
    """`with keep_logs() as logs:` every Log read_log returns meanwhile (in this thread) is
    appended to `logs`, so that a caller can use the Log a callee read instead of reading the file
    again (campaign.py: run_scenario's analysis and the per-run signals read one run.lcmlog)."""

    def __enter__(self) -> list:
        self._outer = getattr(_keep, "logs", None)
        _keep.logs = []
        return _keep.logs

    def __exit__(self, *exc):
        _keep.logs = self._outer
        return False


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
