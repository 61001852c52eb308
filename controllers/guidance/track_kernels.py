"""Compiled geometry of the follower's leader track (``controllers.guidance.follower``):
the leader's pose at given times, points of the track at given arcs, and the arcs of the
track points nearest to given positions (``spacing = "safe"``). numba-compiled, cached
beside this file.

Why: the follower evaluates these every control period on a track of tens to a few
hundred knots and 1-20 queries; numpy's per-call overhead on such small arrays was most of
their cost (issue 15). The kernels are the loops of the same operations, in the same order,
on the same data: ``tests/test_guidance.py`` holds the numpy forms they replaced and checks
them bit for bit, NaN included.

* ``leader_pose(tau, t, S, P, ...)``: ``FollowerPlanner.leader_pose``: the history (stamps
  S, poses P) interpolated up to its newest stamp; after it, the shared prediction when
  fresh (joined to the newest history pose), else the last two history poses; beyond the
  information, held, or extrapolated at the last velocity for at most ``max_extrapolation``
  s (``interp``: ``np.interp`` for one x, from ``controllers.protocol_kernels``).
* ``track_points(X, sig, k, s_q)``: the pose [x, y, psi] at arc ``s_q[q]`` on the most
  recent segment (ending at or before knot ``k[q]``) that contains it, linearly
  interpolated; behind the smallest arc reached by knot ``k[q]``, straight back along the
  heading of the latest knot holding it; ahead of the largest, that knot's pose.
* ``progress(X, sig, k_now, p)``: the arc of the point nearest to ``p[m]`` of the track up
  to knot ``k_now`` (first of equal distances), the track continued straight back behind
  its first knot (negative arcs beyond ``sig[0]``).

Pure numpy + numba: no MuJoCo, no plant.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from controllers.protocol_kernels import interp


@numba.njit(cache=True)
def _np_min(a: float, b: float) -> float:
    """np.minimum: NaN when either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


