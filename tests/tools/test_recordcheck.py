"""recordcheck: a log's messages counted against every publisher's seq and final counters, on
logs written here with known losses."""
import lcm
import pytest

from reflex_tools import paths, recordcheck

T = paths.ensure_types()


def status(service, seq, counters=None):
    m = T.status_t()
    m.service, m.seq, m.detail = service, seq, ""
    names = list((counters or {}).keys())
    m.counter_names, m.counter_values, m.n_counters = names, [counters[n] for n in names], len(names)
    return m


def msg(typ, seq, **kw):
    m = getattr(T, typ)()
    m.seq = seq
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def write(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for i, (ch, data) in enumerate(events):
        log.write_event(1_700_000_000_000_000 + i, ch, data)
    log.close()
    return str(path)


def pipeline(n=100, lose=(), withheld=(), tail_counters=True, trailer=b""):
    """Events of an n-sample run; `lose`: (channel, seq) pairs left out; `withheld`: IMU seqs the
    bridge never sent (a drill)."""
    ev = []
    lose = set(lose)

    def add(ch, m):
        if (ch, m.seq) not in lose and (ch, getattr(m, "service", None), m.seq) not in lose:
            ev.append((ch, m.encode() + trailer))

    for svc in ("bridge", "estimator", "detector", "safety"):
        add("REFLEX_STATUS", status(svc, 0))
    for k in range(n):
        if k not in withheld:
            add("REFLEX_IMU", msg("imu_t", k))
        add("REFLEX_JOINTS", msg("joints_t", k))
        add("REFLEX_STATE", msg("state_t", k, answers_seq=k, imu_seq=k))
        add("REFLEX_WRENCH", msg("wrench_t", k, answers_seq=k))
        add("REFLEX_SAFETY", msg("safety_cmd_t", k, answers_seq=k))
        add("REFLEX_TRUTH", msg("truth_t", k))
    if tail_counters:
        add("REFLEX_STATUS", status("bridge", 1, {"samples": n, "imu_dropped": len(withheld)}))
        add("REFLEX_STATUS", status("estimator", 1, {"published": n}))
        add("REFLEX_STATUS", status("detector", 1, {"samples": n, "contact_events": 0}))
        add("REFLEX_STATUS", status("safety", 1, {"commands": n}))
    return ev


def test_a_complete_log(tmp_path):
    r = recordcheck.check(write(tmp_path / "a.lcmlog", pipeline()))
    assert r["complete"] and r["missing"] == 0
    for ch in ("REFLEX_JOINTS", "REFLEX_IMU", "REFLEX_STATE", "REFLEX_WRENCH", "REFLEX_SAFETY", "REFLEX_TRUTH"):
        assert r["channels"][ch] == {"recorded": 100, "expected": 100, "missing": 0}
    assert r["status"]["safety"] == {"recorded": 2, "expected": 2, "missing": 0}
    assert r["recorded"] == r["expected"] == 6 * 100 + 8
    assert recordcheck.main([str(tmp_path / "a.lcmlog")]) == 0


def test_losses_in_the_middle_and_at_the_tail(tmp_path):
    lose = [("REFLEX_JOINTS", 10), ("REFLEX_JOINTS", 11), ("REFLEX_JOINTS", 12), ("REFLEX_STATE", 50),
            ("REFLEX_STATUS", "detector", 0)] + [("REFLEX_WRENCH", k) for k in range(95, 100)]
    r = recordcheck.check(write(tmp_path / "b.lcmlog", pipeline(lose=lose)))
    j, s, w = r["channels"]["REFLEX_JOINTS"], r["channels"]["REFLEX_STATE"], r["channels"]["REFLEX_WRENCH"]
    assert (j["recorded"], j["expected"], j["missing"], j["gaps"]) == (97, 100, 3, [[10, 12]])
    assert (s["missing"], s["gaps"]) == (1, [[50, 50]])
    # the last five wrenches lost: only the detector's final `samples` counter shows them
    assert (w["recorded"], w["expected"], w["missing"], w["gaps"]) == (95, 100, 5, [[95, 99]])
    assert r["status"]["detector"]["missing"] == 1
    assert r["missing"] == 3 + 1 + 5 + 1 and not r["complete"]
    assert "INCOMPLETE: 10 of" in recordcheck.one_line(r) and "REFLEX_WRENCH 5" in recordcheck.one_line(r)
    assert recordcheck.main([str(tmp_path / "b.lcmlog")]) == 1


def test_imu_samples_a_drill_withheld_are_not_losses(tmp_path):
    withheld = set(range(20, 30))
    r = recordcheck.check(write(tmp_path / "c.lcmlog", pipeline(withheld=withheld)))
    imu = r["channels"]["REFLEX_IMU"]
    assert (imu["recorded"], imu["expected"], imu["missing"], imu["withheld_by_drill"]) == (90, 90, 0, 10)
    r = recordcheck.check(write(tmp_path / "d.lcmlog", pipeline(withheld=withheld, lose=[("REFLEX_IMU", 50)])))
    assert r["channels"]["REFLEX_IMU"]["missing"] == 1


def test_trailing_bytes_duplicates_foreign_and_other_channels(tmp_path):
    trailer = b"\x01AUTH" + bytes(40)                           # e.g. an authentication trailer
    ev = pipeline(n=20, trailer=trailer)
    ev.append(("REFLEX_JOINTS", msg("joints_t", 3).encode() + trailer))   # sample 3 again
    ev.append(("REFLEX_JOINTS", b"\x00" * 8 + bytes(40)))          # wrong fingerprint
    ev.append(("REFLEX_JOINTS", msg("joints_t", 7).encode()[:60]))   # cut short (a flood drill's)
    ev.append(("REFLEX_STATUS", b"junk"))
    ev.append(("SOMETHING_ELSE", b"abc"))
    r = recordcheck.check(write(tmp_path / "e.lcmlog", ev))
    j = r["channels"]["REFLEX_JOINTS"]
    assert (j["recorded"], j["expected"], j["missing"], j["duplicates"]) == (20, 20, 0, 1)
    assert r["foreign"] == {"REFLEX_JOINTS": 2, "REFLEX_STATUS": 1}
    assert r["other"] == {"SOMETHING_ELSE": 1}
    assert r["complete"]


def test_a_junk_seq_far_ahead_does_not_make_losses(tmp_path):
    """A stranger's joints message with seq 1e18 (issue 19, finding 6) is out of range of the
    bridge's own count: it neither counts as recorded nor raises the expected count."""
    ev = pipeline(n=50)
    ev.append(("REFLEX_JOINTS", msg("joints_t", 10**18).encode()))
    ev.append(("REFLEX_JOINTS", msg("joints_t", -5).encode()))
    r = recordcheck.check(write(tmp_path / "f.lcmlog", ev))
    j = r["channels"]["REFLEX_JOINTS"]
    assert (j["recorded"], j["expected"], j["missing"], j["out_of_range"]) == (50, 50, 0, 2)
    assert r["complete"]


def test_imu_bounded_by_the_bridge_when_the_estimator_died(tmp_path):
    """kill:estimator: its last fused imu_seq is early; the IMU samples after it are the bridge's
    own (bounded by its sample count), not out of range."""
    ev = [e for e in pipeline(n=3000) if not (e[0] == "REFLEX_STATE" and T.state_t.decode(e[1]).seq >= 500)]
    ev = [e for e in ev if not (e[0] == "REFLEX_STATUS" and T.status_t.decode(e[1]).service == "estimator"
                                and T.status_t.decode(e[1]).seq == 1)]
    r = recordcheck.check(write(tmp_path / "g.lcmlog", ev))
    imu = r["channels"]["REFLEX_IMU"]
    assert (imu["recorded"], imu["expected"], imu["missing"]) == (3000, 3000, 0) and "out_of_range" not in imu
    assert r["channels"]["REFLEX_STATE"]["expected"] == 500 and r["complete"]


def test_a_missing_log_is_an_error(tmp_path, capsys):
    assert recordcheck.main([str(tmp_path / "none.lcmlog")]) == 2
    assert "none.lcmlog" in capsys.readouterr().err
