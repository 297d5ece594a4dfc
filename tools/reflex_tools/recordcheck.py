"""Is a recorded log complete? Counts, per channel and per publisher, the messages the log holds
against what the publishers sent.

Every message type starts with int64 utime, int64 seq (after LCM's 8-byte fingerprint), and every
publisher numbers its messages 0, 1, 2, ... without gaps: the bridge its joints / truth (sample k)
and IMU samples, the estimator its states, the detector its wrenches and contact events, the
safety service its commands, every service its status messages (REFLEX_STATUS: one publisher per
`service`). A missing seq below the highest one recorded is a lost message. Losses at the tail are
caught by the publishers' own counters in their last status (every service publishes one on
exit; the recorder keeps recording 250 ms after it is told to stop, which the launcher does last): bridge `samples` (one joints and one truth
message per sample), `imu_dropped` (IMU samples a fault drill withheld: never sent), estimator
`published`, detector `samples` (one wrench each) and `contact_events`, safety `commands`; the
estimator's newest fused `imu_seq` bounds the IMU. A message counts by its fingerprint and seq
and length (not decoded: shorter than the type's shortest encoding is foreign); a seq far beyond
its publisher's own count is out of range, not a message of it.

    python -m reflex_tools.recordcheck LOG [--json]
"""
from __future__ import annotations

import argparse
import json
import struct
import sys
from collections import defaultdict

from .paths import (
    CH_CONTACT, CH_IMU, CH_JOINTS, CH_RESET, CH_SAFETY, CH_STATE, CH_STATUS, CH_TRUTH,
    CH_WRENCH, ensure_types)

# channel -> (type name, status service, counter giving the number sent; None: seq only)
PUBLISHERS = {
    CH_JOINTS: ("joints_t", "bridge", "samples"),
    CH_TRUTH: ("truth_t", "bridge", "samples"),
    CH_IMU: ("imu_t", "bridge", None),
    CH_STATE: ("state_t", "estimator", "published"),
    CH_WRENCH: ("wrench_t", "detector", "samples"),
    CH_CONTACT: ("contact_t", "detector", "contact_events"),
    CH_SAFETY: ("safety_cmd_t", "safety", "commands"),
    CH_RESET: ("reset_t", None, None),
}
STATUS = CH_STATUS
MAX_GAPS = 20   # gap ranges listed per publisher (the counts are always complete)
# [messages] a seq this far beyond the publisher's own count (its last status) is not its own: the
# count lags the newest message by at most a status period (~100 messages at 1 kHz)
OUT_OF_RANGE = 1000


def _gaps(seqs: set, expected: int, limit: int = MAX_GAPS) -> list:
    """[first, last] ranges of 0..expected-1 that are not in seqs (at most `limit`)."""
    out = []
    k = 0
    for s in sorted(x for x in seqs if 0 <= x < expected) + [expected]:
        if s > k:
            out.append([k, s - 1])
            if len(out) >= limit:
                break
        k = s + 1
    return out


def _entry(seqs: set, dups: int, sent=None, extra_missing: int = 0, bound=None) -> dict:
    """recorded / expected for one publisher. expected: the highest seq recorded + 1, or the
    publisher's own count `sent` if that is higher. A seq below 0, or more than OUT_OF_RANGE beyond
    `bound` (default `sent`: the publisher's own count), is no message of that publisher's
    numbering (junk or a stranger's): counted as out_of_range, not as recorded, and it does not
    raise the expected count."""
    bound = sent if bound is None else bound
    limit = int(bound) + OUT_OF_RANGE if bound is not None else None
    ours = {x for x in seqs if x >= 0 and (limit is None or x < limit)}
    top = max(ours) + 1 if ours else 0
    expected = max(top, int(sent) if sent is not None else 0) - extra_missing
    recorded = len(ours)
    e = {"recorded": recorded, "expected": expected, "missing": max(0, expected - recorded)}
    if dups:
        e["duplicates"] = dups
    if len(seqs) > len(ours):
        e["out_of_range"] = len(seqs) - len(ours)
    if e["missing"]:
        e["gaps"] = _gaps(ours, expected + extra_missing)
    return e


