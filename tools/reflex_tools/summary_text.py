"""The one-screen text of a summary.json, printed after a run (`reflex scenario run`, `reflex
report`, the suite's progress)."""
from __future__ import annotations


def one_screen(s: dict) -> str:
    """The one-screen summary printed after a run."""
    c = s["contact"]
    lines = [f"scenario {s['scenario']}  seed {s['seed']}  {s['duration_s']:.3f} s sample time, "
             f"{s['samples']} samples"]
    if c["occurred"]:
        lines.append(f"contact   onset {c['onset_s']:.3f} s  bodies {', '.join(c['bodies'])}  "
                     f"peak {c['peak_force_n']:.1f} N")
    else:
        lines.append("contact   none")
    lines.append(f"{'method':<15}{'threshold [N,N,Nm]':<24}{'detected':>9}{'latency ms':>12}{'FP':>5}")
    for m, r in s["methods"].items():
        if not r.get("present", True):
            continue
        thr = "/".join("-" if v is None else f"{v:.2f}" for v in r["threshold"])
        lat = "-" if r["latency_ms"] is None else f"{r['latency_ms']:.0f}"
        lines.append(f"{m:<15}{thr:<24}{str(r['detected']):>9}{lat:>12}{r['false_positives']:>5}")
    e = s["estimation"]

    def fmt(v, p):
        return "/".join("-" if x is None else f"{x:{p}}" for x in v)

    f = e.get("filter") or {}
    name = f"{f.get('kind', 'ekf').upper()}{f.get('n_states') or ''}"
    lines.append(f"estimation {name:<5} NRMSE {fmt(e['ekf']['nrmse'], '.4f')}  SNR {fmt(e['ekf']['snr_db'], '.1f')} dB")
    lines.append(f"           num   NRMSE {fmt(e['numeric']['nrmse'], '.4f')}  SNR "
                 f"{fmt(e['numeric']['snr_db'], '.1f')} dB")
    r = s["reaction"]
    if r["triggered"]:
        stop = "not at rest" if r["stopped_s"] is None else f"at rest {r['stopped_s']:.3f} s"
        lines.append(f"reaction  {r['mode']} at {r['trigger_s']:.3f} s ({r.get('reason') or ''}), {stop}")
    else:
        lines.append("reaction  none")
    i = s["isolation"]
    if i["predicted"] or i["truth"]:
        lines.append(f"isolation predicted {i['predicted']} / truth {i['truth']}   "
                     f"class {i.get('class_predicted')} / {i.get('class_truth')}")
    p = s["pipeline"]
    if p.get("wall_s"):
        tr = (s.get("run") or {}).get("transport")
        lines.append(f"pipeline  {p['mode']}{' ' + tr if tr else ''}  wall {p['wall_s']:.1f} s  real-time factor "
                     f"{p['realtime_factor']:.1f}x")
    lat = p.get("publish_to_safety_us")
    if lat:
        lines.append(f"latency   joints publish -> safety publish p50 {lat['p50_us']:.0f} us  "
                     f"p99 {lat['p99_us']:.0f} us  max {lat['max_us']:.0f} us")
    return "\n".join(lines)
