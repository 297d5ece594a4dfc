"""`reflex campaign report DIR`: the distributions of a campaign (docs/campaigns.md, "Report").

Everything comes from the run folders (result.json, and signals.npz for the threshold trade-off)
and the campaign's thresholds.json; nothing is re-run. Writes DIR/report/report.md and PNGs."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import atomic, body_regions
from .campaign import crossing_count, detector_thresholds, first_crossing_ms, load_signals
from .campaign_spec import DEFAULT_FACTORS, SpecError, resolve_file

# ISO/TS 15066:2016 Annex A body regions: the repository's one table (body_regions.py reads
# config/iso_ts15066_regions.yaml; Table A.2 force limits, Table A.3 spring constants).
def iso_limits(region: str) -> tuple[float, float | None]:
    """(quasi-static, transient) force limits [N] of a region of the table (transient None: not
    permitted)."""
    r = body_regions.load()[region]
    return float(r["quasi_static_N"]), (None if r["transient_N"] is None else float(r["transient_N"]))


def iso_region(stiffness_N_per_m: float, body_region: str | None = None) -> str:
    """The run's obstacle.body_region if it names one, else the upper-limb region whose
    effective spring constant is nearest (in ratio) to the obstacle's stiffness."""
    return body_region or body_regions.nearest_upper_limb(stiffness_N_per_m)


def load_campaign(d: Path):
    man = d / "campaign.json"
    if not man.exists():
        raise SpecError(f"{d}: not a campaign directory (no campaign.json; made by reflex campaign run)")
    results = []
    for f in sorted((d / "runs").glob("*/result.json")):
        r = json.loads(f.read_text())
        r["_dir"] = f.parent
        results.append(r)
    thr = json.loads((d / "thresholds.json").read_text()) if (d / "thresholds.json").exists() else None
    return json.loads(man.read_text()), results, thr


def _q(vals, p):
    return float(np.percentile(vals, p)) if len(vals) else None


def _f(v, p=1):
    return "–" if v is None else f"{v:.{p}f}"


def poisson_upper(n: int, t_h: float, conf=0.95) -> float | None:
    """One-sided upper confidence bound of a Poisson rate [1/h] with n events in t_h hours
    (3.0 / t for n = 0, the rule of three)."""
    if t_h <= 0:
        return None
    from scipy.stats import chi2

    return float(chi2.ppf(conf, 2 * (n + 1)) / 2.0 / t_h)


