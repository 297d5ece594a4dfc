"""`reflex export LOG --format mcap|csv|rosbag2 --out PATH`: a recorded LCM log in formats other
tools open (docs/export.md).

- mcap:    one MCAP channel per LCM channel, JSON messages with a JSON Schema (draft 2020-12) made
           from the LCM type definition (Foxglove Studio plots any field of it);
- csv:     a folder with one CHANNEL.csv per channel (fixed arrays as name[i] columns, variable ones
           up to the longest message of the log) and export.json (source, counts, columns);
- rosbag2: the four types with a ROS 2 counterpart (joints, imu, wrench, status) as ROS 2 messages
           in a rosbag2 (sqlite3) folder, written by `rosbags` without ROS.

Everything follows the generated LCM classes (__slots__, __typenames__, __dimensions__): a field
added to a .lcm file is exported without a change here. Non-finite numbers (the detector's NaN on a
sample it does not evaluate) are JSON null in MCAP and `nan` in CSV. Each output is written whole
or not at all: into a temporary sibling, renamed at the end; any error (missing, empty, cut,
corrupt or foreign log) leaves nothing behind and exits 2 (cli.main)."""
from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import sys
from collections import defaultdict
from pathlib import Path

from . import atomic
from .logread import InputError, LogError, _decoders, iter_events
from .paths import CH_IMU, CH_JOINTS, CH_STATUS, CH_WRENCH, REPO, ensure_types, version

FORMATS = ("mcap", "csv", "rosbag2")
_INT = {"int8_t", "int16_t", "int32_t", "int64_t", "byte"}
_FLOAT = {"float", "double"}


# ---- the LCM types, generically ------------------------------------------------------------------
def _fields(cls):
    return list(zip(cls.__slots__, cls.__typenames__, cls.__dimensions__))


def _subtype(tn: str):
    return getattr(ensure_types(), tn.rsplit(".", 1)[-1])


def _num(v):
    """A float for JSON: None where it is not finite (JSON has no NaN)."""
    v = float(v)
    return v if math.isfinite(v) else None


def _value(tn: str, dims, v, finite_only: bool):
    if dims:
        return [_value(tn, dims[1:], e, finite_only) for e in v]
    if tn == "boolean":
        return bool(v)
    if tn in _INT:
        return int(v)
    if tn in _FLOAT:
        return _num(v) if finite_only else float(v)
    if tn == "string":
        return v
    return to_dict(v, finite_only)


def to_dict(m, finite_only: bool = True) -> dict:
    """A decoded LCM message as plain JSON values, field by field in .lcm order (nested structs
    as objects, arrays as lists); finite_only: non-finite numbers as None."""
    cls = type(m)
    return {name: _value(tn, dims, getattr(m, name), finite_only) for name, tn, dims in _fields(cls)}


def _lcm_comments() -> dict:
    """(type, field) -> the .lcm file's comment on that field (units and meaning), where the
    repository's lcmtypes/ is at hand; {} otherwise (the schema then has no descriptions)."""
    out = {}
    d = REPO / "lcmtypes"
    for f in sorted(d.glob("*.lcm")) if d.is_dir() else ():
        t = f.stem
        for line in f.read_text().splitlines():
            m = re.match(r"\s*[A-Za-z_][\w.]*\s+([A-Za-z_]\w*)\s*(\[[^\]]*\])?\s*;\s*//\s*(.*)$", line)
            if m:
                out[(t, m.group(1))] = m.group(3).strip()
    return out


def json_schema(cls, comments: dict | None = None, top: bool = True) -> dict:
    """JSON Schema (draft 2020-12) of the JSON of to_dict for an lcm-gen class."""
    comments = _lcm_comments() if comments is None else comments
    tname = cls.__name__
    props = {}
    for name, tn, dims in _fields(cls):
        if tn == "boolean":
            s = {"type": "boolean"}
        elif tn in _INT:
            s = {"type": "integer"}
        elif tn in _FLOAT:
            s = {"type": ["number", "null"]}   # null: not finite
        elif tn == "string":
            s = {"type": "string"}
        else:
            s = json_schema(_subtype(tn), comments, top=False)
        for d in reversed(dims or []):
            s = {"type": "array", "items": s}
            if isinstance(d, int):
                s.update(minItems=d, maxItems=d)
        c = comments.get((tname, name))
        if c:
            s["description"] = c
        props[name] = s
    out = {"type": "object", "title": f"reflex.{tname}", "properties": props,
           "required": list(props)}
    if top:
        out = {"$schema": "https://json-schema.org/draft/2020-12/schema", **out}
    return out


