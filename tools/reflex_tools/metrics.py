"""Metrics of a run: pure functions on decoded log arrays (numpy), no log reading and no summary
layout. Definitions in analysis.py's docstring (design.md "Message conventions", paper Sec. IV-C /
V-C)."""
from __future__ import annotations

import math

import numpy as np

REST_V_MPS = 2e-3        # [m/s] translational speed counted as "at rest"
REST_W_RADPS = 2e-2      # [rad/s] angular speed counted as "at rest"
REST_HOLD_S = 0.02       # [s] must stay at rest this long (or to the end of the log)


def finite(x):
    """JSON-friendly float (None for None, NaN and inf)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def crossings(wrench: np.ndarray, thr: np.ndarray) -> np.ndarray:
    """Per-sample exceedance: any |F_i| > thr_i (non-finite estimates do not count as crossings)."""
    with np.errstate(invalid="ignore"):
        ex = np.abs(wrench) > thr
    return np.any(ex & np.isfinite(wrench), axis=1)


def detect(utime: np.ndarray, exceeded: np.ndarray, onset_us):
    """(detect_us or None, false_positive_count) for one method."""
    if onset_us is None:
        before = exceeded
        detect_us = None
    else:
        before = exceeded[utime < onset_us]
        after = np.nonzero(exceeded & (utime >= onset_us))[0]
        detect_us = int(utime[after[0]]) if len(after) else None
    rising = int(np.count_nonzero(before[1:] & ~before[:-1]) + (1 if len(before) and before[0] else 0))
    return detect_us, rising


def nrmse_snr(y: np.ndarray, yhat: np.ndarray):
    """Per-column NRMSE (RMSE / range of y) and SNR [dB] (10 log10(sum y^2 / sum (y - yhat)^2))."""
    ok = np.all(np.isfinite(yhat), axis=1) & np.all(np.isfinite(y), axis=1)
    y, yhat = y[ok], yhat[ok]
    if len(y) < 2:
        return [None] * 3, [None] * 3
    err = y - yhat
    rmse = np.sqrt(np.mean(err ** 2, axis=0))
    rng = np.ptp(y, axis=0)
    nrmse = [(finite(r / g) if g > 0 else None) for r, g in zip(rmse, rng)]
    se = np.sum(err ** 2, axis=0)
    sy = np.sum(y ** 2, axis=0)
    snr = [(finite(10 * math.log10(a / b)) if b > 0 and a > 0 else None) for a, b in zip(sy, se)]
    return nrmse, snr


def percentiles(x):
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return None
    return {"p50_us": finite(np.percentile(x, 50)), "p99_us": finite(np.percentile(x, 99)),
            "max_us": finite(np.max(x)), "within_1ms": finite(np.mean(x <= 1000.0)), "n": int(len(x))}


def rest_time(truth: dict, from_us):
    """First sample time >= from_us after which the true platform stays at rest for REST_HOLD_S
    (or to the end of the log). None if it never comes to rest."""
    if from_us is None or len(truth["seq"]) == 0:
        return None
    u = truth["utime"]
    xd = truth["xd"].reshape(-1, 3)
    rest = (np.hypot(xd[:, 0], xd[:, 1]) < REST_V_MPS) & (np.abs(xd[:, 2]) < REST_W_RADPS)
    idx = np.nonzero(u >= from_us)[0]
    if not len(idx):
        return None
    hold_us = REST_HOLD_S * 1e6
    i0 = idx[0]
    # run-length scan: a rest segment starting at i that lasts hold_us or reaches the end
    n = len(u)
    i = i0
    while i < n:
        if rest[i]:
            j = i
            while j + 1 < n and rest[j + 1]:
                j += 1
            if u[j] - u[i] >= hold_us or j == n - 1:
                return int(u[i])
            i = j + 1
        else:
            i += 1
    return None


def seq_gaps(seq: np.ndarray) -> int:
    if len(seq) < 2:
        return 0
    d = np.diff(seq)
    return int(np.sum(d[d > 1] - 1))
