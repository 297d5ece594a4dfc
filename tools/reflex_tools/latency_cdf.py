"""Latency CDF figure from a per-sample latency CSV (bench-bridge --out DIR writes DIR/latencies.csv):
one empirical CDF per series, log time axis, p99 marked.

    python -m reflex_tools.latency_cdf latencies.csv --out latency_cdf.png

The CSV has the header `series,sample,latency_us` and one row per sample (a series name with commas
is quoted). A file without samples, with another header, a short row, or a latency that is not a
finite number >= 0 is refused with the file and line (exit 2); nothing is drawn then."""
from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

from reflex_tools import atomic, metrics

HEADER = ["series", "sample", "latency_us"]


def ecdf(values):
    """The empirical CDF of `values`: the sorted values and i/n for i = 1..n (as numpy arrays)."""
    import numpy as np

    x = np.sort(np.asarray(values, dtype=float))
    return x, np.arange(1, len(x) + 1) / max(len(x), 1)


def read_csv(path) -> dict[str, list[float]]:
    """Series name -> latencies [us] in file order; ValueError naming path:line on a bad file."""
    path = Path(path)
    out: dict[str, list[float]] = {}
    with path.open(newline="") as f:
        rows = csv.reader(f)
        head = next(rows, None)
        if head != HEADER:
            raise ValueError(f"{path}:1: expected the header {','.join(HEADER)}, got "
                             f"{','.join(head) if head else 'an empty file'}")
        for row in rows:
            line = rows.line_num
            if not row:
                continue
            if len(row) != 3:
                raise ValueError(f"{path}:{line}: expected 3 fields (series,sample,latency_us), got {len(row)}")
            try:
                v = float(row[2])
            except ValueError:
                raise ValueError(f"{path}:{line}: latency_us '{row[2]}': expected a number") from None
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"{path}:{line}: latency_us {row[2]}: expected a finite number >= 0")
            out.setdefault(row[0], []).append(v)
    if not out:
        raise ValueError(f"{path}: no samples (only the header)")
    return out


def figure(series: dict[str, list[float]], path, title: str = "per-sample latency",
           goal_us: float | None = None) -> Path:
    """Draws one CDF per series to `path` (written whole or not at all)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # tall enough for a legend below the axes (one line per series): no curve hidden under it
    fig, ax = plt.subplots(figsize=(9, 4.5 + 0.16 * len(series)))
    colours = plt.get_cmap("tab20").colors
    styles = ["-", "--", ":", "-."]  # a new style each time the 20 colours wrap
    for i, (name, v) in enumerate(series.items()):
        x, y = ecdf(v)
        ax.plot(x, y, lw=1.2, color=colours[i % len(colours)], ls=styles[(i // len(colours)) % len(styles)],
                label=f"{name} (n {len(v)}, p99 {metrics.percentiles(v)['p99_us']:.0f} us)")
    if goal_us is not None:
        ax.axvline(goal_us, color="k", ls="--", lw=0.8, label=f"goal {goal_us:g} us")
    ax.axhline(0.99, color="grey", ls=":", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("latency [us]")
    ax.set_ylabel("fraction of samples")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=1, frameon=False)
    return atomic.finish_figure(fig, path, dpi=120)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="latency_cdf", description=__doc__.split("\n")[0])
    ap.add_argument("csv", help="per-sample latencies: series,sample,latency_us")
    ap.add_argument("--out", required=True, help="the PNG to write")
    ap.add_argument("--title", default="bench-bridge: per-sample latency (lockstep, udpm)")
    ap.add_argument("--goal-us", type=float, default=None, help="a vertical goal line [us]")
    a = ap.parse_args(argv)
    try:
        series = read_csv(a.csv)
    except (OSError, ValueError, csv.Error) as e:
        print(f"latency_cdf: {e}", file=sys.stderr)
        return 2
    try:
        out = figure(series, a.out, a.title, a.goal_us)
    except OSError as e:
        print(f"latency_cdf: {a.out}: cannot write the figure: {e}", file=sys.stderr)
        return 1
    for name, v in series.items():
        q = metrics.percentiles(v)
        print(f"  {name}: n {q['n']}, p50 {q['p50_us']:.1f} us, p99 {q['p99_us']:.1f} us, max {q['max_us']:.1f} us")
    print(f"latency_cdf: figure {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
