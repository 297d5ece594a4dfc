"""reflex_tools.latency_cdf (the figure of bench-bridge --out DIR): draws one empirical CDF per
series of a small per-sample CSV (known values: the sorted samples against i/n), and refuses an
empty or corrupt file with the file and line, exit 2, and no figure."""
from __future__ import annotations

import numpy as np
import pytest

from reflex_tools import atomic, latency_cdf

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def write(path, text):
    path.write_text(text)
    return path


def test_ecdf_known_values():
    x, y = latency_cdf.ecdf([30.0, 10.0, 20.0, 40.0])
    assert list(x) == [10.0, 20.0, 30.0, 40.0]
    assert list(y) == [0.25, 0.5, 0.75, 1.0]
    x, y = latency_cdf.ecdf([])
    assert len(x) == 0 and len(y) == 0


def test_draws_one_cdf_per_series_from_a_small_csv(tmp_path, monkeypatch, capsys):
    # two series, one with commas in its (quoted) name, rows of the two interleaved
    a = [5.0, 1.0, 3.0, 2.0, 4.0]
    b = [100.0, 300.0, 200.0]
    rows = ["series,sample,latency_us"]
    for i in range(5):
        rows.append(f"in-process sample: 4 substeps,{i},{a[i]}")
        if i < 3:
            rows.append(f'"lockstep cycle: one CPU, filter",{i},{b[i]}')
    csv = write(tmp_path / "latencies.csv", "\n".join(rows) + "\n")
    assert latency_cdf.read_csv(csv) == {"in-process sample: 4 substeps": a,
                                         "lockstep cycle: one CPU, filter": b}
    seen = {}
    real = atomic.finish_figure

    def keep(fig, path, **kw):
        seen["lines"] = {ln.get_label(): (np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float))
                         for ln in fig.axes[0].get_lines() if not ln.get_label().startswith("_")}
        seen["xscale"] = fig.axes[0].get_xscale()
        return real(fig, path, **kw)

    monkeypatch.setattr(latency_cdf.atomic, "finish_figure", keep)
    png = tmp_path / "latency_cdf.png"
    assert latency_cdf.main([str(csv), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 5000
    lines = seen["lines"]
    assert len(lines) == 2 and seen["xscale"] == "log"
    (la, (xa, ya)), = [(k, v) for k, v in lines.items() if k.startswith("in-process")]
    (lb, (xb, yb)), = [(k, v) for k, v in lines.items() if k.startswith("lockstep")]
    assert list(xa) == [1, 2, 3, 4, 5] and np.allclose(ya, [0.2, 0.4, 0.6, 0.8, 1.0])
    assert list(xb) == [100, 200, 300] and np.allclose(yb, [1 / 3, 2 / 3, 1.0])
    assert "n 5" in la and "n 3" in lb
    out = capsys.readouterr().out
    # numpy's interpolated p50 of 1..5 is 3, of 100..300 is 200
    assert "in-process sample: 4 substeps: n 5, p50 3.0 us" in out
    assert "lockstep cycle: one CPU, filter: n 3, p50 200.0 us" in out and f"figure {png}" in out


@pytest.mark.parametrize("text, says", [
    ("", "1: expected the header series,sample,latency_us, got an empty file"),
    ("series,sample,latency_us\n", "no samples (only the header)"),
    ("series,sample,latency_us\n\n\n", "no samples (only the header)"),
    ("name,latency\na,1\n", "1: expected the header series,sample,latency_us, got name,latency"),
    ("series,sample,latency_us\na,0,1.5\na,1\n", "3: expected 3 fields (series,sample,latency_us), got 2"),
    ("series,sample,latency_us\na,0,1.5\na,1,fast\n", "3: latency_us 'fast': expected a number"),
    ("series,sample,latency_us\na,0,-2\n", "2: latency_us -2: expected a finite number >= 0"),
    ("series,sample,latency_us\na,0,nan\n", "2: latency_us nan: expected a finite number >= 0"),
    ("series,sample,latency_us\na,0,inf\n", "2: latency_us inf: expected a finite number >= 0"),
])
def test_refuses_an_empty_or_corrupt_csv(tmp_path, capsys, text, says):
    csv = write(tmp_path / "bad.csv", text)
    png = tmp_path / "bad.png"
    assert latency_cdf.main([str(csv), "--out", str(png)]) == 2
    err = capsys.readouterr().err
    assert f"latency_cdf: {csv}" in err and says in err, err
    assert not png.exists()


def test_refuses_a_binary_file_and_a_missing_one(tmp_path, capsys):
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"series,sample,latency_us\n\xff\xfe\x00\x81,0,1\n")
    assert latency_cdf.main([str(binary), "--out", str(tmp_path / "a.png")]) == 2
    assert latency_cdf.main([str(tmp_path / "none.csv"), "--out", str(tmp_path / "b.png")]) == 2
    err = capsys.readouterr().err
    assert "none.csv" in err
    assert not list(tmp_path.glob("*.png"))