def check(path: str) -> dict:
    """The completeness of the log at `path`: {"channels": {channel: {recorded, expected, missing,
    [duplicates], [gaps]}}, "status": {service: ...}, "other": {channel: n}, "foreign": {channel: n},
    "recorded", "expected", "missing", "complete"}."""
    import lcm

    t = ensure_types()
    fp = {ch: getattr(t, name)._get_packed_fingerprint() for ch, (name, _, _) in PUBLISHERS.items()}
    # a default message (empty strings and arrays) is the shortest valid encoding: shorter is cut
    minlen = {ch: len(getattr(t, name)().encode()) for ch, (name, _, _) in PUBLISHERS.items()}
    status_fp = t.status_t._get_packed_fingerprint()
    seqs = defaultdict(set)
    dups = defaultdict(int)
    n = defaultdict(int)
    foreign = defaultdict(int)
    other = defaultdict(int)
    last_status = {}                 # service -> (seq, decoded status)
    imu_fused_max = -1
    log = lcm.EventLog(str(path), "r")
    try:
        for ev in log:
            ch, data = ev.channel, ev.data
            if ch == STATUS:
                try:
                    m = t.status_t.decode(data)
                except Exception:    # foreign or damaged: not a status of ours
                    foreign[ch] += 1
                    continue
                key = (ch, m.service)
                n[key] += 1
                if m.seq in seqs[key]:
                    dups[key] += 1
                seqs[key].add(m.seq)
                if m.service not in last_status or m.seq > last_status[m.service][0]:
                    last_status[m.service] = (m.seq, m)
                continue
            if ch not in fp:
                other[ch] += 1
                continue
            if len(data) < minlen[ch] or data[:8] != fp[ch]:
                foreign[ch] += 1
                continue
            seq = struct.unpack_from(">q", data, 16)[0]
            key = (ch, "")
            n[key] += 1
            if seq in seqs[key]:
                dups[key] += 1
            seqs[key].add(seq)
            if ch == CH_STATE and len(data) >= 40:   # utime, seq, answers_seq, imu_seq
                imu_fused_max = max(imu_fused_max, struct.unpack_from(">q", data, 32)[0])
    finally:
        log.close()

    def counter(service, name):
        st = last_status.get(service)
        if st is None or name is None:
            return None
        c = dict(zip(st[1].counter_names, st[1].counter_values))
        return c.get(name)

    channels = {}
    for ch, (_, svc, cname) in PUBLISHERS.items():
        key = (ch, "")
        sent = counter(svc, cname)
        if ch == CH_IMU:
            # sent up to the newest sample the estimator fused; a drill's withheld samples never were
            withheld = counter("bridge", "imu_dropped") or 0
            if n[key] == 0 and imu_fused_max < 0:
                continue
            # IMU sample k is never published after joint sample k: the bridge's count bounds it
            samples = counter("bridge", "samples")
            channels[ch] = _entry(seqs[key], dups[key], sent=imu_fused_max + 1, extra_missing=withheld,
                                  bound=max(samples or 0, imu_fused_max + 1))
            if withheld:
                channels[ch]["withheld_by_drill"] = withheld
            continue
        if n[key] == 0 and not sent:
            continue
        channels[ch] = _entry(seqs[key], dups[key], sent=sent)
    status = {svc: _entry(seqs[(STATUS, svc)], dups[(STATUS, svc)])
              for svc in sorted(last_status)}
    rec = sum(e["recorded"] for e in channels.values()) + sum(e["recorded"] for e in status.values())
    exp = sum(e["expected"] for e in channels.values()) + sum(e["expected"] for e in status.values())
    miss = sum(e["missing"] for e in channels.values()) + sum(e["missing"] for e in status.values())
    return {"channels": channels, "status": status, "other": dict(other), "foreign": dict(foreign),
            "recorded": rec, "expected": exp, "missing": miss, "complete": miss == 0}


def format_table(res: dict) -> str:
    rows = [(ch, e) for ch, e in res["channels"].items()] + \
           [(f"{STATUS}[{svc}]", e) for svc, e in res["status"].items()]
    w = max([len(r[0]) for r in rows] + [10])
    lines = [f"{'channel':<{w}}  {'recorded':>9} {'expected':>9} {'missing':>8}"]
    for name, e in rows:
        note = ""
        if e.get("gaps"):
            g = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in e["gaps"][:6])
            note = f"  gaps {g}" + (" ..." if len(e["gaps"]) > 6 else "")
        if e.get("duplicates"):
            note += f"  duplicates {e['duplicates']}"
        if e.get("out_of_range"):
            note += f"  out of range {e['out_of_range']}"
        lines.append(f"{name:<{w}}  {e['recorded']:>9} {e['expected']:>9} {e['missing']:>8}{note}")
    lines.append(f"{'total':<{w}}  {res['recorded']:>9} {res['expected']:>9} {res['missing']:>8}"
                 f"  {'complete' if res['complete'] else 'INCOMPLETE'}")
    for ch, k in sorted(res["other"].items()):
        lines.append(f"{ch:<{w}}  {k:>9} (other channel: no seq check)")
    for ch, k in sorted(res["foreign"].items()):
        lines.append(f"{ch:<{w}}  {k:>9} (foreign or undecodable on this channel)")
    return "\n".join(lines)


def one_line(res: dict) -> str:
    """The run's record in one line (the CLI prints it after the summary)."""
    r = res.get("recorder", {})
    drops = f"; recorder: kernel drops {r['kernel_drops']}" if "kernel_drops" in r else ""
    if res["complete"]:
        return f"record    complete: {res['recorded']} of {res['expected']} messages{drops}"
    worst = [(e["missing"], ch) for ch, e in res["channels"].items() if e["missing"]] + \
            [(e["missing"], f"{STATUS}[{svc}]") for svc, e in res["status"].items() if e["missing"]]
    what = ", ".join(f"{ch} {m}" for m, ch in sorted(worst, reverse=True)[:4])
    return f"record    INCOMPLETE: {res['missing']} of {res['expected']} messages missing ({what}){drops}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="recordcheck", description=__doc__.split("\n")[0])
    ap.add_argument("log")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args(argv)
    try:
        res = check(a.log)
    except (OSError, ValueError) as e:
        print(f"recordcheck: {a.log}: {e}", file=sys.stderr)
        return 2
    print(json.dumps(res, indent=2) if a.json else format_table(res))
    return 0 if res["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
