"""`reflex export`: a log with known values (synth's force step, plus IMU, status, a NaN estimate
and a foreign channel) exported to MCAP, CSV and rosbag2 and read back with each format's own
reader (mcap, csv, rosbags): the same messages per channel and the same values as logread; bad
input is refused with exit 2 and leaves no file behind."""
import csv
import json
import math
import subprocess
import sys

import jsonschema
import numpy as np
import pytest

from reflex_tools import cli, export
from reflex_tools.logread import _decoders, iter_events, read_log
from reflex_tools.paths import (CH_IMU, CH_JOINTS, CH_SAFETY, CH_STATE, CH_STATUS, CH_TRUTH,
                                CH_WRENCH, ensure_types)

import synth  # tests/tools/synth.py: logs with known answers

NAN_SEQ = 10   # the wrench sample whose direct_ekf fy is NaN


def imu_values(k):
    return [0.01 * k, -0.02 * k, 9.81 + 1e-3 * k], [0.1, 0.2 * math.sin(k), -0.3]


@pytest.fixture(scope="module")
def log_path(tmp_path_factory):
    """synth.write_step_log, with an IMU sample per joints sample, a status every 100 samples, a
    NaN in one estimate and 3 events on a channel that is not reflex's."""
    import lcm

    d = tmp_path_factory.mktemp("export")
    src, dst = d / "step.lcmlog", d / "run.lcmlog"
    synth.write_step_log(str(src), n=300, onset_k=150, stop_k=200)
    t = ensure_types()
    out = lcm.EventLog(str(dst), "w", overwrite=True)
    for ts, ch, data in iter_events(src):
        if ch == CH_WRENCH:
            m = t.wrench_t.decode(data)
            if m.answers_seq == NAN_SEQ:
                w0 = list(m.methods[0].wrench)
                w0[1] = float("nan")
                m.methods[0].wrench = w0
                data = m.encode()
        out.write_event(ts, ch, bytes(data))
        if ch == CH_JOINTS:
            k = t.joints_t.decode(data).seq
            im = t.imu_t(); im.utime = ts; im.seq = k; im.publish_mono_us = 5 + k
            im.f_S_mps2, im.omega_S_radps = imu_values(k)
            out.write_event(ts, CH_IMU, im.encode())
            if k % 100 == 0:
                s = t.status_t(); s.utime = ts; s.seq = k // 100; s.service = "estimator"
                s.state = 0 if k else 1; s.detail = "ok" if k else "starting"
                s.counter_names = ["samples", "rejected"]; s.counter_values = [k, 1]
                s.n_counters = 2; s.cycle_time_us_max = 12.5
                out.write_event(ts, CH_STATUS, s.encode())
                out.write_event(ts, "OTHER_TOOL", b"not a reflex message")
    out.close()
    return dst


@pytest.fixture(scope="module")
def lg(log_path):
    return read_log(str(log_path))


def test_schema_follows_the_lcm_types():
    """Every type's JSON Schema has exactly the .lcm fields (generic: a new field is exported
    without a change in export.py), valid draft 2020-12, with the .lcm comments as descriptions."""
    for ch, cls in _decoders().items():
        s = export.json_schema(cls)
        jsonschema.Draft202012Validator.check_schema(s)
        assert list(s["properties"]) == list(cls.__slots__), ch
        assert s["required"] == list(cls.__slots__)
    j = export.json_schema(ensure_types().joints_t)
    assert j["properties"]["q_a_rad"]["minItems"] == 3 and "[rad]" in j["properties"]["q_a_rad"]["description"]
    w = export.json_schema(ensure_types().wrench_t)
    assert w["properties"]["methods"]["items"]["properties"]["wrench"]["maxItems"] == 3


def _mcap_messages(path):
    from mcap.reader import make_reader

    by = {}
    with open(path, "rb") as f:
        r = make_reader(f)
        schemas = {}
        for schema, channel, message in r.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            schemas[channel.topic] = json.loads(schema.data)
            by.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    return by, schemas, meta


def _nan(v):
    return float("nan") if v is None else v