def report(d: Path, out: Path | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import yaml

    man, results, thr_doc = load_campaign(d)
    out = out or (d / "report")
    out.mkdir(parents=True, exist_ok=True)
    spec = yaml.safe_load((d / "spec.yaml").read_text()) if (d / "spec.yaml").exists() else {}
    from .methods import ORACLE, methods as all_methods

    methods = spec.get("methods") or (all_methods() + [ORACLE])
    factors = sorted(set([float(f) for f in spec.get("tradeoff_factors", DEFAULT_FACTORS)] + [1.0]))
    ok = [r for r in results if r["status"] == "ok"]
    failed = [r for r in results if r["status"] != "ok"]
    free = [r for r in ok if r["kind"] == "free"]
    contact = [r for r in ok if r["kind"] == "contact"]
    camp_thr = (thr_doc or {}).get("thresholds") or detector_thresholds(resolve_file("config/detector.yaml"))
    src = (thr_doc or {}).get("source", "config")
    dfac = (thr_doc or {}).get("factor")
    scen = sorted({r["scenario"] for r in contact})
    L = [f"# Campaign `{man.get('name')}`\n",
         f"Spec `{man.get('spec')}` (hash {man.get('spec_hash')}); {len(results)} of {man.get('runs')} runs "
         f"done, {len(failed)} failed; {len(contact)} contact runs over {len(scen)} scenario(s), "
         f"{len(free)} contact-free runs ({sum(r.get('contact_free_s') or 0 for r in free) / 60:.1f} min of "
         "motion after each run's first 0.2 s).\n"]
    if src == "contact_free":
        L.append(f"**Thresholds: derived from this campaign's {len(free)} contact-free runs**: {dfac:g} × the "
                 "largest |estimate| per axis over all of them (paper V-C), the contact runs used them.\n")
    else:
        L.append("**Thresholds: the configured ones** (config/detector.yaml, or each run's detector_config); "
                 "the contact-free runs measure their false positives.\n")
    L.append("| method | Fx [N] | Fy [N] | Mz [Nm] |\n|---|---|---|---|")
    for m, v in camp_thr.items():
        L.append(f"| {m} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.3f} |")
    L.append("")

    # -- detection delay distributions
    L.append("## Detection delay per scenario and method\n")
    L.append("Δt_det = first sample over the threshold − contact onset (analysis.py), at the thresholds the "
             "run used. The oracle (true projected wrench against the direct_ekf threshold) is the bound no "
             "estimate can beat with these thresholds. The robot reacts on the detector's primary method "
             "(direct_ekf unless a run's detector config says otherwise): a slower method that the retracting "
             "robot's contact force never brings over its threshold counts as not detected.\n")
    L.append("| scenario | method | runs | detected | median [ms] | p90 [ms] | max [ms] |\n|---|---|---|---|---|---|---|")
    fig, axes = plt.subplots(1, max(1, len(scen)), figsize=(4.2 * max(1, len(scen)), 3.6), squeeze=False)
    for ax, s in zip(axes[0], scen):
        rs = [r for r in contact if r["scenario"] == s]
        for m in methods:
            v = [r["summary"]["methods"].get(m, {}).get("latency_ms") for r in rs]
            det = np.array(sorted(x for x in v if x is not None))
            L.append(f"| {s} | {m} | {len(v)} | {len(det)} | {_f(_q(det, 50))} | {_f(_q(det, 90))} | "
                     f"{_f(det.max() if len(det) else None)} |")
            if len(det):
                y = np.arange(1, len(det) + 1) / len(v)   # undetected runs keep the ECDF below 1
                ax.step(det, y, where="post", label=f"{m} ({len(det)}/{len(v)})",
                        ls="--" if m == ORACLE else "-")
        ax.set_title(s)
        ax.set_xlabel("detection delay [ms]")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("fraction of runs detected within")
    fig.tight_layout()
    atomic.save_figure(fig, out / "delay_ecdf.png", dpi=110)
    plt.close(fig)
    L.append("\n![detection delay ECDF](delay_ecdf.png)\n")

    # -- false positives per hour
    L.append("## False positives per hour of contact-free motion\n")
    hours = sum(r.get("contact_free_s") or 0 for r in free) / 3600.0
    fp = {}
    sigs = {id(r): load_signals(r["_dir"]) for r in free}
    for m in methods:
        t = camp_thr.get(m if m != ORACLE else "direct_ekf")
        n = 0
        for r in free:
            w = sigs[id(r)].get(f"w_{m}")
            if m == ORACLE:
                continue   # the true contact wrench is zero in a contact-free run
            n += crossing_count(w, t) if w is not None and t else 0
        fp[m] = n
    L.append(f"{len(free)} contact-free runs, {hours * 60:.1f} min; a false positive is a rising edge of "
             "any |F_i| > thr_i. Upper bound: one-sided 95 % Poisson bound (3 / T for none).\n")
    cvfp = {}
    if src == "contact_free" and len(free) >= 2:
        L.append(f"These runs made the thresholds (in-sample); the last columns judge each half of them by "
                 f"the thresholds of the other half ({dfac:g} × its largest |estimate|, 2-fold by run index), "
                 "which is what unseen contact-free motion would meet.\n")
        cvfp = {m: _crossvalidated_fp(free, sigs, m, dfac) for m in methods if m != ORACLE}
    L.append("| method | false positives | per hour | 95 % upper bound per hour |"
             + (" held out (2-fold) | per hour | 95 % upper bound |\n|---|---|---|---|---|---|---|" if cvfp else "\n|---|---|---|---|"))
    for m in methods:
        if m == ORACLE:
            continue
        row = f"| {m} | {fp[m]} | {_f(fp[m] / hours if hours else None)} | {_f(poisson_upper(fp[m], hours))} |"
        if cvfp:
            c = cvfp.get(m)
            row += (f" {c} | {_f(c / hours if hours else None)} | {_f(poisson_upper(c, hours))} |" if c is not None
                    else " – | – | – |")
        L.append(row)
    L.append("")
    if hours:
        fig, ax = plt.subplots(figsize=(6, 3.2))
        ms = [m for m in methods if m != ORACLE]
        ax.bar(ms, [fp[m] / hours for m in ms], label="measured")
        ax.plot(ms, [poisson_upper(fp[m], hours) for m in ms], "k_", ms=20, label="95 % upper bound")
        ax.set_ylabel("false positives per hour")
        ax.set_title(f"{hours * 60:.1f} min contact-free")
        ax.legend(fontsize=8)
        fig.tight_layout()
        atomic.save_figure(fig, out / "false_positives.png", dpi=110)
        plt.close(fig)
        L.append("![false positives per hour](false_positives.png)\n")

    # -- trade-off, recomputed from the kept signals
    xl = ("threshold factor over the contact-free maximum" if src == "contact_free"
          else "scale of the configured thresholds")
    xs = [f * (dfac if src == "contact_free" else 1.0) for f in factors]
    L.append("## Threshold trade-off\n")
    L.append(f"Recomputed from the signals each run kept (signals.npz: |estimate| per axis after the first 0.2 s "
             f"of a contact-free run, and over 250 ms from a contact run's onset) for the thresholds scaled "
             f"by each factor; x: {xl}. A contact run's robot reacted at the thresholds it used, so a larger "
             "threshold that the retracting robot no longer reaches counts as not detected (censored): "
             "the delays above 1× are lower bounds of what a robot reacting later would see.\n")
    # Thresholds derived from these very runs never cross in them at factor >= 1: the false-positive
    # side of the trade-off is then 2-fold cross-validated (odd runs' thresholds on the even runs
    # and the other way round), so every run is judged by thresholds it did not make.
    cv = src == "contact_free" and len(free) >= 2
    if cv:
        L.append("The contact-free runs made the thresholds, so their own false positives at factor ≥ 1 are "
                 "zero by construction: the false-positive rates below are **2-fold cross-validated** — "
                 "thresholds derived (× factor) from the runs of odd index, counted on those of even index, "
                 "and the other way round.\n")
    head = "| method | " + " | ".join(f"{x:g}" for x in xs) + " |"
    L.append("False positives per hour:\n\n" + head + "\n|---" * 1 + "|---" * len(xs) + "|")
    trade = {}
    csigs = {id(r): load_signals(r["_dir"]) for r in contact}
    for m in methods:
        base = camp_thr.get(m if m != ORACLE else "direct_ekf")
        if not base:
            continue
        fph, med, rate = [], [], []
        for f in factors:
            t = [f * b for b in base]
            if cv:
                n = _crossvalidated_fp(free, sigs, m, f * dfac)
            else:
                n = sum(crossing_count(sigs[id(r)][f"w_{m}"], t) for r in free if f"w_{m}" in sigs[id(r)])
            fph.append(n / hours if hours and m != ORACLE and n is not None else None)
            dl = []
            for r in contact:
                sg = csigs[id(r)]
                if f"w_{m}" not in sg or r.get("onset_us") is None:
                    continue
                run_thr = r["summary"]["methods"].get(m, {}).get("threshold") or base
                dl.append(first_crossing_ms(sg[f"u_{m}"], sg[f"w_{m}"], [f * b for b in run_thr], r["onset_us"]))
            got = [x for x in dl if x is not None]
            med.append(_q(got, 50))
            rate.append(len(got) / len(dl) if dl else None)
        trade[m] = (fph, med, rate)
    for m, (fph, _, _) in trade.items():
        if m != ORACLE:
            L.append(f"| {m} | " + " | ".join(_f(v) for v in fph) + " |")
    L.append("\nMedian detection delay [ms] (fraction of contact runs detected within 250 ms):\n\n" + head
             + "\n|---" + "|---" * len(xs) + "|")
    for m, (_, med, rate) in trade.items():
        L.append(f"| {m} | " + " | ".join(f"{_f(a)} ({_f(b, 2)})" for a, b in zip(med, rate)) + " |")
    L.append("")
    if trade:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
        for m, (fph, med, rate) in trade.items():
            if m != ORACLE and hours:
                a1.plot(xs, [v if v is not None else np.nan for v in fph], "o-", label=m)
            a2.plot(xs, [v if v is not None else np.nan for v in med], "o-" if m != ORACLE else "k--", label=m)
        a1.set_yscale("symlog", linthresh=1.0)
        a1.set_xlabel(xl)
        a1.set_ylabel("false positives per hour")
        a2.set_xlabel(xl)
        a2.set_ylabel("median detection delay [ms]")
        for a in (a1, a2):
            a.grid(alpha=0.3)
            a.legend(fontsize=7)
        fig.tight_layout()
        atomic.save_figure(fig, out / "tradeoff.png", dpi=110)
        plt.close(fig)
        L.append("![threshold trade-off](tradeoff.png)\n")

    # -- peak force vs speed, ISO/TS 15066
    L.append("## Peak contact force against the speed at contact, ISO/TS 15066\n")
    L.append("Peak = largest true contact force of the run; speed = true platform speed at onset. The obstacle "
             "stands for its obstacle.body_region, or else for the upper-limb region whose ISO/TS 15066 effective "
             "spring constant is nearest its stiffness; limits of ISO/TS 15066:2016 Annex A Table A.2 from "
             "config/iso_ts15066_regions.yaml, quasi-static, transient = 2× (docs/campaigns.md).\n")
    L.append("| scenario | region | runs | peak median [N] | peak max [N] | quasi-static limit [N] | above it | "
             "transient limit [N] | above it |\n|---|---|---|---|---|---|---|---|---|")
    fig, ax = plt.subplots(figsize=(6.5, 4))
    regions_seen = set()
    for s in scen:
        rs = [r for r in contact if r["scenario"] == s]
        by_region = {}
        for r in rs:
            k = r["params"].get("obstacle.stiffness_N_per_m") or _scenario_stiffness(s)
            by_region.setdefault(iso_region(float(k), r["params"].get("obstacle.body_region")), []).append(r)
        for reg, lst in sorted(by_region.items()):
            pk = np.array([r["summary"]["contact"]["peak_force_n"] for r in lst])
            qs, tr = iso_limits(reg)
            tr_txt = "not permitted" if tr is None else f"{tr:.0f}"
            above_tr = int(np.sum(pk > 0)) if tr is None else int(np.sum(pk > tr))
            L.append(f"| {s} | {body_regions.load()[reg]['name']} | {len(lst)} | {_f(_q(pk, 50))} | {_f(pk.max())} | {qs:.0f} | "
                     f"{int(np.sum(pk > qs))} | {tr_txt} | {above_tr} |")
            regions_seen.add(reg)
        sp = [r.get("contact_speed_mps") or r["params"].get("approach_speed_mps") for r in rs]
        ax.scatter(sp, [r["summary"]["contact"]["peak_force_n"] for r in rs], s=12, label=s)
    for reg in sorted(regions_seen):
        qs, tr = iso_limits(reg)
        ax.axhline(qs, ls="--", lw=1, color="gray")
        ax.text(ax.get_xlim()[0], qs, f" {body_regions.load()[reg]['name']} quasi-static {qs:.0f} N", fontsize=7, va="bottom")
        if tr is not None:
            ax.axhline(tr, ls=":", lw=1, color="gray")
            ax.text(ax.get_xlim()[0], tr, f" {body_regions.load()[reg]['name']} transient {tr:.0f} N", fontsize=7, va="bottom")
    ax.set_xlabel("speed at contact [m/s]")
    ax.set_ylabel("peak contact force [N]")
    if regions_seen:
        ax.set_ylim(0, max(ax.get_ylim()[1], 1.08 * max(iso_limits(r)[1] or iso_limits(r)[0] for r in regions_seen)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    atomic.save_figure(fig, out / "peak_force.png", dpi=110)
    plt.close(fig)
    L.append("\n![peak force](peak_force.png)\n")

    if failed:
        L.append("## Failed runs\n\n| run | scenario | parameters | reason |\n|---|---|---|---|")
        for r in failed:
            L.append(f"| {r['index']} ({r['run_id']}) | {r['scenario']} | `{json.dumps(r['params'])}` | "
                     f"{(r.get('reason') or '').replace('|', '/')} |")
        L.append("")
    p = out / "report.md"
    atomic.write_text(p, "\n".join(L) + "\n")
    print(f"report: {p}")
    return p


def _crossvalidated_fp(free, sigs, m, factor):
    """False positives of method m over the contact-free runs, each half judged by the thresholds
    (factor x the largest |estimate| per axis) of the other half (by run index parity)."""
    halves = [[r for r in free if r["index"] % 2 == k and f"w_{m}" in sigs[id(r)]] for k in (0, 1)]
    if not all(halves):
        return None
    n = 0
    for a, b in ((0, 1), (1, 0)):
        peak = np.max([np.max(sigs[id(r)][f"w_{m}"], axis=0) for r in halves[a] if len(sigs[id(r)][f"w_{m}"])], axis=0)
        n += sum(crossing_count(sigs[id(r)][f"w_{m}"], factor * peak) for r in halves[b])
    return n


def _scenario_stiffness(name: str) -> float:
    import yaml

    from .campaign_spec import scenario_dir

    doc = yaml.safe_load((scenario_dir() / f"{name}.yaml").read_text())
    return float((doc.get("obstacle") or {}).get("stiffness_N_per_m", 75000.0))