def _flatten(cls, m, key: tuple, name: str, out: dict):
    """CSV cells of one message: (sort key, column name) -> value; the sort key orders columns as
    the fields of the .lcm file, array elements by index."""
    for i, (f, tn, dims) in enumerate(_fields(cls)):
        _flat_value(tn, dims, getattr(m, f), key + (i,), f"{name}{f}", out)


def _flat_value(tn, dims, v, key, name, out):
    if dims:
        for j, e in enumerate(v):
            _flat_value(tn, dims[1:], e, key + (j,), f"{name}[{j}]", out)
    elif tn == "boolean":
        out[(key, name)] = int(bool(v))
    elif tn in _INT:
        out[(key, name)] = int(v)
    elif tn in _FLOAT:
        out[(key, name)] = repr(float(v))     # repr: the double exactly; nan / inf as such
    elif tn == "string":
        out[(key, name)] = v
    else:
        _flatten(_subtype(tn), v, key, name + ".", out)


# ---- reading the log -------------------------------------------------------------------------------
def decoded_events(log_path, allow_truncated: bool = False, stats: dict | None = None):
    """Yields (timestamp_us, channel, decoded message) of every event on a reflex channel whose
    payload decodes; stats: events, malformed and skipped (other channels) per channel, the
    framing info (LogError on a missing, empty, corrupt or, unless allowed, truncated log)."""
    stats = {} if stats is None else stats
    dec = _decoders()
    info = stats.setdefault("info", {})
    count = stats.setdefault("messages", defaultdict(int))
    bad = stats.setdefault("malformed", defaultdict(int))
    skip = stats.setdefault("skipped", defaultdict(int))
    for ts, ch, data in iter_events(log_path, allow_truncated, info):
        cls = dec.get(ch)
        if cls is None:
            skip[ch] += 1
            continue
        try:
            m = cls.decode(data)
        except Exception:
            bad[ch] += 1
            continue
        count[ch] += 1
        yield ts, ch, m


def _check_any(log_path, stats: dict):
    """LogError unless some reflex message decoded (a foreign LCM log, or one that is all
    malformed, exports nothing useful)."""
    if sum(stats["messages"].values()):
        return
    other = dict(stats["skipped"])
    bad = dict(stats["malformed"])
    raise LogError(f"{log_path}: no decodable reflex message (malformed per channel: {bad or 'none'}; "
                   f"other channels: {other or 'none'}): not a reflex recording", "foreign")


def _report(stats: dict, allow_truncated: bool) -> dict:
    info = stats["info"]
    return {"messages": dict(stats["messages"]), "malformed": dict(stats["malformed"]),
            "skipped_channels": dict(stats["skipped"]), "events": info.get("events"),
            "truncated": info.get("truncated")}


def _meta(log_path, fmt: str) -> dict:
    v = version()
    return {"source": str(Path(log_path).resolve()), "format": fmt, "reflex": str(v["reflex"]),
            "commit": str(v["commit"])}


# ---- MCAP --------------------------------------------------------------------------------------------
def export_mcap(log_path, out, allow_truncated: bool = False) -> dict:
    """One MCAP channel per LCM channel (topic = channel name), schema encoding jsonschema,
    message encoding json; log_time = publish_time = the recording's event time [ns]."""
    from mcap.writer import CompressionType, Writer

    stats: dict = {}
    comments = _lcm_comments()
    chans: dict = {}
    seqs: dict = defaultdict(int)
    with atomic.atomic_path(out) as tmp:
        with open(tmp, "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="", library="reflex export")
            for ts, ch, m in decoded_events(log_path, allow_truncated, stats):
                cid = chans.get(ch)
                if cid is None:
                    cls = type(m)
                    sid = w.register_schema(name=f"reflex.{cls.__name__}", encoding="jsonschema",
                                            data=json.dumps(json_schema(cls, comments)).encode())
                    cid = chans[ch] = w.register_channel(topic=ch, message_encoding="json", schema_id=sid)
                t_ns = int(ts) * 1000
                w.add_message(cid, log_time=t_ns, publish_time=t_ns, sequence=seqs[ch] & 0xFFFFFFFF,
                              data=json.dumps(to_dict(m), separators=(",", ":")).encode())
                seqs[ch] += 1
            _check_any(log_path, stats)
            rep = _report(stats, allow_truncated)
            w.add_metadata("reflex_export", {**_meta(log_path, "mcap"),
                                             "messages": json.dumps(rep["messages"]),
                                             "malformed": json.dumps(rep["malformed"])})
            w.finish()
    return rep


# ---- CSV ---------------------------------------------------------------------------------------------
def _replace_dir(tmp: Path, out: Path, marker: str):
    """Moves the finished folder tmp to out; an existing out is replaced only when it is an
    earlier export (it has `marker`), so a typo never deletes someone's folder."""
    if out.exists():
        if not (out.is_dir() and (out / marker).is_file()):
            raise InputError(f"--out {out}: exists and is not an earlier export (no {marker} in it); "
                             "choose another path or remove it")
        old = out.with_name(f".{out.name}.old{os.getpid()}")
        os.replace(out, old)
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out)