def test_mcap_round_trip(log_path, lg, tmp_path):
    out = tmp_path / "run.mcap"
    assert cli.main(["export", str(log_path), "--format", "mcap", "--out", str(out)]) == 0
    by, schemas, meta = _mcap_messages(out)
    # the same messages per channel as logread decodes (its counts, malformed ones left out)
    assert {ch: len(v) for ch, v in by.items()} == {ch: n for ch, n in lg.counts.items() if ch.startswith("REFLEX_")}
    assert lg.malformed == {CH_STATE: 1} and "OTHER_TOOL" not in by
    assert json.loads(meta["reflex_export"]["messages"])[CH_JOINTS] == 300
    for ch, msgs in by.items():       # every message is valid against its channel's schema
        v = jsonschema.Draft202012Validator(schemas[ch])
        for _, m in msgs[:50]:
            v.validate(m)
    # values, channel by channel, against logread's tables (sorted by seq there)
    j = sorted((m for _, m in by[CH_JOINTS]), key=lambda m: m["seq"])
    assert [m["seq"] for m in j] == lg.joints["seq"].tolist()
    np.testing.assert_array_equal([m["tau_m_Nm"] for m in j], lg.joints["tau_m"])
    imu = sorted((m for _, m in by[CH_IMU]), key=lambda m: m["seq"])
    np.testing.assert_array_equal([m["f_S_mps2"] for m in imu], lg.imu["f"])
    np.testing.assert_array_equal([m["omega_S_radps"] for m in imu], lg.imu["omega"])
    assert imu[7]["f_S_mps2"] == imu_values(7)[0]
    tr = sorted((m for _, m in by[CH_TRUTH]), key=lambda m: m["seq"])
    np.testing.assert_array_equal([m["wrench_ext_x"] for m in tr], lg.truth["wext"])
    assert [m["bodies"] for m in tr] == lg.truth["bodies"]
    st = sorted((m for _, m in by[CH_STATE]), key=lambda m: m["answers_seq"])
    np.testing.assert_array_equal([m["xdd_ekf"] for m in st], lg.state["xdd_ekf"])
    w = sorted((m for _, m in by[CH_WRENCH]), key=lambda m: m["answers_seq"])
    for i, name in enumerate(("direct_ekf", "direct_numeric", "mo_k135")):
        assert {m["methods"][i]["method"] for m in w} == {name}
        got = np.array([[_nan(x) for x in m["methods"][i]["wrench"]] for m in w])
        np.testing.assert_array_equal(got, lg.methods[name].wrench)
    assert w[NAN_SEQ]["methods"][0]["wrench"][1] is None          # NaN -> JSON null
    assert math.isnan(lg.methods["direct_ekf"].wrench[NAN_SEQ, 1])
    sf = sorted((m for _, m in by[CH_SAFETY]), key=lambda m: m["answers_seq"])
    assert [m["mode"] for m in sf] == lg.safety["mode"].astype(int).tolist()
    c = by["REFLEX_CONTACT"][0][1]
    assert (c["method"], c["body"], c["wrench"]) == (lg.contacts[0]["method"], lg.contacts[0]["body"],
                                                     lg.contacts[0]["wrench"])
    s = [m for _, m in by[CH_STATUS]]
    assert [x["counter_values"] for x in s] == [[0, 1], [100, 1], [200, 1]]
    assert lg.status["estimator"]["counters"] == dict(zip(s[-1]["counter_names"], s[-1]["counter_values"]))
    # log_time: the recording's event time [ns]
    assert sorted(t for t, _ in by[CH_JOINTS])[5] == int(lg.joints["utime"][5]) * 1000


