"""Compiled checks of the local planner (``controllers.guidance.local_planner``): whether a
plan meets the corridor boxes, v_min and the full separation from static points and from
other vessels' predictions, and whether another vessel's prediction comes within reach.
numba-compiled, cached beside this file.

Why: the planner tests the global reference against every constraint before it builds a
MILP (``LocalPlanner._clear_of_all``), every period and vessel; on 10-20 steps numpy's
per-call overhead was most of that cost (issue 15). These are loops of the same comparisons
on the same numbers (``math.hypot`` is libm's hypot, as ``np.hypot``); the thresholds are
formed by the caller in the order the numpy form formed them. ``tests/test_planner_kernels.py``
keeps the numpy form and checks the answers agree on random and constructed cases.

Pure numpy + numba: no MuJoCo, no plant.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def boxes_and_min_speed_ok(c, blo, bhi, v_min_thr: float) -> bool:
    """No row of c (N+1, 2) below blo - 1e-7 or above bhi + 1e-7, and (v_min_thr > -inf) no
    step shorter than v_min_thr; NaN steps pass the speed test, as ``np.min`` then is NaN."""
    n = c.shape[0]
    for i in range(n):
        for k in range(2):
            if c[i, k] < blo[i, k] - 1e-7 or c[i, k] > bhi[i, k] + 1e-7:
                return False
    if v_min_thr > -math.inf:
        m = math.inf
        for i in range(1, n):
            s = math.hypot(c[i, 0] - c[i - 1, 0], c[i, 1] - c[i - 1, 1])
            if s != s:
                return True          # np.min is NaN: the comparison is False
            if s < m:
                m = s
        if n > 1 and m < v_min_thr:
            return False
    return True


@numba.njit(cache=True)
def static_clear(c, P, need, reach: float) -> bool:
    """Rows 1..N of c keep need[k] - 1e-7 from every point P[k] within reach + need[k] + 1e-6
    of c[0] (the others cannot come within need)."""
    n = c.shape[0]
    for k in range(P.shape[0]):
        if not (math.hypot(P[k, 0] - c[0, 0], P[k, 1] - c[0, 1]) < reach + need[k] + 1e-6):
            continue
        lim = need[k] - 1e-7
        for i in range(1, n):
            if not (math.hypot(c[i, 0] - P[k, 0], c[i, 1] - P[k, 1]) >= lim):
                return False
    return True


@numba.njit(cache=True)
def vessel_clear(c, o, thr: float) -> bool:
    """Row i (1..N) of c keeps thr from row min(i, len(o) - 1) of the prediction o (M >= 1, 2)."""
    n = c.shape[0]
    last = o.shape[0] - 1
    for i in range(1, n):
        j = i if i < last else last
        if not (math.hypot(c[i, 0] - o[j, 0], c[i, 1] - o[j, 1]) >= thr):
            return False
    return True


@numba.njit(cache=True)
def comes_within(o, p0x: float, p0y: float, lim: float) -> bool:
    """Some row of o (M >= 1, 2, finite) closer than lim to (p0x, p0y), the distance as
    ``np.linalg.norm`` forms it (the root of the sum of squares, not hypot)."""
    m = math.inf
    for j in range(o.shape[0]):
        dx, dy = o[j, 0] - p0x, o[j, 1] - p0y
        d = math.sqrt(dx * dx + dy * dy)
        if d < m:
            m = d
    return m < lim


_warm = False


def warm_up() -> None:
    """Load (or compile, the first time; cached beside this file) the kernels for the
    planner's argument types, so that no run pays it inside a control period."""
    global _warm
    if _warm:
        return
    c = np.zeros((3, 2))
    boxes_and_min_speed_ok(c, c - 1.0, c + 1.0, 0.1)
    static_clear(c, np.ones((2, 2)), np.ones(2), 1.0)
    vessel_clear(c, np.ones((2, 2)), 1.0)
    comes_within(np.ones((2, 2)), 0.0, 0.0, 1.0)
    _warm = True
