"""Predictive thrust allocation (after Haseltalab et al., IFAC 2020), used by FL-MPC and PI.

The paper: the allocation "minimizes the amount of force and the amount of change of force
per thruster" over the horizon and is predictive "for vessels that have slow reacting
actuators" (its ref. [28]). It writes B u = tau_d as a constraint; with B (3x4, eq. 32)
that leaves one null-space variable per step, so the change-of-force weight can only move
that one direction and is nearly inert (measured: W_d x10 left closed-loop KPIs the same
to four digits). Two forms, ``AllocationSettings.mode``:

``soft`` (default): the wrench demand is a weighted objective, not a constraint. Over a
horizon of N demands tau_d(i), i = 0..N-1, one box-constrained QP in u_0..u_{N-1}::

    min  sum_i (B f_bar_i - tau_d(i))' W_tau (B f_bar_i - tau_d(i))
               + u_i' W u_i + (u_i - u_{i-1})' W_d (u_i - u_{i-1})
    s.t. u_min <= u_i <= u_max

with u_{-1} the previously applied thrust and f_bar_i the thrust the propellers deliver on
average over step i. Without a lag model f_bar_i = u_i. With the optional first-order
lag model (``lag_time_constant`` T > 0: T f_dot = u - f, the command u_i held over ts)

    f_{i+1} = a f_i + (1 - a) u_i,   f_bar_i = c f_i + (1 - c) u_i,
    a = exp(-ts / T),  c = (T / ts) (1 - a)

so the allocation commands ahead of the lag (a step in demand gets a larger first
command). f_0, the thrust being delivered now, is the allocator's own estimate: the same
model run on the thrusts it was told were applied (``u_prev`` of each call; one call per
control period), from 0 after ``reset``. W_tau (``wrench_weight``) sets the trade: large
W_tau approaches B u = tau_d; W_d smooths. P of the QP does not depend on the data (built
once per N); each call first tries the unconstrained optimum -P^-1 q and takes it when
inside the bounds (the usual case), otherwise OSQP solves the box QP with q updated in
place, warm-started from the shifted previous solution.

``exact``: B u = tau_d as the paper writes it::

    min  sum_i  u_i' W u_i + (u_i - u_{i-1})' W_d (u_i - u_{i-1}) + w_s * ||s_i||_1
    s.t. B u_i + s_i = tau_d(i),   u_min <= u_i <= u_max

The slack s_i softens B u = tau_d only when the demand is outside what the thrusters can
produce. It is an *exact* (L1) penalty: with w_s above the largest multiplier of
B u = tau_d, the answer is the hard-constrained one whenever that one exists, so
B u = tau_d holds to solver precision, and otherwise the demand is met as closely as
possible in the 1-norm (weighted by w_s) without an exception. The L1 norm is written with
s_i = s_i^+ - s_i^-, s^+, s^- >= 0. (No lag model in this form: the settings refuse one.)

Fast path of ``exact`` (the usual case). B has a one-dimensional null space spanned by
n = [1, -1, -a/b, a/b] (B n = 0), so every u with B u = tau is
u = B^+ tau + n z with one scalar z. When every step's demand is reachable (the interval
of z allowed by u_min <= B^+ tau_i + n z_i <= u_max is non-empty for all i), the QP is
solved in z in R^N only: a tridiagonal P and box-like rows that do not depend on the data,
so only q, l and u are updated in place, warm-started from the shifted previous z (the
unconstrained optimum -P^-1 q is tried first and taken when inside the bounds). B u =
tau_d then holds exactly by construction (to rounding), and z is clipped into its interval
so the bounds hold exactly too. Only when some demand is unreachable is the full QP with
the L1 slack above solved (about 10x slower, never raises).

Defaults of ``soft`` (W = I 1/N^2, W_d = 4 I 1/N^2, W_tau = diag(40, 40, 160) in 1/N^2,
1/N^2, 1/(N m)^2; yaw weighted 4x because moment arms of about 0.5 m make 1 N m cost
as much as 2 N of force): hand-set, measured in tests/test_allocation.py and the closing
figures of issue 14; ``testbed tune`` tunes them per controller.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import scipy.sparse as sp

from controllers.fossen import FossenParams
from controllers.nmpc import check_float, check_int, check_vector
from controllers.protocol import Diagnostics


@dataclasses.dataclass(frozen=True)
class AllocationSettings:
    """Settings of the predictive thrust allocation (module docstring)."""

    mode: str = "soft"
    """'soft': B u ~ tau_d weighted by ``wrench_weight`` (the paper's trade of force and change
    of force against the demand); 'exact': B u = tau_d as a constraint (the slack only for
    unreachable demands)."""
    w_diag: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    """Diagonal of W, weight on each thruster force, 1/N^2 (each >= 0)."""
    wd_diag: tuple[float, float, float, float] = (4.0, 4.0, 4.0, 4.0)
    """Diagonal of W_d, weight on each thruster's change of force per step, 1/N^2 (each >= 0)."""
    wrench_weight: tuple[float, float, float] = (40.0, 40.0, 160.0)
    """'soft': diagonal of W_tau on the wrench error [X, Y, N]: 1/N^2, 1/N^2, 1/(N m)^2 (each > 0)."""
    lag_time_constant: float = 0.0
    """'soft': first-order lag T of the thrusters in the prediction, s (>= 0; 0 = no lag model)."""
    slack_weight: float = 1e4
    """'exact': w_s, L1 weight on the wrench residual B u - tau_d (> 0); must exceed the multipliers."""
    eps: float = 1e-6
    """OSQP absolute and relative tolerance (> 0)."""
    max_iter: int = 4000
    """OSQP iteration limit (integer >= 1)."""
    polish: bool = True
    """Let OSQP polish the softened (full) QP of 'exact' on its active set; the others need none."""

    def __post_init__(self) -> None:
        own = "AllocationSettings"
        if self.mode not in ("soft", "exact"):
            raise ValueError(f"{own}.mode = {self.mode!r}: must be one of ['exact', 'soft']")
        object.__setattr__(self, "w_diag", check_vector(own, "w_diag", self.w_diag, 4, True))
        object.__setattr__(self, "wd_diag", check_vector(own, "wd_diag", self.wd_diag, 4, True))
        object.__setattr__(self, "wrench_weight",
                           check_vector(own, "wrench_weight", self.wrench_weight, 3, False))
        check_float(own, "lag_time_constant", self.lag_time_constant, 0.0, lo_open=False)
        if self.mode == "exact" and self.lag_time_constant > 0:
            raise ValueError(f"{own}.lag_time_constant = {self.lag_time_constant!r}: the lag model "
                             "needs mode 'soft' (B u = tau_d cannot hold through a lag)")
        check_float(own, "slack_weight", self.slack_weight, 0.0)
        check_float(own, "eps", self.eps, 0.0)
        check_int(own, "max_iter", self.max_iter, 1)
        if not isinstance(self.polish, bool):
            raise ValueError(f"{own}.polish = {self.polish!r}: must be true or false")


