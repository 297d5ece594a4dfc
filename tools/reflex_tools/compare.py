"""`reflex scenario compare`: the paper's bench, our bench profile and our ideal profile side by
side (issue 13, item 5), from two suite directories (`reflex scenario suite --profile bench` and
`--profile ideal`, both ideally with `--protocol paper`). Writes OUT/compare.md and
OUT/compare_detection.png; every figure is read from the suites' own run summaries."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import atomic
from .paper import PAPER_T2, PAPER_THR, ROW_NAME
from .suite import _fmt

METHODS = ("direct_ekf", "mo_k135")
LABEL = {"direct_ekf": "direct (EKF)", "mo_k135": "MO k=135"}


class CompareError(Exception):
    pass


def load_suite(d: Path) -> dict:
    """{"thresholds", "latency": {scenario: {method: mean ms or None}}, "profile", "protocol"}."""
    d = Path(d)
    f = d / "suite.json"
    if not f.is_file():
        raise CompareError(f"{d}: no suite.json (expected a `reflex scenario suite` output directory)")
    suite = json.loads(f.read_text())
    lat: dict = {}
    iso: dict = {}
    for name, dirs in suite["runs"]["contact"].items():
        per = {}
        for run in dirs:
            s = json.loads((Path(run) / "summary.json").read_text())
            for m, v in s["methods"].items():
                per.setdefault(m, []).append(v.get("latency_ms"))
            c = s.get("contact") or {}
            if c.get("iso") and c.get("peak_force_n") is not None:  # the region the run's obstacle stands for
                e = iso.setdefault(name, {**c["iso"], "peaks": []})
                e["peaks"].append(float(c["peak_force_n"]))
        lat[name] = {m: (float(np.mean([x for x in v if x is not None])) if any(x is not None for x in v) else None)
                     for m, v in per.items()}
    md = (d / "report.md").read_text() if (d / "report.md").is_file() else ""
    profile = "bench" if "profile `bench`" in md else "ideal"
    protocol = "paper" if "protocol `paper`" in md else "reaction"
    return {"thresholds": suite["thresholds"], "latency": lat, "iso": iso, "profile": profile,
            "protocol": protocol, "dir": str(d)}


def compare_md(bench: dict, ideal: dict) -> str:
    L = ["# The paper's bench, our bench profile, our ideal profile\n",
         f"Bench profile: `{bench['dir']}` (protocol {bench['protocol']}); ideal profile: `{ideal['dir']}` "
         f"(protocol {ideal['protocol']}). Detection durations are means over each suite's seeds [ms]; "
         "paper: Tables II/III of the real bench. Oracle: the true projected wrench against the direct "
         "method's threshold of the same suite.\n",
         "## Thresholds (force [N] / moment [Nm])\n",
         "| method | paper bench | bench profile | ideal profile |", "|---|---|---|---|"]
    for m in METHODS:
        p = PAPER_THR.get(m)
        b, i = bench["thresholds"].get(m), ideal["thresholds"].get(m)
        cell = lambda t: f"{max(t[0], t[1]):.1f} / {t[2]:.2f}" if t else "–"  # noqa: E731
        L.append(f"| {LABEL[m]} | {p[0]} / {p[1]} | {cell(b)} | {cell(i)} |")
    L += ["", "## Detection duration [ms]\n",
          "| scenario | method | paper bench | bench profile | ideal profile |", "|---|---|---|---|---|"]
    for name in PAPER_T2:
        for m in METHODS + ("oracle",):
            paper = PAPER_T2[name].get(m, None) if m != "oracle" else None
            b = bench["latency"].get(name, {}).get(m)
            i = ideal["latency"].get(name, {}).get(m)
            L.append(f"| {ROW_NAME[name]} | {LABEL.get(m, m)} | {_fmt(paper)} | {_fmt(b, 1)} | {_fmt(i, 1)} |")
    L += ["", "## Peak contact force against the region's ISO/TS 15066 limits (bench profile)\n",
          "Region: the run summaries' contact.iso (obstacle.body_region, or the upper-limb region nearest "
          "the obstacle's stiffness); limits from config/iso_ts15066_regions.yaml (Table A.2, our reading).\n",
          "| scenario | region | peak max [N] | quasi-static limit [N] | above it | transient limit [N] | above it |",
          "|---|---|---|---|---|---|---|"]
    for name in PAPER_T2:
        e = bench.get("iso", {}).get(name)
        if not e:
            continue
        pk = max(e["peaks"])
        qs, tr = e["quasi_static_limit_n"], e["transient_limit_n"]
        n_qs = sum(p > qs for p in e["peaks"])
        n_tr = sum(p > 0 for p in e["peaks"]) if tr is None else sum(p > tr for p in e["peaks"])
        L.append(f"| {ROW_NAME[name]} | {e['name']} | {pk:.1f} | {qs:.0f} | {n_qs}/{len(e['peaks'])} | "
                 f"{'not permitted' if tr is None else f'{tr:.0f}'} | {n_tr}/{len(e['peaks'])} |")
    L += ["", "## What still separates the bench profile from the bench\n",
          "- Structural (link) flexibility and joint clearance are options (sim.structure, sim.clearance) "
          "but not in the profile: with the compliant drive train they ring up or resonate "
          "(docs/bench-profile.md); the paper's strong post-impact oscillations are missing, and the links "
          "and the clamp are detected much faster than on the bench.",
          "- The drive data (rated torque, ripple, coupling stiffness) are assumptions of the right class, "
          "not the bench's parameters; the model errors come only from the identification on simulated "
          "data, not from a real robot's unmodelled effects.",
          "- The contact objects are one Hunt–Crossley law with a region's spring constant "
          "(obstacle.body_region); the bench's pylon and a human body region differ in damping and mass "
          "(the pylon is fixed: the clamped case).", ""]
    return "\n".join(L)


def figure(bench: dict, ideal: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(PAPER_T2)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    w = 0.26
    x = np.arange(len(names))
    for ax, m in zip(axes, METHODS):
        for j, (lab, src) in enumerate((("paper bench", None), ("bench profile", bench), ("ideal profile", ideal))):
            vals = [PAPER_T2[n].get(m) if src is None else src["latency"].get(n, {}).get(m) for n in names]
            ax.bar(x + (j - 1) * w, [np.nan if v is None else v for v in vals], w, label=lab)
        ax.set_xticks(x, [ROW_NAME[n].replace(" collision", "\ncollision") for n in names], fontsize=8)
        ax.set_title(LABEL[m])
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("detection duration [ms]")
    axes[0].legend(fontsize=8)
    return atomic.finish_figure(fig, path, dpi=120)


def main_compare(args) -> int:
    try:
        bench, ideal = load_suite(Path(args.bench)), load_suite(Path(args.ideal))
    except (CompareError, OSError, KeyError, json.JSONDecodeError) as e:
        print(f"reflex scenario compare: {e}", flush=True)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic.write_text(out / "compare.md", compare_md(bench, ideal))
    figure(bench, ideal, out / "compare_detection.png")
    print(f"wrote {out / 'compare.md'} and {out / 'compare_detection.png'}")
    return 0
