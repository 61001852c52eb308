"""Compiled resampling of a shared prediction (``controllers.protocol.resample_prediction``)
and ``np.interp`` for one x, numba-compiled, cached beside this file.

Why: every agent resamples every other vessel's prediction onto its own time grid each
control period, the follower and leader guidance again; on 10-20 points numpy's per-call
overhead was most of the cost (issue 15). ``resample`` is the loop of the same operations in
the same order; ``tests/test_track_kernels.py`` keeps the numpy form and checks it bit for
bit.

Pure numpy + numba: no MuJoCo, no plant.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def interp(x: float, xp, fp) -> float:
    """``np.interp(x, xp, fp)`` for one x, bit for bit: numpy's C loop (one knot, NaN x, the
    ends held, a knot hit exactly, the slope and its NaN retry); xp increasing."""
    n = xp.shape[0]
    if n == 1:
        return fp[0]
    if x != x:
        return x
    if x < xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    if xp[lo] == x:
        return fp[lo]
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    r = slope * (x - xp[lo]) + fp[lo]
    if r != r:
        r = slope * (x - xp[lo + 1]) + fp[lo + 1]
        if r != r and fp[lo] == fp[lo + 1]:
            r = fp[lo]
    return r


@numba.njit(cache=True)
def resample(pred, stamp: float, dt: float, t: float, n: int, ts: float, extrapolate: bool):
    """pred (m >= 1, 2) positions at stamp + j dt -> (n + 1, 2) at t + i ts: linear, the first
    point held before it; after the last, held, or at the last segment's velocity when
    ``extrapolate`` (and m >= 2, dt > 0)."""
    m = pred.shape[0]
    if m > 1:
        tt = np.empty(m)
        for j in range(m):
            tt[j] = stamp + dt * j
    else:
        tt = np.full(1, stamp)
    out = np.empty((n + 1, 2))
    extr = extrapolate and m >= 2 and dt > 0
    if extr:
        vx = (pred[m - 1, 0] - pred[m - 2, 0]) / dt
        vy = (pred[m - 1, 1] - pred[m - 2, 1]) / dt
    for i in range(n + 1):
        q = t + ts * i
        if extr and q > tt[m - 1]:
            out[i, 0] = pred[m - 1, 0] + (q - tt[m - 1]) * vx
            out[i, 1] = pred[m - 1, 1] + (q - tt[m - 1]) * vy
        else:
            out[i, 0] = interp(q, tt, pred[:, 0])
            out[i, 1] = interp(q, tt, pred[:, 1])
    return out


# Loaded (or compiled, the first time; cached beside this file) at import, for the one
# argument type resample_prediction passes (a fresh contiguous copy). The module is imported
# with the follower's track kernels (at agent construction), else at the first resampling.
resample(np.zeros((2, 2)), 0.0, 0.1, 0.0, 3, 0.1, True)