def _check_out_dir(out: Path, marker: str):
    if out.exists() and not (out.is_dir() and (out / marker).is_file()):
        raise InputError(f"--out {out}: exists and is not an earlier export (no {marker} in it); "
                         "choose another path or remove it")


def export_csv(log_path, out, allow_truncated: bool = False) -> dict:
    """A folder: CHANNEL.csv per channel (first column log_time_us, the recording's event time;
    then the message's fields flattened), export.json (source, version, counts, columns). Two
    passes over the log: the columns first (variable arrays expand to the longest message), then
    the rows, streamed (a long log is never held in memory)."""
    out = Path(out)
    _check_out_dir(out, "export.json")
    stats: dict = {}
    cols: dict = defaultdict(dict)     # channel -> {(sort key, name): None}
    for _, ch, m in decoded_events(log_path, allow_truncated, stats):
        cells: dict = {}
        _flatten(type(m), m, (), "", cells)
        c = cols[ch]
        if len(c) < len(cells) or any(k not in c for k in cells):
            c.update(dict.fromkeys(cells))
    _check_any(log_path, stats)
    rep = _report(stats, allow_truncated)
    names = {ch: [name for _, name in sorted(c)] for ch, c in cols.items()}
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    files: dict = {}
    try:
        writers = {}
        for ch, nm in names.items():
            files[ch] = open(tmp / f"{ch}.csv", "w", newline="")
            writers[ch] = csv.writer(files[ch])
            writers[ch].writerow(["log_time_us"] + nm)
        for ts, ch, m in decoded_events(log_path, allow_truncated, {}):
            cells = {}
            _flatten(type(m), m, (), "", cells)
            by_name = {name: v for (_, name), v in cells.items()}
            writers[ch].writerow([ts] + [by_name.get(n, "") for n in names[ch]])
        for f in files.values():
            f.close()
        columns = {ch: ["log_time_us"] + nm for ch, nm in names.items()}
        (tmp / "export.json").write_text(json.dumps({**_meta(log_path, "csv"), **rep,
                                                     "columns": columns}, indent=2) + "\n")
        _replace_dir(tmp, out, "export.json")
    finally:
        for f in files.values():
            f.close()
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return rep


