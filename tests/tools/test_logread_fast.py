"""The bulk log reader (issue 15: a campaign reads 1100 logs) gives exactly the Log of the
reference decoder (read_log(fast=False), one lcm-gen decode per event): every table with its dtype,
shape, order and NaN positions, every count (decoded, malformed, duplicates, events), the contact
and status records, truncation and the LogError of a bad file. Compared on a log of every shipped
scenario, on the bad logs of test_bad_logs.py, and on real logs with damaged payloads (wrong
fingerprint, cut or lengthened payloads, string lengths and array counts changed, repeated
samples, foreign channels), which the bulk path must hand to the decoder one by one."""
import random
import struct
from pathlib import Path

import numpy as np
import pytest

import synth
from reflex_tools import logread, paths, scenario
from reflex_tools.logread import Log, LogError, MethodSeries

from test_bad_logs import CASES, _make
from tools_helpers import reflex

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted(p.stem for p in (REPO / "config" / "scenarios").glob("*.yaml"))
MAX_S = 2.5     # [s] longer scenarios are cut (every contact scenario touches before)


def same(a, b, where="log"):
    """a and b equal in type, dtype, shape, order, NaN positions; AssertionError naming where not."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), f"{where}: {type(a)} vs {type(b)}"
        assert a.dtype == b.dtype, f"{where}: dtype {a.dtype} vs {b.dtype}"
        assert a.shape == b.shape, f"{where}: shape {a.shape} vs {b.shape}"
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), f"{where}: values differ"
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys {list(a)} vs {list(b)}"
        for k in a:
            same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), f"{where}: {type(a)}({len(a)}) vs {type(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, MethodSeries):
        assert isinstance(b, MethodSeries), where
        for k in ("seq", "utime", "wrench", "threshold"):
            same(getattr(a, k), getattr(b, k), f"{where}.{k}")
    else:
        assert type(a) is type(b), f"{where}: {type(a)} vs {type(b)}"
        assert a == b or (a != a and b != b), f"{where}: {a!r} vs {b!r}"


def assert_same_log(path, allow_truncated=True) -> Log:
    """Both readers on `path`: the same Log, or the same LogError (kind and message)."""
    try:
        ref = logread.read_log(str(path), allow_truncated=allow_truncated, fast=False)
    except LogError as e:
        with pytest.raises(LogError) as got:
            logread.read_log(str(path), allow_truncated=allow_truncated)
        assert (got.value.kind, str(got.value)) == (e.kind, str(e))
        return None
    fast = logread.read_log(str(path), allow_truncated=allow_truncated)
    for f in Log.__dataclass_fields__:
        same(getattr(ref, f), getattr(fast, f), f)
    return ref


@pytest.fixture(scope="module")
def scenario_logs(tmp_path_factory):
    if not scenario.inproc_exe().exists() or paths.have_services():
        pytest.skip(f"service executables not built in {paths.bin_dir()}")
    out = tmp_path_factory.mktemp("scen")
    logs = {}
    for name in SCENARIOS:
        import yaml

        dur = float(yaml.safe_load((REPO / "config" / "scenarios" / f"{name}.yaml").read_text())["duration_s"])
        sets = ["--set", f"duration_s={MAX_S}"] if dur > MAX_S else []
        reflex("scenario", "run", name, "--transport", "inproc", "--out", out / name, *sets)
        logs[name] = out / name / "run.lcmlog"
    return logs


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_logs_read_alike(name, scenario_logs):
    ref = assert_same_log(scenario_logs[name])
    # the comparison is not vacuous: the pipeline's channels are there, decoded
    for ch in (logread.CH_JOINTS, logread.CH_TRUTH, logread.CH_STATE, logread.CH_WRENCH, logread.CH_SAFETY):
        assert ref.counts.get(ch, 0) > 500, (ch, ref.counts)
    assert len(ref.methods) >= 2 and ref.status
    if "collision" in name or "clamping" in name:
        assert ref.contacts, f"{name}: no contact event in {MAX_S} s"
        assert any(len(b) for b in ref.truth["bodies"])


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    p = tmp_path_factory.mktemp("good") / "step.lcmlog"
    synth.write_step_log(str(p), n=300, onset_k=150, stop_k=200, fp_numeric_k=50)
    return p


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("allow_truncated", [False, True])
def test_bad_logs_read_alike(case, allow_truncated, tmp_path, good):
    assert_same_log(_make(case, tmp_path, good), allow_truncated)


def test_synth_log_reads_alike(good):
    ref = assert_same_log(good, allow_truncated=False)
    assert ref.contacts and ref.safety["seq"].size == 300


def _events(path):
    return [(ts, ch, bytes(d)) for ts, ch, d in logread.iter_events(str(path))]


def _write(path, events):
    with open(path, "wb") as f:
        for k, (ts, ch, d) in enumerate(events):
            c = ch.encode()
            f.write(struct.pack(">Iqqii", logread.SYNC, k, ts, len(c), len(d)) + c + d)


def _string_offsets(d: bytes, cls):
    """Offsets of the string length fields of payload d (as the bulk reader walks it)."""
    lay = logread._layout(cls, d)
    if lay is None:
        return []
    mask = lay[1]
    starts = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8)])) == 1)
    return [int(s) for s in starts if s >= 8]


def _damage(events, seed):
    """A copy of the events with payloads damaged the ways a foreign or broken publisher would."""
    rng = random.Random(seed)
    dec = logread._decoders()
    out = []
    for ts, ch, d in events:
        r = rng.random()
        if ch not in dec or r > 0.12:
            out.append((ts, ch, d))
            if rng.random() < 0.02:                           # the same sample twice, as is or
                b = bytearray(d)                              # with another last number
                if rng.random() < 0.5:
                    b[-2] ^= 0x5A
                out.append((ts, ch, bytes(b)))
            continue
        b = bytearray(d)
        kind = rng.randrange(9)
        if kind == 0:
            b[rng.randrange(8)] ^= 0x10                       # wrong fingerprint
        elif kind == 1:
            b = b[:rng.randrange(len(b))]                     # cut
        elif kind == 2:
            b += bytes(rng.randrange(1, 9))                   # trailing bytes (the decoder ignores them)
        elif kind == 3:
            i = rng.randrange(8, len(b))
            b[i] = rng.randrange(256)                         # one byte anywhere
        elif kind == 4:
            offs = _string_offsets(d, dec[ch])
            if offs:                                          # a string length off by a few
                o = rng.choice(offs)
                n = int.from_bytes(b[o:o + 4], "big") + rng.choice([-3, -1, 1, 2, 1 << 30])
                b[o:o + 4] = (n % (1 << 32)).to_bytes(4, "big")
        elif kind == 5 and ch == logread.CH_WRENCH:           # another method name of the same length
            i = d.find(b"mo_k")
            if i > 0:
                b[i:i + 4] = b"xx_k"
        elif kind == 6 and ch == logread.CH_WRENCH:           # array count changed (more, fewer, negative)
            b[8 + 32:8 + 34] = struct.pack(">h", rng.choice([-1, 0, 1, 7, 200]))
        elif kind == 7:
            out.append((ts, "FOREIGN_" + ch, d))              # someone else's channel
        elif kind == 8:
            b = bytearray(bytes(8)) + b[8:]                   # zero fingerprint
        out.append((ts, ch, bytes(b)))
    return out


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_damaged_payloads_read_alike(seed, tmp_path, scenario_logs):
    src = scenario_logs["platform_collision"]
    p = tmp_path / "damaged.lcmlog"
    _write(p, _damage(_events(src), seed))
    ref = assert_same_log(p)
    full = logread.read_log(str(src), fast=False)
    assert ref.malformed and sum(ref.malformed.values()) > 100, ref.malformed
    assert ref.duplicates, "no repeated sample in the damaged log"
    assert any(k.startswith("FOREIGN_") for k in ref.counts)
    assert set(ref.methods) != set(full.methods), "no method renamed"


def test_payload_damage_on_every_byte_of_one_event_per_channel(tmp_path, scenario_logs):
    """Each byte of one payload per channel changed in turn, among intact copies (the bulk group):
    numbers change, layout bytes send the payload to the decoder."""
    ev = _events(scenario_logs["link1_collision"])
    by_ch = {}
    for e in ev:
        by_ch.setdefault(e[1], e)
    out = list(ev[:400])
    for ch, (ts, _, d) in by_ch.items():
        if ch not in logread._decoders():
            continue
        for i in range(len(d)):
            b = bytearray(d)
            b[i] ^= 0xA5
            out.append((ts, ch, bytes(b)))
    p = tmp_path / "bytes.lcmlog"
    _write(p, out)
    ref = assert_same_log(p)
    assert ref.malformed and ref.duplicates


def test_truncated_scenario_log(tmp_path, scenario_logs):
    data = scenario_logs["chain_clamping"].read_bytes()
    p = tmp_path / "cut.lcmlog"
    p.write_bytes(data[:len(data) * 2 // 3])
    assert assert_same_log(p, allow_truncated=False) is None
    ref = assert_same_log(p, allow_truncated=True)
    assert ref.truncated and ref.truncated["complete_events"] > 1000


def test_keep_logs_hands_back_what_read_log_returned(good):
    with logread.keep_logs() as kept:
        a = logread.read_log(str(good))
        with logread.keep_logs() as inner:
            b = logread.read_log(str(good), fast=False)
    assert len(kept) == 1 and kept[0] is a
    assert len(inner) == 1 and inner[0] is b
    logread.read_log(str(good))
    assert len(kept) == 1      # nothing kept outside the block
