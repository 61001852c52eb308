"""Compiled arithmetic of the navigation EKF (``controllers.navigation``): one prediction
sub-step and one measurement update, numba-compiled (cached beside this file).

Why: the filter runs ~12 prediction sub-steps and ~15 updates per vessel and control
period (more with the late GNSS fix's rollback and replay), on 6-11 states. On such small
matrices numpy's per-call overhead was most of the cost; with an integrity filter beside
the control filter the two were the largest non-physics part of the field loop (issue 15).
These kernels do the same operations on the same data in loops.

They are exactly ``controllers.navigation``'s equations (see its module docstring):

* ``predict_once``: the mean by RK4 of eq. (22) with the thrust held (the arithmetic of
  ``controllers.fossen.rk4_step``, in the same order); the covariance with the Jacobian F
  at the start of the step, Phi = I + F h + (F h)^2 / 2 + (F h)^3 / 6, Qd = h/2 (Qc + Phi Qc
  Phi'), P' = Phi P Phi' + Qd, symmetrised; the GNSS bias decays by exp(-h / tau).
* ``update``: the linear update with H (m x n), innovation y, noise R: S = H P H' + R,
  NIS = y' S^-1 y, gated; K = P H' S^-1, x += K y, P = (I - K H) P (I - K H)' + K R K'
  (Joseph form), symmetric and positive semi-definite.

Pure numpy + numba: no MuJoCo, no plant (it is part of the vessel's GNC).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _wrap(a: float) -> float:
    """Angle to (-pi, pi], as ``controllers.fossen.wrap_angle``."""
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    if w == -math.pi:
        return math.pi
    return w


@numba.njit(cache=True)
def _f(psi, u, v, r, t0, t1, t2, m11, m22, m33, Xu, Yv, Nr, dm):
    c, s_ = math.cos(psi), math.sin(psi)
    return (c * u - s_ * v, s_ * u + c * v, r,
            (t0 + m22 * v * r - Xu * u) / m11,
            (t1 - m11 * u * r - Yv * v) / m22,
            (t2 - dm * u * v - Nr * r) / m33)


@numba.njit(cache=True)
def _matmul(A, B, out):
    """out = A B (B may be a transposed view: A B' is _matmul(A, B.T, out))."""
    n, k = A.shape
    m = B.shape[1]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for l in range(k):
                acc += A[i, l] * B[l, j]
            out[i, j] = acc


@numba.njit(cache=True)
def _symmetrise(P):
    """P = (P + P') / 2, in place."""
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a


@numba.njit(cache=True)
def predict_once(x, P, u_thr, h, prm, Bm, qc, i_d, i_bp, bp_tau):
    """One prediction sub-step of length h (s) with the thrust u_thr (4,) N held.

    x (n,), P (n, n): the state and covariance (not modified); prm = [m11, m22, m33, Xu,
    Yv, Nr]; Bm (3, 4) the thrust configuration of eq. (32); qc (n,) the diagonal of the
    continuous process noise; i_d / i_bp the first index of the disturbance / GNSS-bias
    block (-1 if not in the state); bp_tau the GNSS bias correlation time (s, inf: random
    walk). Returns (x', P')."""
    n = x.shape[0]
    m11, m22, m33, Xu, Yv, Nr = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    dm = m22 - m11
    # --- Jacobian F of f at x (times h) ---
    psi, u, v, r = x[2], x[3], x[4], x[5]
    c, s = math.cos(psi), math.sin(psi)
    Fh = np.zeros((n, n))
    Fh[0, 2], Fh[0, 3], Fh[0, 4] = (-s * u - c * v) * h, c * h, -s * h
    Fh[1, 2], Fh[1, 3], Fh[1, 4] = (c * u - s * v) * h, s * h, c * h
    Fh[2, 5] = h
    Fh[3, 3], Fh[3, 4], Fh[3, 5] = -Xu / m11 * h, m22 * r / m11 * h, m22 * v / m11 * h
    Fh[4, 3], Fh[4, 4], Fh[4, 5] = -m11 * r / m22 * h, -Yv / m22 * h, -m11 * u / m22 * h
    Fh[5, 3], Fh[5, 4], Fh[5, 5] = -dm * v / m33 * h, -dm * u / m33 * h, -Nr / m33 * h
    if i_d >= 0:
        Fh[3, i_d] = h / m11
        Fh[4, i_d + 1] = h / m22
        Fh[5, i_d + 2] = h / m33
    finite_tau = math.isfinite(bp_tau)
    if i_bp >= 0 and finite_tau:
        Fh[i_bp, i_bp] = -h / bp_tau
        Fh[i_bp + 1, i_bp + 1] = -h / bp_tau
    # --- Phi = I + Fh + Fh^2/2 + Fh^3/6 ---
    Fh2 = np.empty((n, n))
    _matmul(Fh, Fh, Fh2)
    Fh3 = np.empty((n, n))
    _matmul(Fh2, Fh, Fh3)
    Phi = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            Phi[i, j] = Fh[i, j] + 0.5 * Fh2[i, j] + Fh3[i, j] / 6.0
        Phi[i, i] += 1.0
    # --- P' = Phi P Phi' + h/2 (Qc + Phi Qc Phi') ---
    PhiP = np.empty((n, n))
    _matmul(Phi, P, PhiP)
    Pn = np.empty((n, n))
    _matmul(PhiP, Phi.T, Pn)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for l in range(n):
                acc += Phi[i, l] * qc[l] * Phi[j, l]
            Pn[i, j] += 0.5 * h * acc
        Pn[i, i] += 0.5 * h * qc[i]
    _symmetrise(Pn)
    # --- the mean: RK4 with tau = B u (+ d) held ---
    t0 = Bm[0, 0] * u_thr[0] + Bm[0, 1] * u_thr[1] + Bm[0, 2] * u_thr[2] + Bm[0, 3] * u_thr[3]
    t1 = Bm[1, 0] * u_thr[0] + Bm[1, 1] * u_thr[1] + Bm[1, 2] * u_thr[2] + Bm[1, 3] * u_thr[3]
    t2 = Bm[2, 0] * u_thr[0] + Bm[2, 1] * u_thr[1] + Bm[2, 2] * u_thr[2] + Bm[2, 3] * u_thr[3]
    if i_d >= 0:
        t0 += x[i_d]
        t1 += x[i_d + 1]
        t2 += x[i_d + 2]
    x2, x3, x4, x5 = x[2], x[3], x[4], x[5]
    q = 0.5 * h
    a = _f(x2, x3, x4, x5, t0, t1, t2, m11, m22, m33, Xu, Yv, Nr, dm)
    b = _f(x2 + q * a[2], x3 + q * a[3], x4 + q * a[4], x5 + q * a[5], t0, t1, t2, m11, m22, m33, Xu, Yv, Nr, dm)
    c_ = _f(x2 + q * b[2], x3 + q * b[3], x4 + q * b[4], x5 + q * b[5], t0, t1, t2, m11, m22, m33, Xu, Yv, Nr, dm)
    e = _f(x2 + h * c_[2], x3 + h * c_[3], x4 + h * c_[4], x5 + h * c_[5], t0, t1, t2, m11, m22, m33, Xu, Yv, Nr, dm)
    w = h / 6.0
    xn = x.copy()
    for i in range(6):
        xn[i] = x[i] + w * (a[i] + 2 * b[i] + 2 * c_[i] + e[i])
    xn[2] = _wrap(xn[2])
    if i_bp >= 0 and finite_tau:
        k = math.exp(-h / bp_tau)
        xn[i_bp] *= k
        xn[i_bp + 1] *= k
    return xn, Pn


@numba.njit(cache=True)
def update(x, P, H, y, R, gate):
    """The linear measurement update (Joseph form) of x (n,), P (n, n) (not modified) with
    H (m, n), innovation y (m,), noise R (m, m), m = 1 or 2 (the filter's readings: GNSS,
    heading, gyro). Returns (x', P', S (m, m), NIS, accepted); a reading with NIS > gate is
    rejected (x, P returned unchanged)."""
    n = x.shape[0]
    m = y.shape[0]
    PHt = np.empty((n, m))
    _matmul(P, H.T, PHt)
    S = np.empty((m, m))
    _matmul(H, PHt, S)
    for i in range(m):
        for j in range(m):
            S[i, j] += R[i, j]
    Si = np.empty((m, m))
    if m == 1:
        Si[0, 0] = 1.0 / S[0, 0]
    else:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        Si[0, 0], Si[1, 1] = S[1, 1] / det, S[0, 0] / det
        Si[0, 1], Si[1, 0] = -S[0, 1] / det, -S[1, 0] / det
    nis = 0.0
    for i in range(m):
        for j in range(m):
            nis += y[i] * Si[i, j] * y[j]
    if not nis <= gate:
        return x.copy(), P.copy(), S, nis, False
    K = np.empty((n, m))
    _matmul(PHt, Si, K)
    xn = x.copy()
    for i in range(n):
        for j in range(m):
            xn[i] += K[i, j] * y[j]
    xn[2] = _wrap(xn[2])
    IKH = np.empty((n, n))
    _matmul(K, H, IKH)
    for i in range(n):
        for j in range(n):
            IKH[i, j] = -IKH[i, j]
        IKH[i, i] += 1.0
    T = np.empty((n, n))
    _matmul(IKH, P, T)
    Pn = np.empty((n, n))
    _matmul(T, IKH.T, Pn)
    KR = np.empty((n, m))
    _matmul(K, R, KR)
    KRK = np.empty((n, n))
    _matmul(KR, K.T, KRK)
    for i in range(n):
        for j in range(n):
            Pn[i, j] += KRK[i, j]
    _symmetrise(Pn)
    return xn, Pn, S, nis, True


_warm = False


def warm_up() -> None:
    """Load (or compile, the first time, ~4 s; numba caches them beside this file) both
    kernels for the filter's argument types, so that no run pays it inside a control period."""
    global _warm
    if _warm:
        return
    n = 9
    x, P = np.zeros(n), np.eye(n)
    xn, Pn = predict_once(x, P, np.zeros(4), 0.01, np.ones(6), np.zeros((3, 4)), np.zeros(n), -1, 6, math.inf)
    update(xn, Pn, np.zeros((1, n)), np.zeros(1), np.eye(1), math.inf)
    _warm = True
