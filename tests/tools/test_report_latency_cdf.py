"""bench-latency's latency CDF figure (latency_cdf.png, written beside latency.json) on known
samples: each curve is the empirical CDF of its samples (sorted values, i/n), the goal marked."""
import numpy as np

from reflex_tools import atomic, bench_latency


def test_cdf_figure_known_samples(tmp_path, monkeypatch):
    seen = {}
    real = atomic.finish_figure

    def keep(fig, path, **kw):
        seen["lines"] = {ln.get_label(): (np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float))
                         for ln in fig.axes[0].get_lines()}
        return real(fig, path, **kw)

    monkeypatch.setattr(bench_latency.atomic, "finish_figure", keep)
    rng = np.random.default_rng(3)
    p2p = rng.permutation(np.arange(1, 101)) * 3.0          # 3, 6, ..., 300 us, shuffled
    acc = {"one": {"p2p": list(p2p), "hop_js": [50.0] * 10, "hop_sw": [], "hop_wc": [20.0, 10.0]}}
    p = bench_latency.cdf_figure(acc, tmp_path / "latency_cdf.png")
    assert p.read_bytes()[:4] == b"\x89PNG" and p.stat().st_size > 5000
    x, y = seen["lines"]["joints -> safety publish (one host)"]
    np.testing.assert_array_equal(x, np.arange(1, 101) * 3.0)
    np.testing.assert_allclose(y, np.arange(1, 101) / 100)
    assert y[np.searchsorted(x, 297.0)] == 0.99                 # p99 of the samples: 297 us
    x, y = seen["lines"]["wrench -> safety (one host)"]
    assert x.tolist() == [10.0, 20.0] and y.tolist() == [0.5, 1.0]
    assert not any(k.startswith("state -> wrench") for k in seen["lines"])   # no samples, no curve
    gx, _ = seen["lines"]["goal 300 us (p99)"]
    assert set(gx.tolist()) == {300.0}