def lag_matrices(N: int, ts: float, T: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(G (N, N), h (N,), a): the average delivered thrust over step i is
    f_bar_i = sum_j G[i, j] u_j + h[i] f_0 for a first-order lag T (per thruster), commands
    held over ts; a = exp(-ts / T) propagates f over one step. T = 0: G = I, h = 0, a = 0."""
    if T <= 0:
        return np.eye(N), np.zeros(N), 0.0
    a = math.exp(-ts / T)
    c = (T / ts) * (1.0 - a)
    G = np.zeros((N, N))
    for i in range(N):
        G[i, i] = 1.0 - c
        for j in range(i):
            G[i, j] = c * (1.0 - a) * a ** (i - 1 - j)
    h = c * a ** np.arange(N)
    return G, h, a


def wrench_box(params: FossenParams, yaw_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """A box of body wrenches [X, Y, N] that B u can always produce within the thrust limits.

    Write u1,2 = X/2 +- N1/a and u3,4 = Y/2 +- N2/b with N = N1 + N2 (eq. 32). Reserving a
    fraction f of each thruster's range for yaw, |X| <= 2 (1 - f) U, |N1| <= f a U,
    |Y| <= 2 (1 - f) U and |N2| <= f b U keep every |u_i| <= U, where U is the smaller of
    |u_min| and |u_max| (the symmetric part of the limits). Hence the box
    |X| <= 2 (1 - f) U, |Y| <= 2 (1 - f) U, |N| <= f (a + b) U.
    """
    U = min(abs(params.thrust_min), abs(params.thrust_max))
    if params.thrust_min > 0 or params.thrust_max < 0:
        U = 0.0  # zero thrust not inside the limits: no symmetric box exists
    f = yaw_fraction
    hi = np.array([2 * (1 - f) * U, 2 * (1 - f) * U, f * (params.a + params.b) * U])
    return -hi, hi


class PredictiveAllocator:
    """QP thrust allocation over a horizon; ``allocate(tau_d (N, 3), u_prev (4,))``."""

    def __init__(self, params: FossenParams, settings: AllocationSettings | None = None,
                 ts: float = 0.5) -> None:
        self.params = params
        self.settings = settings if settings is not None else AllocationSettings()
        check_float("PredictiveAllocator", "ts", ts, 0.0)
        self.ts = float(ts)
        """Control period, s: the step of the lag model (the controller's ts)."""
        self._problems: dict[int, dict] = {}  # exact: key N full QP, -N null-space QP; soft: ("soft", N)
        self._Bpinv = np.linalg.pinv(params.B)
        self._n = np.array([1.0, -1.0, -params.a / params.b, params.a / params.b])
        self._f = np.zeros(4)

    @property
    def delivered_estimate(self) -> np.ndarray:
        """The lag model's estimate of the thrust delivered at the last call, N (4,)."""
        return self._f.copy()

    def prepare(self, N: int) -> None:
        """Build the QPs for horizon N now, not on the first ``allocate`` call."""
        if self.settings.mode == "soft":
            self._soft(N)
        else:
            self._reduced(N)
            self._problem(N)

    def reset(self) -> None:
        """Forget warm starts, OSQP's included, and the lag model's state: the QPs are set up
        afresh on next use (as in a freshly built allocator), so that a repeat is identical."""
        built = sorted({k[1] if isinstance(k, tuple) else abs(k) for k in self._problems})
        self._problems.clear()
        self._f = np.zeros(4)
        for N in built:
            self.prepare(N)

    def _problem(self, N: int) -> dict:
        if N in self._problems:
            return self._problems[N]
        import osqp

        s, p = self.settings, self.params
        W, Wd = np.diag(s.w_diag), np.diag(s.wd_diag)
        nv = 10  # per step: u (4), s+ (3), s- (3)
        # quadratic part in u over the horizon: W on each, W_d on differences (incl. u_{-1})
        Huu = np.zeros((4 * N, 4 * N))
        for i in range(N):
            sl = slice(4 * i, 4 * i + 4)
            Huu[sl, sl] += W + Wd
            if i + 1 < N:
                nx = slice(4 * i + 4, 4 * i + 8)
                Huu[nx, nx] += Wd
                Huu[sl, nx] -= Wd
                Huu[nx, sl] -= Wd
        P = np.zeros((nv * N, nv * N))
        iu = np.concatenate([np.arange(nv * i, nv * i + 4) for i in range(N)])
        P[np.ix_(iu, iu)] = 2.0 * Huu
        q0 = np.zeros(nv * N)
        for i in range(N):
            q0[nv * i + 4: nv * i + 10] = s.slack_weight
        Bs = np.hstack([p.B, np.eye(3), -np.eye(3)])  # B u + s+ - s- = tau
        A = sp.vstack([sp.block_diag([Bs] * N), sp.eye(nv * N)], format="csc")
        lb = np.concatenate([np.concatenate([p.u_min, np.zeros(6)])] * N)
        ub = np.concatenate([np.concatenate([p.u_max, np.full(6, np.inf)])] * N)
        solver = osqp.OSQP()
        solver.setup(sp.triu(sp.csc_matrix(P), format="csc"), q0, A,
                     np.concatenate([np.zeros(3 * N), lb]), np.concatenate([np.zeros(3 * N), ub]),
                     verbose=False, eps_abs=s.eps, eps_rel=s.eps, max_iter=s.max_iter,
                     polishing=s.polish, warm_starting=True, polish_refine_iter=3)
        prob = {"solver": solver, "q0": q0, "lb": lb, "ub": ub, "Wd": Wd, "x": None, "y": None,
                "N": N, "nv": nv}
        self._problems[N] = prob
        return prob

    def _reduced(self, N: int) -> dict:
        """The null-space QP in z (N,) for reachable demands; built once per N."""
        key = -N
        if key in self._problems:
            return self._problems[key]
        import osqp

        s = self.settings
        n = self._n
        wn, wdn = float(n @ np.diag(s.w_diag) @ n), float(n @ np.diag(s.wd_diag) @ n)
        H = np.diag(np.full(N, wn + 2 * wdn))
        H[-1, -1] = wn + wdn
        H -= wdn * (np.eye(N, k=1) + np.eye(N, k=-1))
        A = sp.eye(N, format="csc")
        solver = osqp.OSQP()
        solver.setup(sp.triu(sp.csc_matrix(2.0 * H), format="csc"), np.zeros(N), A,
                     np.full(N, -1.0), np.full(N, 1.0), verbose=False, eps_abs=s.eps,
                     eps_rel=s.eps, max_iter=s.max_iter, polishing=False,
                     warm_starting=True, check_termination=5)
        prob = {"solver": solver, "x": None, "y": None, "P_inv": np.linalg.inv(2.0 * H)}
        self._problems[key] = prob
        return prob

    def _soft(self, N: int) -> dict:
        """The soft QP in U = [u_0; ...; u_{N-1}] (4N,): cost U' H U + 2 q' U with
        q = -Kt tau + Kf f_0 - Ku u_prev; box bounds. Built once per N."""
        key = ("soft", N)
        if key in self._problems:
            return self._problems[key]
        import osqp

        s, p = self.settings, self.params
        G, h, a = lag_matrices(N, self.ts, s.lag_time_constant)
        GB = np.kron(G, p.B)                                  # (3N, 4N): wrench of U
        Wt = np.kron(np.eye(N), np.diag(s.wrench_weight))
        Dl = np.kron(np.eye(N) - np.eye(N, k=-1), np.eye(4))  # u_i - u_{i-1} (u_{-1} apart)
        Wd = np.kron(np.eye(N), np.diag(s.wd_diag))
        H = GB.T @ Wt @ GB + np.kron(np.eye(N), np.diag(s.w_diag)) + Dl.T @ Wd @ Dl
        H = 0.5 * (H + H.T)
        Kt = GB.T @ Wt                                        # (4N, 3N)
        Kf = GB.T @ Wt @ np.kron(h[:, None], p.B)             # (4N, 4): delivered now
        Ku = Dl.T @ Wd[:, :4]                                 # (4N, 4): u_{-1}
        solver = osqp.OSQP()
        solver.setup(sp.triu(sp.csc_matrix(2.0 * H), format="csc"), np.zeros(4 * N),
                     sp.eye(4 * N, format="csc"), np.tile(p.u_min, N), np.tile(p.u_max, N),
                     verbose=False, eps_abs=s.eps, eps_rel=s.eps, max_iter=s.max_iter,
                     polishing=False, warm_starting=True, check_termination=5)
        prob = {"solver": solver, "H_inv": np.linalg.inv(H), "Kt": Kt, "Kf": Kf, "Ku": Ku,
                "a": a, "x": None, "y": None}
        self._problems[key] = prob
        return prob

    def _allocate_soft(self, t0: float, tau: np.ndarray, u_prev: np.ndarray) -> tuple[np.ndarray, Diagnostics]:
        p = self.params
        N = tau.shape[0]
        prob = self._soft(N)
        a = prob["a"]
        self._f = a * self._f + (1.0 - a) * u_prev if a > 0 else u_prev.copy()
        q = -prob["Kt"] @ tau.ravel() + prob["Kf"] @ self._f - prob["Ku"] @ u_prev
        U = -prob["H_inv"] @ q
        lo, hi = np.tile(p.u_min, N), np.tile(p.u_max, N)
        if np.all(U >= lo) and np.all(U <= hi):
            prob["x"], prob["y"] = U, np.zeros_like(U)
            return U.reshape(N, 4), Diagnostics(solve_time_s=time.perf_counter() - t0, iterations=0,
                                                status="soft: unconstrained_optimum")
        solver = prob["solver"]
        solver.update(q=2.0 * q)
        if prob["x"] is not None:
            x, y = prob["x"], prob["y"]
            solver.warm_start(x=np.concatenate([x[4:], x[-4:]]), y=np.concatenate([y[4:], y[-4:]]))
        res = solver.solve(raise_error=False)
        if not (res.info.status_val in (1, 2) and res.x is not None and np.all(np.isfinite(res.x))):
            prob["x"] = None
            raise RuntimeError(f"OSQP status {res.info.status}")
        x = np.clip(np.asarray(res.x), lo, hi)
        prob["x"], prob["y"] = x.copy(), np.asarray(res.y).copy()
        return x.reshape(N, 4), Diagnostics(solve_time_s=time.perf_counter() - t0,
                                            iterations=int(res.info.iter),
                                            status=f"soft: {res.info.status}")

    def allocate(self, tau_d: np.ndarray, u_prev: np.ndarray) -> tuple[np.ndarray, Diagnostics]:
        """Thrust per step (N, 4) for the wrench demands tau_d (N, 3); never raises.

        ``u_prev``: the thrust applied since the previous call (the lag model's input).
        On a solver failure: per step, the least-squares thrust B^+ tau_d clipped to the
        limits (fallback "clipped_pseudoinverse").
        """
        t0 = time.perf_counter()
        p = self.params
        tau = np.atleast_2d(np.asarray(tau_d, dtype=float))
        N = tau.shape[0]
        try:
            u_prev = np.clip(np.asarray(u_prev, dtype=float).reshape(4), p.u_min, p.u_max)
            if tau.shape[1] != 3 or not np.all(np.isfinite(tau)):
                raise ValueError(f"tau_d must be finite with shape (N, 3), got {tau.shape}")
            if not np.all(np.isfinite(u_prev)):
                raise ValueError("u_prev must be finite")
            if self.settings.mode == "soft":
                return self._allocate_soft(t0, tau, u_prev)
            C = tau @ self._Bpinv.T  # (N, 4) minimum-norm thrust per step
            n = self._n
            bound_a = (p.u_min - C) / n
            bound_b = (p.u_max - C) / n
            lo = np.minimum(bound_a, bound_b).max(axis=1)
            hi = np.maximum(bound_a, bound_b).min(axis=1)
            if np.all(lo <= hi):
                return self._allocate_reduced(t0, C, lo, hi, u_prev)
            prob = self._problem(N)
            nv = prob["nv"]
            q = prob["q0"].copy()
            q[0:4] = -2.0 * prob["Wd"] @ u_prev
            flat = tau.ravel()
            l = np.concatenate([flat, prob["lb"]])
            u = np.concatenate([flat, prob["ub"]])
            solver = prob["solver"]
            solver.update(q=q, l=l, u=u)
            if prob["x"] is not None:
                x, y = prob["x"], prob["y"]
                xs = np.concatenate([x[nv:], x[-nv:]])
                ys = np.concatenate([y[3:3 * N], y[3 * N - 3:3 * N],
                                     y[3 * N + nv:], y[-nv:]])
                solver.warm_start(x=xs, y=ys)
            res = solver.solve(raise_error=False)
            status = str(res.info.status)
            ok = res.info.status_val in (1, 2) and res.x is not None and np.all(np.isfinite(res.x))
            if not ok:
                raise RuntimeError(f"OSQP status {status}")
            x = np.asarray(res.x)
            prob["x"], prob["y"] = x.copy(), np.asarray(res.y).copy()
            U = np.clip(x.reshape(N, nv)[:, 0:4], p.u_min, p.u_max)
            diag = Diagnostics(solve_time_s=time.perf_counter() - t0,
                               iterations=int(res.info.iter), status=f"softened ({status})")
            return U, diag
        except Exception as exc:  # never raise to the controller
            for key in (N, ("soft", N)):
                if key in self._problems:
                    self._problems[key]["x"] = None
            try:
                U = np.clip(np.linalg.lstsq(p.B, tau.T, rcond=None)[0].T, p.u_min, p.u_max)
                if not np.all(np.isfinite(U)):
                    raise ValueError
            except Exception:
                U = np.zeros((max(N, 1), 4))
            diag = Diagnostics(solve_time_s=time.perf_counter() - t0, status=f"failed: {exc}",
                               fallback="clipped_pseudoinverse", failed=True)
            return U, diag

    def _allocate_reduced(self, t0: float, C: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                          u_prev: np.ndarray) -> tuple[np.ndarray, Diagnostics]:
        N = C.shape[0]
        s, n = self.settings, self._n
        prob = self._reduced(N)
        # linear term of the cost in z (see the module docstring): 2 g
        Wn = np.asarray(s.w_diag) * n
        Wdn = np.asarray(s.wd_diag) * n
        Dc = np.diff(C, axis=0, prepend=u_prev[None, :])  # c_i - c_{i-1}, c_{-1} = u_prev
        g = C @ Wn + Dc @ Wdn
        g[:-1] -= Dc[1:] @ Wdn
        z = -prob["P_inv"] @ (2.0 * g)
        if np.all(z >= lo) and np.all(z <= hi):  # no thrust bound active: exact optimum
            prob["x"], prob["y"] = z, np.zeros(N)
            U = np.clip(C + np.outer(z, n), self.params.u_min, self.params.u_max)
            return U, Diagnostics(solve_time_s=time.perf_counter() - t0, iterations=0,
                                  status="unconstrained_optimum")
        solver = prob["solver"]
        solver.update(q=2.0 * g, l=lo, u=hi)
        if prob["x"] is not None:
            x, y = prob["x"], prob["y"]
            solver.warm_start(x=np.append(x[1:], x[-1]), y=np.append(y[1:], y[-1]))
        res = solver.solve(raise_error=False)
        if res.info.status_val in (1, 2) and np.all(np.isfinite(res.x)):
            z = np.clip(np.asarray(res.x), lo, hi)
            prob["x"], prob["y"] = z.copy(), np.asarray(res.y).copy()
            status, failed, fallback = str(res.info.status), False, None
        else:  # keep B u = tau exact: the feasible z closest to 0
            prob["x"] = None
            z = np.clip(np.zeros(N), lo, hi)
            status, failed, fallback = f"failed: {res.info.status}", True, "feasible_min_norm"
        U = C + np.outer(z, n)
        U = np.clip(U, self.params.u_min, self.params.u_max)  # rounding only: z is feasible
        return U, Diagnostics(solve_time_s=time.perf_counter() - t0,
                              iterations=int(res.info.iter), status=status,
                              fallback=fallback, failed=failed)
