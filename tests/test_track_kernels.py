"""The follower's compiled track geometry (controllers/guidance/track_kernels.py) is the
numpy form it replaced, bit for bit: the two functions below are that form, verbatim from
controllers/guidance/follower.py before the change. Checked on random tracks (forward,
reversing, stopped: repeated knots, zero-length segments), queries on, behind and ahead of
the track, knot limits from 0 to the last knot, and NaN positions and arcs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.guidance import track_kernels as tk


def _track_points_numpy(X, sig, k_now, s_q):
    s_q = np.atleast_1d(np.asarray(s_q, dtype=float))
    k = np.broadcast_to(np.asarray(k_now, dtype=int), s_q.shape)
    out = np.empty((len(s_q), 3))
    kmax = int(k.max()) if len(k) else 0
    if kmax >= 1:
        a, b = sig[:kmax], sig[1:kmax + 1]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        inside = ((s_q[:, None] >= lo[None, :] - 1e-12) & (s_q[:, None] <= hi[None, :] + 1e-12)
                  & (np.arange(kmax)[None, :] < k[:, None]))
        has = inside.any(axis=1)
        seg = kmax - 1 - np.argmax(inside[:, ::-1], axis=1)
    else:
        has = np.zeros(len(s_q), dtype=bool)
        seg = np.zeros(len(s_q), dtype=int)
    if has.any():
        j = seg[has]
        den = sig[j + 1] - sig[j]
        safe = np.abs(den) > 1e-12
        f = np.where(safe, (s_q[has] - sig[j]) / np.where(safe, den, 1.0), 1.0)
        out[has] = X[j] + f[:, None] * (X[j + 1] - X[j])
    if (~has).any():
        idx = np.arange(len(sig))
        kmin = np.maximum.accumulate(np.where(sig == np.minimum.accumulate(sig), idx, 0))
        khi = np.maximum.accumulate(np.where(sig == np.maximum.accumulate(sig), idx, 0))
        q = np.nonzero(~has)[0]
        km, kh = kmin[k[q]], khi[k[q]]
        ahead = s_q[q] > sig[kh]
        back = sig[km] - s_q[q]
        psi0 = X[km, 2]
        pts = np.column_stack([X[km, 0] - back * np.cos(psi0), X[km, 1] - back * np.sin(psi0), psi0])
        out[q] = np.where(ahead[:, None], X[kh], pts)
    return out


def _progress_numpy(X, sig, k_now, p):
    p = np.atleast_2d(np.asarray(p, dtype=float))[:, :2]
    c0, s0 = math.cos(X[0, 2]), math.sin(X[0, 2])
    back = -((p[:, 0] - X[0, 0]) * c0 + (p[:, 1] - X[0, 1]) * s0)
    foot_b = X[0, :2][None, :] - back[:, None] * np.array([c0, s0])[None, :]
    d_back = np.where(back > 0, np.hypot(foot_b[:, 0] - p[:, 0], foot_b[:, 1] - p[:, 1]), np.inf)
    s_back = sig[0] - back
    A, B = X[:k_now, :2], X[1:k_now + 1, :2]
    if len(A) == 0:
        return np.where(back > 0, s_back, sig[0])
    d = B - A
    L2 = np.einsum("ij,ij->i", d, d)
    rel = p[:, None, :] - A[None, :, :]
    f = np.clip(np.einsum("msj,sj->ms", rel, d) / np.where(L2 > 0, L2, 1.0)[None, :], 0.0, 1.0)
    foot = A[None, :, :] + f[:, :, None] * d[None, :, :]
    dist = np.hypot(foot[..., 0] - p[:, None, 0], foot[..., 1] - p[:, None, 1])
    j = np.argmin(dist, axis=1)
    m = np.arange(len(p))
    s_track = sig[j] + f[m, j] * (sig[j + 1] - sig[j])
    return np.where(d_back < dist[m, j] - 1e-9, s_back, s_track)


def _random_track(rng, K):
    """Knots of a leader that sails, slows, stops (repeated knots) and may reverse; the
    signed arc as the follower computes it (FollowerPlanner._track)."""
    psi = np.cumsum(rng.normal(0.0, 0.15, K)) + rng.uniform(-math.pi, math.pi)
    speed = rng.choice([1.0, 0.3, 0.0, -0.4], size=K, p=[0.5, 0.2, 0.2, 0.1]) * rng.uniform(0.5, 1.5, K)
    step = speed * 0.5
    xy = np.cumsum(np.column_stack([step * np.cos(psi), step * np.sin(psi)]), axis=0) + rng.normal(0, 20, 2)
    X = np.column_stack([xy, psi])
    dp = np.diff(X[:, :2], axis=0)
    L = np.hypot(dp[:, 0], dp[:, 1])
    pm = 0.5 * (X[:-1, 2] + X[1:, 2])
    fwd = dp[:, 0] * np.cos(pm) + dp[:, 1] * np.sin(pm)
    sig = np.concatenate([[0.0], np.cumsum(np.where(fwd < 0.0, -L, L))])
    return X, sig


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    assert np.array_equal(a, b, equal_nan=True), np.max(np.abs(a - b))


@pytest.mark.parametrize("seed", range(6))
def test_track_points_is_the_numpy_form_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for K in (1, 2, 3, 17, 120):
        X, sig = _random_track(rng, K)
        lo, hi = float(np.min(sig)), float(np.max(sig))
        for _ in range(15):
            M = int(rng.integers(1, 25))
            s_q = rng.uniform(lo - 8.0, hi + 8.0, M)
            s_q[rng.random(M) < 0.2] = sig[rng.integers(0, K, 1)]       # exactly on knots
            if rng.random() < 0.2:
                s_q[0] = np.nan
            k = rng.integers(0, K, M)
            _same(tk.track_points(X, sig, k.astype(np.int64), s_q), _track_points_numpy(X, sig, k, s_q))
            kk = int(rng.integers(0, K))                                  # one limit for all
            _same(tk.track_points(X, sig, np.full(M, kk, dtype=np.int64), s_q),
                  _track_points_numpy(X, sig, kk, s_q))


@pytest.mark.parametrize("seed", range(6))
def test_progress_is_the_numpy_form_bit_for_bit(seed):
    rng = np.random.default_rng(100 + seed)
    for K in (1, 2, 3, 17, 120):
        X, sig = _random_track(rng, K)
        for _ in range(15):
            M = int(rng.integers(1, 12))
            p = X[rng.integers(0, K, M), :2] + rng.normal(0.0, 4.0, (M, 2))
            if rng.random() < 0.2:
                p[0] = np.nan
            if rng.random() < 0.2:
                p[-1] = X[0, :2] - 5.0 * np.array([math.cos(X[0, 2]), math.sin(X[0, 2])])   # behind the start
            k_now = int(rng.integers(0, K))
            _same(tk.progress(X, sig, k_now, p), _progress_numpy(X, sig, k_now, p))


def test_kernels_on_a_stopped_leader():
    """All knots at one pose (sig all 0): every query is off the track; the pose behind it
    lies straight back along the heading, ahead of it the knot."""
    X = np.tile([3.0, -2.0, 0.5], (6, 1))
    sig = np.zeros(6)
    s_q = np.array([-2.0, 0.0, 1.5])
    k = np.full(3, 5, dtype=np.int64)
    got = tk.track_points(X, sig, k, s_q)
    _same(got, _track_points_numpy(X, sig, 5, s_q))
    np.testing.assert_allclose(got[0], [3.0 - 2.0 * math.cos(0.5), -2.0 - 2.0 * math.sin(0.5), 0.5], atol=1e-12)
    np.testing.assert_allclose(got[2], X[0], atol=0)
    pr = tk.progress(X, sig, 5, np.array([[3.0, -2.0], [3.0 - 4.0 * math.cos(0.5), -2.0 - 4.0 * math.sin(0.5)]]))
    np.testing.assert_allclose(pr, [0.0, -4.0], atol=1e-12)


def _leader_pose_numpy(tau, t, S, P, pred, max_age, policy, max_extrapolation):
    """FollowerPlanner.leader_pose before the change, its settings and state as arguments."""
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    out = np.empty((len(tau), 3))
    t_new = S[-1]
    past = tau <= t_new + 1e-9
    if np.any(past):
        tp = tau[past]
        out[past] = np.column_stack([np.interp(tp, S, P[:, c]) for c in range(3)])
    fut = ~past
    if not np.any(fut):
        return out
    tf = tau[fut]
    fresh = pred is not None and (t - pred[0]) <= max_age + 1e-9
    if fresh:
        stamp, dt, pos, psi = pred
        tt = stamp + dt * np.arange(len(pos))
        if tt[0] > t_new + 1e-9:
            tt = np.concatenate([[t_new], tt])
            pos = np.vstack([P[-1, :2], pos])
            psi = np.concatenate([[P[-1, 2]], psi])
    else:
        tt, pos, psi = S[-2:], P[-2:, :2], P[-2:, 2]
    res = np.column_stack([np.interp(tf, tt, pos[:, 0]), np.interp(tf, tt, pos[:, 1]),
                           np.interp(tf, tt, psi)])
    beyond = tf > tt[-1]
    if np.any(beyond) and policy == "extrapolate" and len(tt) >= 2 and tt[-1] - tt[-2] > 1e-9:
        vel = (pos[-1] - pos[-2]) / (tt[-1] - tt[-2])
        ahead = np.minimum(tf[beyond] - tt[-1], max_extrapolation)
        res[beyond, :2] = pos[-1] + ahead[:, None] * vel
        res[beyond, 2] = psi[-1]
    out[fut] = res
    return out


def test_interp_is_numpys_bit_for_bit():
    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 40):
        xp = np.cumsum(rng.uniform(0.01, 1.0, n))
        fp = rng.normal(0, 10, n)
        fp[rng.random(n) < 0.1] = np.inf
        xs = np.concatenate([rng.uniform(xp[0] - 1, xp[-1] + 1, 200), xp, [np.nan, -np.inf, np.inf]])
        got = np.array([tk.interp(x, xp, fp) for x in xs])
        _same(got, np.interp(xs, xp, fp))


@pytest.mark.parametrize("seed", range(8))
def test_leader_pose_is_the_numpy_form_bit_for_bit(seed):
    from controllers.guidance.follower import FollowerPlanner, FollowerSettings

    rng = np.random.default_rng(200 + seed)
    for _ in range(25):
        n = int(rng.integers(1, 60))
        S = np.cumsum(rng.uniform(0.05, 0.6, n)) + rng.uniform(0, 50)
        P = np.column_stack([rng.normal(0, 30, (n, 2)), np.cumsum(rng.normal(0, 0.2, n))])
        t = S[-1] + rng.uniform(0.0, 3.0)
        pred = None
        if rng.random() < 0.8:
            m = int(rng.integers(1, 25))
            stamp = S[-1] + rng.choice([0.0, rng.uniform(0.0, 1.0)])
            pred = (float(stamp), float(rng.uniform(0.05, 0.5)), rng.normal(0, 30, (m, 2)), rng.normal(0, 1, m))
        st = FollowerSettings(max_prediction_age=float(rng.uniform(0.2, 3.0)),
                              prediction_policy=str(rng.choice(["extrapolate", "hold"])),
                              max_extrapolation=float(rng.uniform(0.0, 10.0)))
        fp = FollowerPlanner("lead", st)
        fp._hist = (S, P)          # the state leader_pose reads
        fp._stamps.append(S[0])
        fp._pred = pred
        tau = np.concatenate([rng.uniform(S[0] - 5.0, t + 40.0, 30), S[rng.integers(0, n, 3)], [np.nan]])
        want = _leader_pose_numpy(tau, t, S, P, pred, st.max_prediction_age, st.prediction_policy,
                                  st.max_extrapolation)
        _same(fp.leader_pose(tau, t), want)