# ---- rosbag2 -----------------------------------------------------------------------------------------
# The nearest ROS 2 message per reflex type (docs/export.md, "ROS 2 mapping").
ROS_TOPICS = {CH_JOINTS: ("/reflex/joints", "sensor_msgs/msg/JointState"),
              CH_IMU: ("/reflex/imu", "sensor_msgs/msg/Imu"),
              CH_WRENCH: ("/reflex/wrench/{method}", "geometry_msgs/msg/WrenchStamped"),
              CH_STATUS: ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")}
JOINT_NAMES = ["chain1_active", "chain2_active", "chain3_active"]
# status_t.state -> diagnostic_msgs/DiagnosticStatus level (OK 0, WARN 1, ERROR 2, STALE 3)
STATUS_LEVEL = {0: 0, 1: 1, 2: 3, 3: 2, 4: 1}


def _stamp(T, utime_us: int):
    sec, us = divmod(int(utime_us), 1_000_000)
    return T["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=int(us) * 1000)


def ros_messages(ch: str, m, T) -> list:
    """[(topic, ROS type name, message)] of one reflex message (empty for types without a ROS 2
    counterpart). T: the rosbags typestore's types."""
    import numpy as np

    hdr = lambda frame: T["std_msgs/msg/Header"](stamp=_stamp(T, m.utime), frame_id=frame)  # noqa: E731
    if ch == CH_JOINTS:
        topic, tn = ROS_TOPICS[ch]
        return [(topic, tn, T[tn](header=hdr("base"), name=JOINT_NAMES,
                                  position=np.array(m.q_a_rad, dtype=np.float64),
                                  velocity=np.array(m.qd_a_radps, dtype=np.float64),
                                  effort=np.array(m.tau_m_Nm, dtype=np.float64)))]
    if ch == CH_IMU:
        topic, tn = ROS_TOPICS[ch]
        V = T["geometry_msgs/msg/Vector3"]
        ocov = np.zeros(9)
        ocov[0] = -1.0    # no orientation estimate (sensor_msgs/Imu's convention)
        return [(topic, tn, T[tn](header=hdr("imu"), orientation=T["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=ocov,
                    angular_velocity=V(*map(float, m.omega_S_radps)), angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=V(*map(float, m.f_S_mps2)),
                    linear_acceleration_covariance=np.zeros(9)))]
    if ch == CH_WRENCH:
        topic, tn = ROS_TOPICS[ch]
        V = T["geometry_msgs/msg/Vector3"]
        return [(topic.format(method=e.method), tn, T[tn](
            header=hdr("world"), wrench=T["geometry_msgs/msg/Wrench"](
                force=V(float(e.wrench[0]), float(e.wrench[1]), 0.0), torque=V(0.0, 0.0, float(e.wrench[2])))))
            for e in m.methods]
    if ch == CH_STATUS:
        topic, tn = ROS_TOPICS[ch]
        KV = T["diagnostic_msgs/msg/KeyValue"]
        vals = [KV(key=k, value=str(v)) for k, v in zip(m.counter_names, m.counter_values)]
        vals += [KV(key="cycle_time_us_last", value=repr(float(m.cycle_time_us_last))),
                 KV(key="cycle_time_us_max", value=repr(float(m.cycle_time_us_max))),
                 KV(key="overruns", value=str(int(m.overruns))), KV(key="state", value=str(int(m.state)))]
        st = T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=STATUS_LEVEL.get(int(m.state), 2), name=f"reflex/{m.service}", message=m.detail,
            hardware_id=m.service, values=vals)
        return [(topic, tn, T[tn](header=hdr(""), status=[st]))]
    return []


def export_rosbag2(log_path, out, allow_truncated: bool = False) -> dict:
    """A rosbag2 folder (sqlite3 storage, CDR) of the channels with a ROS 2 counterpart; bag time =
    the recording's event time [ns], header.stamp = the message's sample time (utime)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    out = Path(out)
    _check_out_dir(out, "metadata.yaml")
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    stats: dict = {}
    topics: dict = defaultdict(int)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        conns: dict = {}
        with Writer(tmp, version=8) as w:
            for ts, ch, m in decoded_events(log_path, allow_truncated, stats):
                for topic, tn, msg in ros_messages(ch, m, T):
                    c = conns.get(topic)
                    if c is None:
                        c = conns[topic] = w.add_connection(topic, tn, typestore=store)
                    w.write(c, int(ts) * 1000, store.serialize_cdr(msg, tn))
                    topics[topic] += 1
            _check_any(log_path, stats)
        _replace_dir(tmp, out, "metadata.yaml")
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    rep = _report(stats, allow_truncated)
    rep["topics"] = dict(topics)
    return rep


EXPORTERS = {"mcap": export_mcap, "csv": export_csv, "rosbag2": export_rosbag2}


def main_export(args) -> int:
    out = Path(args.out)
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: its folder {out.parent} does not exist")
    if args.format == "mcap" and out.is_dir():
        raise InputError(f"--out {out}: is a directory (--format mcap writes one file)")
    rep = EXPORTERS[args.format](args.log, out, allow_truncated=args.allow_truncated)
    if rep.get("truncated"):
        print(f"reflex export: warning: {rep['truncated']['message']}; exported those "
              "(--allow-truncated)", file=sys.stderr)
    for ch, n in rep["messages"].items():
        bad = rep["malformed"].get(ch)
        print(f"{ch}: {n} messages" + (f" ({bad} malformed, skipped)" if bad else ""))
    for ch, n in rep["skipped_channels"].items():
        print(f"{ch}: {n} events skipped (no reflex type)")
    for t, n in rep.get("topics", {}).items():
        print(f"  {t}: {n}")
    print(f"{args.format}: {out}")
    return 0
