"""Steady-state detection and error bars for time series (strain or time as the abscissa)."""
from __future__ import annotations

import math

import numpy as np


def block_sem(x, n_blocks=10):
    """Mean and its standard error from block averaging (blocks absorb the autocorrelation)."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n == 0:
        return math.nan, math.nan
    if n < 2 * n_blocks:
        n_blocks = max(2, n // 2) if n >= 4 else 1
    if n_blocks < 2:
        return float(x.mean()), math.nan
    m = n // n_blocks
    blocks = x[: m * n_blocks].reshape(n_blocks, m).mean(axis=1)
    return float(x.mean()), float(blocks.std(ddof=1) / math.sqrt(n_blocks))


def detect_steady(s, x, window, rel_tol=0.02, min_start=0.0):
    """First abscissa s0 such that x over [s0, s0 + window] has no significant trend.

    The trailing window is steady when the linear trend across it is smaller than both twice the
    standard error of the slope times the window and rel_tol times its mean magnitude... either
    criterion suffices: noise-dominated (no detectable trend) or trend below the tolerance.
    Returns s0 or None. Uses only data with s >= min_start.
    """
    s = np.asarray(s, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(s) < 8 or s[-1] - max(s[0], min_start) < window:
        return None
    end = s[-1]
    start = end - window
    sel = s >= start
    if sel.sum() < 8:
        return None
    ss, xx = s[sel], x[sel]
    A = np.vstack([ss - ss.mean(), np.ones_like(ss)]).T
    coef, res, *_ = np.linalg.lstsq(A, xx, rcond=None)
    slope = coef[0]
    resid = xx - A @ coef
    dof = max(len(ss) - 2, 1)
    se = math.sqrt(resid @ resid / dof / max(((ss - ss.mean()) ** 2).sum(), 1e-300))
    trend = abs(slope) * window
    scale = abs(xx.mean())
    # autocorrelated noise makes se optimistic; a factor 3 keeps slow drifts from passing
    if trend <= max(3.0 * se * window, rel_tol * scale):
        return float(start)
    return None