def _csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_csv_round_trip(log_path, lg, tmp_path):
    out = tmp_path / "csv"
    assert cli.main(["export", str(log_path), "--format", "csv", "--out", str(out)]) == 0
    info = json.loads((out / "export.json").read_text())
    files = sorted(p.name for p in out.glob("*.csv"))
    assert files == sorted(f"{ch}.csv" for ch in lg.counts if ch.startswith("REFLEX_"))
    for ch, n in lg.counts.items():
        if ch.startswith("REFLEX_"):
            head, rows = _csv(out / f"{ch}.csv")
            assert len(rows) == n == info["messages"][ch], ch
            assert head == info["columns"][ch] and head[0] == "log_time_us"
            cls = _decoders()[ch]   # columns follow the .lcm fields in order
            roots = [h.split("[")[0].split(".")[0] for h in head[1:]]
            assert list(dict.fromkeys(roots)) == [f for f in cls.__slots__ if f in roots]
    head, rows = _csv(out / f"{CH_JOINTS}.csv")
    col = {h: i for i, h in enumerate(head)}
    rows.sort(key=lambda r: int(r[col["seq"]]))
    got = np.array([[float(r[col[f"tau_m_Nm[{i}]"]]) for i in range(3)] for r in rows])
    np.testing.assert_array_equal(got, lg.joints["tau_m"])     # repr: the doubles exactly
    head, rows = _csv(out / f"{CH_WRENCH}.csv")
    col = {h: i for i, h in enumerate(head)}
    rows.sort(key=lambda r: int(r[col["answers_seq"]]))
    assert {r[col["methods[2].method"]] for r in rows} == {"mo_k135"}
    got = np.array([[float(r[col[f"methods[2].wrench[{i}]"]]) for i in range(3)] for r in rows])
    np.testing.assert_array_equal(got, lg.methods["mo_k135"].wrench)
    assert rows[NAN_SEQ][col["methods[0].wrench[1]"]] == "nan"
    assert {r[col["methods[0].exceeded[0]"]] for r in rows} == {"0", "1"}
    head, rows = _csv(out / f"{CH_STATUS}.csv")
    col = {h: i for i, h in enumerate(head)}
    assert [r[col["counter_names[1]"]] for r in rows] == ["rejected"] * 3
    assert [r[col["detail"]] for r in rows] == ["starting", "ok", "ok"]
    # an earlier export is replaced; a folder that is not one is refused
    assert cli.main(["export", str(log_path), "--format", "csv", "--out", str(out)]) == 0
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    assert cli.main(["export", str(log_path), "--format", "csv", "--out", str(other)]) == 2
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def test_rosbag2_round_trip(log_path, lg, tmp_path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    out = tmp_path / "bag"
    assert cli.main(["export", str(log_path), "--format", "rosbag2", "--out", str(out)]) == 0
    store = get_typestore(Stores.ROS2_HUMBLE)
    by = {}
    with Reader(out) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for conn, ts, raw in r.messages():
            by.setdefault(conn.topic, []).append((ts, store.deserialize_cdr(raw, conn.msgtype)))
    assert types == {"/reflex/joints": "sensor_msgs/msg/JointState", "/reflex/imu": "sensor_msgs/msg/Imu",
                     "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
                     **{f"/reflex/wrench/{m}": "geometry_msgs/msg/WrenchStamped"
                        for m in ("direct_ekf", "direct_numeric", "mo_k135")}}
    assert len(by["/reflex/joints"]) == lg.counts[CH_JOINTS] and len(by["/reflex/imu"]) == lg.counts[CH_IMU]
    js = [m for _, m in by["/reflex/joints"]]
    assert list(js[0].name) == export.JOINT_NAMES
    np.testing.assert_array_equal([m.effort for m in js], lg.joints["tau_m"])
    np.testing.assert_array_equal([m.position for m in js], lg.joints["q_a"])
    stamps = [m.header.stamp.sec * 1_000_000 + m.header.stamp.nanosec // 1000 for m in js]
    assert stamps == lg.joints["utime"].tolist()
    im = [m for _, m in by["/reflex/imu"]]
    np.testing.assert_array_equal([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                                   for m in im], lg.imu["f"])
    np.testing.assert_array_equal([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                                   for m in im], lg.imu["omega"])
    assert im[0].orientation_covariance[0] == -1.0
    for name, ser in lg.methods.items():
        ws = [m for _, m in by[f"/reflex/wrench/{name}"]]
        assert len(ws) == len(ser.seq)
        got = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.torque.z] for m in ws])
        np.testing.assert_array_equal(got, ser.wrench)
        assert {m.header.frame_id for m in ws} == {"world"}
    d = [m.status[0] for _, m in by["/diagnostics"]]
    assert [(s.level, s.name, s.message) for s in d] == [(1, "reflex/estimator", "starting"),
                                                          (0, "reflex/estimator", "ok"), (0, "reflex/estimator", "ok")]
    assert {kv.key: kv.value for kv in d[-1].values}["samples"] == "200"


def _listing(d):
    return sorted(p.name for p in d.iterdir())


@pytest.mark.parametrize("fmt", export.FORMATS)
def test_bad_input_refused_and_nothing_left(fmt, log_path, tmp_path, capsys):
    import lcm

    bad = tmp_path / "in"
    bad.mkdir()
    (bad / "empty.lcmlog").write_bytes(b"")
    data = log_path.read_bytes()
    (bad / "cut.lcmlog").write_bytes(data[:len(data) // 2 + 7])
    foreign = lcm.EventLog(str(bad / "foreign.lcmlog"), "w", overwrite=True)
    foreign.write_event(1, "OTHER_TOOL", b"\x00" * 32)
    foreign.close()
    outs = tmp_path / "out"
    outs.mkdir()
    for name, what in (("missing.lcmlog", "no such file"), ("empty.lcmlog", "empty file"),
                       ("cut.lcmlog", "truncated at byte"), ("foreign.lcmlog", "not a reflex recording")):
        rc = cli.main(["export", str(bad / name), "--format", fmt, "--out", str(outs / f"x.{fmt}")])
        err = capsys.readouterr().err
        assert rc == 2 and what in err and err.startswith("reflex export: error:"), (name, err)
        assert _listing(outs) == [], (name, _listing(outs))    # no output, no temporary left
    # a cut log with --allow-truncated: its complete events, with a warning
    assert cli.main(["export", str(bad / "cut.lcmlog"), "--format", fmt, "--out", str(outs / "c"),
                     "--allow-truncated"]) == 0
    assert "warning" in capsys.readouterr().err and _listing(outs) == ["c"]


def test_cli_process_exit_code(tmp_path):
    """The installed command: exit 2 and one line on stderr (no traceback)."""
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "export", str(tmp_path / "none.lcmlog"),
                        "--format", "mcap", "--out", str(tmp_path / "o.mcap")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "o.mcap").exists()