@numba.njit(cache=True)
def _np_max(a: float, b: float) -> float:
    """np.maximum: NaN when either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@numba.njit(cache=True)
def leader_pose(tau, S, P, fresh, stamp, dt, pos, psi, extrapolate, max_extrapolation):
    """tau (M,) times; S (n,) history stamps, P (n, 3) history poses; fresh: whether the
    prediction (stamp, dt, pos (m, 2), psi (m,)) is used; extrapolate: the policy
    "extrapolate" -> (M, 3) poses [x, y, psi] (module docstring)."""
    M = tau.shape[0]
    n = S.shape[0]
    out = np.empty((M, 3))
    t_new = S[n - 1]
    n_fut = 0
    for q in range(M):
        if tau[q] <= t_new + 1e-9:
            for c in range(3):
                out[q, c] = interp(tau[q], S, P[:, c])
        else:
            n_fut += 1
    if n_fut == 0:
        return out
    if fresh:
        m = pos.shape[0]
        tt0 = stamp
        join = tt0 > t_new + 1e-9
        L = m + 1 if join else m
        tt = np.empty(L)
        px = np.empty(L)
        py = np.empty(L)
        ph = np.empty(L)
        o = 0
        if join:
            tt[0], px[0], py[0], ph[0] = t_new, P[n - 1, 0], P[n - 1, 1], P[n - 1, 2]
            o = 1
        for i in range(m):
            tt[o + i] = stamp + dt * i
            px[o + i], py[o + i], ph[o + i] = pos[i, 0], pos[i, 1], psi[i]
    else:
        L = 2 if n >= 2 else 1
        tt = np.empty(L)
        px = np.empty(L)
        py = np.empty(L)
        ph = np.empty(L)
        for i in range(L):
            tt[i], px[i], py[i], ph[i] = S[n - L + i], P[n - L + i, 0], P[n - L + i, 1], P[n - L + i, 2]
    extr = extrapolate and L >= 2 and tt[L - 1] - tt[L - 2] > 1e-9
    if extr:
        vx = (px[L - 1] - px[L - 2]) / (tt[L - 1] - tt[L - 2])
        vy = (py[L - 1] - py[L - 2]) / (tt[L - 1] - tt[L - 2])
    for q in range(M):
        x = tau[q]
        if x <= t_new + 1e-9:
            continue
        if extr and x > tt[L - 1]:
            ahead = min(x - tt[L - 1], max_extrapolation)
            out[q, 0] = px[L - 1] + ahead * vx
            out[q, 1] = py[L - 1] + ahead * vy
            out[q, 2] = ph[L - 1]
        else:
            out[q, 0] = interp(x, tt, px)
            out[q, 1] = interp(x, tt, py)
            out[q, 2] = interp(x, tt, ph)
    return out


@numba.njit(cache=True)
def track_points(X, sig, k, s_q):
    """X (K, 3) knot poses, sig (K,) signed arcs, k (M,) int64 knot limits, s_q (M,) arcs ->
    (M, 3) poses (module docstring)."""
    M = s_q.shape[0]
    K = sig.shape[0]
    out = np.empty((M, 3))
    kmax = 0
    for q in range(M):
        if k[q] > kmax:
            kmax = k[q]
    # latest knot holding the smallest (largest) arc up to each knot, for the queries off
    # the track; made on first need
    kmin = np.zeros(0, dtype=np.int64)
    khi = np.zeros(0, dtype=np.int64)
    for q in range(M):
        s = s_q[q]
        seg = -1
        lim = k[q] if k[q] < kmax else kmax
        for j in range(lim - 1, -1, -1):
            a, b = sig[j], sig[j + 1]
            lo, hi = _np_min(a, b), _np_max(a, b)
            if s >= lo - 1e-12 and s <= hi + 1e-12:
                seg = j
                break
        if seg >= 0:
            j = seg
            den = sig[j + 1] - sig[j]
            if abs(den) > 1e-12:
                f = (s - sig[j]) / den
            else:
                f = 1.0
            for c in range(3):
                out[q, c] = X[j, c] + f * (X[j + 1, c] - X[j, c])
            continue
        if kmin.shape[0] == 0:
            kmin = np.zeros(K, dtype=np.int64)
            khi = np.zeros(K, dtype=np.int64)
            rmin, rmax = sig[0], sig[0]
            bmin, bmax = 0, 0
            for i in range(K):
                if i > 0:
                    rmin = _np_min(rmin, sig[i])
                    rmax = _np_max(rmax, sig[i])
                bmin = max(bmin, i if sig[i] == rmin else 0)
                bmax = max(bmax, i if sig[i] == rmax else 0)
                kmin[i] = bmin
                khi[i] = bmax
        km, kh = kmin[k[q]], khi[k[q]]
        if s > sig[kh]:
            for c in range(3):
                out[q, c] = X[kh, c]
        else:
            back = sig[km] - s
            psi0 = X[km, 2]
            out[q, 0] = X[km, 0] - back * math.cos(psi0)
            out[q, 1] = X[km, 1] - back * math.sin(psi0)
            out[q, 2] = psi0
    return out


@numba.njit(cache=True)
def progress(X, sig, k_now, p):
    """X (K, 3) knot poses, sig (K,) signed arcs, k_now (int, < K) the last knot reached,
    p (M, 2) positions -> (M,) arcs (module docstring)."""
    M = p.shape[0]
    out = np.empty(M)
    c0, s0 = math.cos(X[0, 2]), math.sin(X[0, 2])
    nA = k_now
    dist = np.empty(max(nA, 1))
    fs = np.empty(max(nA, 1))
    for m in range(M):
        px, py = p[m, 0], p[m, 1]
        back = -((px - X[0, 0]) * c0 + (py - X[0, 1]) * s0)
        s_back = sig[0] - back
        if nA == 0:
            out[m] = s_back if back > 0 else sig[0]
            continue
        if back > 0:
            d_back = math.hypot((X[0, 0] - back * c0) - px, (X[0, 1] - back * s0) - py)
        else:
            d_back = math.inf
        for j in range(nA):
            ax, ay = X[j, 0], X[j, 1]
            dx, dy = X[j + 1, 0] - ax, X[j + 1, 1] - ay
            L2 = dx * dx + dy * dy
            num = (px - ax) * dx + (py - ay) * dy
            f = num / (L2 if L2 > 0 else 1.0)
            if f < 0.0:
                f = 0.0
            elif f > 1.0:
                f = 1.0
            fs[j] = f
            dist[j] = math.hypot((ax + f * dx) - px, (ay + f * dy) - py)
        # np.argmin: the first NaN, else the first of the smallest
        jb = 0
        best = dist[0]
        if best == best:
            for j in range(1, nA):
                dj = dist[j]
                if dj != dj:
                    jb = j
                    break
                if dj < best:
                    best, jb = dj, j
        s_track = sig[jb] + fs[jb] * (sig[jb + 1] - sig[jb])
        out[m] = s_back if d_back < dist[jb] - 1e-9 else s_track
    return out


_warm = False


def warm_up() -> None:
    """Load (or compile, the first time; cached beside this file) both kernels for the
    follower's argument types, so that no run pays it inside a control period."""
    global _warm
    if _warm:
        return
    S, P = np.array([0.0, 1.0]), np.zeros((2, 3))
    S.setflags(write=False)                 # the follower's history arrays are read-only
    P.setflags(write=False)
    for fresh in (False, True):
        leader_pose(np.array([0.5, 2.0]), S, P, fresh, 1.0, 0.1, np.zeros((2, 2)), np.zeros(2), True, 1.0)
    for ro_x, ro_sig in ((False, False), (True, False), (False, True), (True, True)):
        X = np.zeros((3, 3))                # the follower's history arrays are read-only
        sig = np.array([0.0, 1.0, 2.0])
        X.setflags(write=not ro_x)
        sig.setflags(write=not ro_sig)
        track_points(X, sig, np.zeros(1, dtype=np.int64), np.zeros(1))
        progress(X, sig, 1, np.zeros((1, 2)))
    _warm = True
