"""FL-MPC of eq. (24)-(31): feedback linearisation + a linear MPC (OSQP) + predictive allocation.

1. Feedback-linearising law (25): tau = M (A nu + B zeta) + C(nu) nu + D nu turns the
   design model into nu_dot = A nu + B zeta, with A = -diag(a_diag) (stable, designer's
   choice) and B = diag(b_diag). Exact discretisation over ts (29):
   [Ad Bd; 0 I] = expm([A B; 0 0] ts).
2. Velocity reference (26)-(27), ``velocity_reference``:

   * ``"paper"`` (default, eq. 26 as written): nubar_d(k+i) = R(psi)^T (eta_d(k+i) - eta_hat)
     / (beta i ts) for i = 1..Np. beta scales everything: the correction of the tracking
     error and the reference's own motion alike, so beta = 1 asks to close the whole error
     in one step at i = 1, and beta > 1 also slows the feed-forward (a vessel asked for
     0.5 m/s is given 0.5 / beta m/s plus what the lag adds back).
   * ``"correction"``: beta scales only the correction:
     nubar_d(k+i) = R(psi)^T [(eta_d(k+i) - eta_d*(k)) / (i ts) + (eta_d*(k) - eta_hat) / (beta i ts)],
     the reference's own mean velocity over i steps plus the error spread over beta i ts.
     eta_d*(k) is the reference pose *now*: with the local planner on, row 0 is the
     measured pose (eq. 9) and carries no error, so eta_d*(k) = 2 eta_d(k+1) - eta_d(k+2),
     row 1 taken back one step along the reference (as the PI does, controllers/pi.py);
     it equals row 0 on a straight reference at constant speed.

   In both, nu_d = 2 (nubar_d - nu_hat) + nu_hat (eq. 27). The yaw component of
   eta_d - eta_hat is wrapped: the reference headings are first unwrapped to be continuous
   and within pi of the measured heading (``unwrap_heading_reference``), so a heading step
   from 3.0 to -3.0 rad asks for +0.283 rad, the short way. The paper is silent on beta,
   A, B, Q_FL and the rho term: all are settings (``testbed tune flmpc`` tunes them).
3. QP (28) in zeta(k..k+Np-1), condensed (nu(k+i) = Phi_i nu_hat + Gamma_i zeta)::

       min sum_{i=1..Np} (nu_i - nu_d,i)' Q_FL (nu_i - nu_d,i) + rho sum_i ||zeta_i - zeta_ss,i||^2
       s.t. tau_min <= tau_d(k+i) <= tau_max,  i = 0..Np-1                      (30)

   written here with rho ||zeta_i - zeta_ss,i||^2 (``zeta_weight``), zeta_ss,i = -B^-1 A
   nu_d(k+i+1) the input that holds nu_d: a regulariser about the steady-state input, so
   it smooths without a tracking bias. Without it (rho -> 0) the velocity reference of
   (26)-(27), which asks to close the position error within one step at i = 1, makes the
   loop chatter between the wrench bounds (measured: thrust change KPI ~35x larger).
   The wrench in (30) is (31) with C(.) and D linearised at nu_hat. The paper writes (31)
   as M (Ad nu(k+i) + Bd zeta(k+i)) + C(nu_hat) nu_hat + D nu_hat, which adds the momentum
   M nu(k+i+1) to forces; by default this module uses the wrench that law (25) actually
   applies, M (A nu(k+i) + B zeta(k+i)) + C(nu_hat) nu_hat + D nu_hat
   (``constraint_form="continuous"``); ``constraint_form="paper"`` selects the literal
   (31). Either way P and the constraint matrix do not depend on the data: they are built
   once. Each call first tries the unconstrained optimum -P^-1 q (P^-1 precomputed); if it
   satisfies (30) it is the exact QP solution (usual when tracking); otherwise OSQP solves
   the QP with q, l, u updated in place, warm-started from the shifted previous solution.
4. Wrench bounds tau_min/tau_max: the box of body wrenches B u can always produce inside
   the thruster limits (``controllers.allocation.wrench_box``): a fraction f
   (``yaw_fraction``) of each thruster's range is kept for yaw, giving |X| <= 2 (1 - f) U,
   |Y| <= 2 (1 - f) U, |N| <= f (a + b) U with U = 20 N: 28 N, 28 N, 8.1 N m for f = 0.3.
   Hence the allocation below is always feasible for the planned wrenches.
5. tau_d(k+i), i = 0..Np-1, from the law (25) along the predicted velocities (i = 0 is
   exact at nu_hat), goes to ``PredictiveAllocator``; the first thrust is applied.

Measured (``.venv/bin/python tests/_closed_loop.py flmpc 400``: 10 m circle at 0.5 m/s,
start 1 m off, 400 steps, Np = 20; QP + allocation + Python overhead per call, 2-core
machine): wall median 0.18 ms, p99 0.23 ms (quiet machine); 0.20 / 0.53 ms under a
load of ~5 from other jobs. Solving the QP with OSQP on every step (no unconstrained-optimum shortcut) and
the allocation as the full slack QP measured 1.0-1.4 ms median, 2-5 ms p99.

Never raises: on a QP failure the shifted previous thrust plan is used
(``fallback="shifted_previous"``), without one zero thrust (``"zero_thrust"``).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from controllers.allocation import AllocationSettings, PredictiveAllocator, wrench_box
from controllers.fault_tolerance import reduced_wrench_box
from controllers.fossen import FossenParams, wrap_angle
from controllers.nmpc import check_float, check_int, check_vector, unwrap_heading_reference
from controllers.protocol import ForcedFailure
from controllers.protocol import ControlOutput, Diagnostics, Observation


@dataclasses.dataclass(frozen=True)
class FLMPCSettings:
    """Settings of the FL-MPC (eq. 24-31) and its predictive allocation."""

    horizon: int = 20
    """Prediction horizon Np in steps (integer >= 1); Np * ts = 10 s as in the paper."""
    ts: float = 0.5
    """Sampling time, s (> 0)."""
    a_diag: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """A = -diag(a_diag) of the linearised system nu_dot = A nu + B zeta, 1/s (each > 0)."""
    b_diag: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """B = diag(b_diag), 1/s (each > 0); B = I is the usual choice."""
    beta: float = 1.0
    """beta of eq. (26) (> 0): > 1 asks for slower convergence to the reference."""
    velocity_reference: str = "paper"
    """Eq. (26): 'paper' = as written (beta scales the whole of eta_d - eta_hat); 'correction'
    = beta scales only the correction of the error, not the reference's own motion."""
    q_diag: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Diagonal of Q_FL, weights on [u, v, r] errors: s^2/m^2, s^2/m^2, s^2/rad^2 (each >= 0)."""
    zeta_weight: float = 1.0
    """rho (> 0), weight of the regulariser rho ||zeta_i - zeta_ss,i||^2, where zeta_ss,i =
    -B^-1 A nu_d(k+i+1) holds nu_d in steady state (so it adds no tracking bias); it keeps
    the QP strictly convex and stops the near-deadbeat chattering of eq. (26)-(27)."""
    yaw_fraction: float = 0.3
    """Fraction of each thruster's range kept for yaw in the wrench box (0 < f < 1)."""
    constraint_form: str = "continuous"
    """Wrench in (30): 'continuous' = M (A nu + B zeta) + ..., 'paper' = literal (31)."""
    eps: float = 1e-5
    """OSQP absolute and relative tolerance (> 0)."""
    max_iter: int = 4000
    """OSQP iteration limit (integer >= 1)."""
    allocation: AllocationSettings = AllocationSettings()
    """Settings of the predictive thrust allocation (a mapping from YAML is accepted)."""

    def __post_init__(self) -> None:
        own = "FLMPCSettings"
        check_int(own, "horizon", self.horizon, 1)
        check_float(own, "ts", self.ts, 0.0)
        for name in ("a_diag", "b_diag"):
            object.__setattr__(self, name, check_vector(own, name, getattr(self, name), 3, False))
        object.__setattr__(self, "q_diag", check_vector(own, "q_diag", self.q_diag, 3, True))
        check_float(own, "beta", self.beta, 0.0)
        check_float(own, "zeta_weight", self.zeta_weight, 0.0)
        if not (isinstance(self.yaw_fraction, (int, float)) and 0 < self.yaw_fraction < 1):
            raise ValueError(f"{own}.yaw_fraction = {self.yaw_fraction!r}: must be a number "
                             "in the open interval (0, 1)")
        if self.velocity_reference not in ("paper", "correction"):
            raise ValueError(f"{own}.velocity_reference = {self.velocity_reference!r}: must be one "
                             "of ['correction', 'paper']")
        if self.constraint_form not in ("continuous", "paper"):
            raise ValueError(f"{own}.constraint_form = {self.constraint_form!r}: must be one "
                             "of ['continuous', 'paper']")
        check_float(own, "eps", self.eps, 0.0)
        check_int(own, "max_iter", self.max_iter, 1)
        if isinstance(self.allocation, dict):
            object.__setattr__(self, "allocation", AllocationSettings(**self.allocation))
        if not isinstance(self.allocation, AllocationSettings):
            raise ValueError(f"{own}.allocation = {self.allocation!r}: must be "
                             "AllocationSettings or a mapping of its fields")


def _coriolis_times_nu(nu: np.ndarray, p: FossenParams) -> np.ndarray:
    """C(nu) nu of eq. (5) for one (3,) or many (n, 3) velocities."""
    u, v, r = nu[..., 0], nu[..., 1], nu[..., 2]
    return np.stack([-p.m22 * v * r, p.m11 * u * r, (p.m22 - p.m11) * u * v], axis=-1)


def _integrate_poses(eta: np.ndarray, nus: np.ndarray, ts: float) -> np.ndarray:
    """Poses (N+1, 3) along body velocities nus (N+1, 3) with eta_dot = R(psi) nu, midpoint rule."""
    vm = 0.5 * (nus[1:] + nus[:-1])
    psi = eta[2] + np.concatenate([[0.0], np.cumsum(ts * vm[:, 2])])
    psi_mid = 0.5 * (psi[1:] + psi[:-1])
    c, s = np.cos(psi_mid), np.sin(psi_mid)
    dx = ts * (c * vm[:, 0] - s * vm[:, 1])
    dy = ts * (s * vm[:, 0] + c * vm[:, 1])
    pred = np.column_stack([eta[0] + np.concatenate([[0.0], np.cumsum(dx)]),
                            eta[1] + np.concatenate([[0.0], np.cumsum(dy)]), psi])
    pred[:, 2] = wrap_angle(pred[:, 2])
    return pred


class FLMPC:
    """Feedback-linearising MPC + predictive allocation; implements the Controller protocol."""

    name = "flmpc"

    def __init__(self, params: FossenParams, settings: FLMPCSettings | None = None) -> None:
        self.params = params
        self.settings = settings if settings is not None else FLMPCSettings()
        self.horizon = self.settings.horizon
        self.ts = self.settings.ts
        self.allocator = PredictiveAllocator(params, self.settings.allocation, self.settings.ts)
        self.allocator.prepare(self.horizon)
        self._build()
        self.reset()

    def _build(self) -> None:
        import osqp

        s, p, N = self.settings, self.params, self.settings.horizon
        A = -np.diag(s.a_diag)
        Bm = np.diag(s.b_diag)
        E = np.zeros((6, 6))
        E[:3, :3], E[:3, 3:] = A * s.ts, Bm * s.ts
        Ed = scipy.linalg.expm(E)
        Ad, Bd = Ed[:3, :3], Ed[:3, 3:]
        self._A, self._B, self._Ad, self._Bd = A, Bm, Ad, Bd
        M = p.M
        # nu(k+i) = Phi[i] nu0 + Gam[i] zeta, i = 0..N
        Phi = np.zeros((N + 1, 3, 3))
        Gam = np.zeros((N + 1, 3, 3 * N))
        Phi[0] = np.eye(3)
        for i in range(N):
            Phi[i + 1] = Ad @ Phi[i]
            Gam[i + 1] = Ad @ Gam[i]
            Gam[i + 1][:, 3 * i: 3 * i + 3] += Bd
        self._Phi, self._Gam = Phi, Gam
        Gx = Gam[1:].reshape(3 * N, 3 * N)  # stacked nu(k+1..k+N)
        self._Px = Phi[1:].reshape(3 * N, 3)
        Qbar = np.kron(np.eye(N), np.diag(s.q_diag))
        H = Gx.T @ Qbar @ Gx + s.zeta_weight * np.eye(3 * N)
        self._GtQ = Gx.T @ Qbar
        self._zeta_ss = -np.linalg.solve(Bm, A)
        # wrench rows: tau_d(k+i) = M (Aw nu(k+i) + Bw zeta_i) + c_hat, i = 0..N-1
        Aw, Bw = (A, Bm) if s.constraint_form == "continuous" else (Ad, Bd)
        Ac = np.zeros((3 * N, 3 * N))
        self._Wc0 = np.zeros((3 * N, 3))  # dependence on nu0
        for i in range(N):
            rows = slice(3 * i, 3 * i + 3)
            Ac[rows] = M @ Aw @ Gam[i]
            Ac[rows, 3 * i: 3 * i + 3] += M @ Bw
            self._Wc0[rows] = M @ Aw @ Phi[i]
        self._tau_lo, self._tau_hi = wrench_box(p, s.yaw_fraction)
        self._lo_t, self._hi_t = np.tile(self._tau_lo, N), np.tile(self._tau_hi, N)
        self._P_inv = np.linalg.inv(2.0 * H)  # unconstrained optimum -P^-1 q, tried first
        self._Ac = Ac
        self._H = H
        self._setup_qp()

    def _setup_qp(self) -> None:
        """The OSQP problem of eq. (28)-(31), set up afresh (OSQP keeps its last iterate as the
        next warm start, so ``reset`` sets it up again for a repeat to be identical)."""
        import osqp

        s, N = self.settings, self.horizon
        self._qp = osqp.OSQP()
        self._qp.setup(sp.triu(sp.csc_matrix(2.0 * self._H), format="csc"), np.zeros(3 * N),
                       sp.csc_matrix(self._Ac), np.tile(self._tau_lo, N), np.tile(self._tau_hi, N),
                       verbose=False, eps_abs=s.eps, eps_rel=s.eps, max_iter=s.max_iter,
                       polishing=False, warm_starting=True, check_termination=5)

    def reset(self) -> None:
        """Back to the freshly built state: warm starts (ours and OSQP's), the previous
        thrust, the fallback plan and the full wrench box."""
        if getattr(self, "_tau_lo", None) is not None:
            self.thruster_status(None)
        if getattr(self, "_qp", None) is not None:
            self._setup_qp()
        self._zeta: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._u_prev = np.zeros(4)
        self._plan_u: np.ndarray | None = None
        self._plan_age = 0
        self.allocator.reset()

    def velocity_reference(self, eta: np.ndarray, nu: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """nu_d(k+i), i = 1..Np, eq. (26)-(27), (Np, 3) (``velocity_reference``: module docstring)."""
        N, ts, beta = self.horizon, self.ts, self.settings.beta
        ref = np.asarray(reference, dtype=float).copy()
        ref[:, 2] = unwrap_heading_reference(eta[2], ref[:, 2])
        c, s_ = math.cos(eta[2]), math.sin(eta[2])

        def body(d: np.ndarray) -> np.ndarray:
            return np.column_stack([c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1], d[:, 2]])

        i = np.arange(1, N + 1)[:, None]
        if self.settings.velocity_reference == "paper":
            nubar = body(ref[1:] - eta[None, :]) / (beta * i * ts)
        else:
            now = 2.0 * ref[1] - ref[2] if N >= 2 else ref[0]
            nubar = (body(ref[1:] - now[None, :]) / (i * ts)
                     + body(np.tile(now - eta, (N, 1))) / (beta * i * ts))
        return 2.0 * (nubar - nu[None, :]) + nu[None, :]

    def _fallback(self, t0: float, status: str, iterations: int) -> ControlOutput:
        if self._plan_u is not None:
            self._plan_age += 1
            u = self._plan_u[min(self._plan_age, self._plan_u.shape[0] - 1)]
            u, fb = np.clip(u, self.params.u_min, self.params.u_max), "shifted_previous"
        else:
            u, fb = np.zeros(4), "zero_thrust"
        self._zeta = self._y = None
        self._u_prev = u
        return ControlOutput(u=u, diagnostics=Diagnostics(
            solve_time_s=time.perf_counter() - t0, iterations=iterations, status=status,
            fallback=fb, failed=True))

    def thruster_status(self, status) -> None:
        """A thruster report (``controllers.fault_tolerance``): the wrench box of eq. (30) is
        scaled per axis to what the working thrusters produce (``reduced_box_scale``); the
        thrust returned is still for the design model's map, which the agent re-allocates.
        ``reset`` restores the full box."""
        self._tau_lo, self._tau_hi = reduced_wrench_box(self.params, self.settings.yaw_fraction, status)
        self._lo_t, self._hi_t = np.tile(self._tau_lo, self.horizon), np.tile(self._tau_hi, self.horizon)

    def inject_failure(self, active: bool) -> None:
        """Fault injection (testbed): while active, every solve fails and the documented
        fallback of this controller is used, exactly as for a real solver failure."""
        self._forced_failure = bool(active)

    def compute(self, obs: Observation, reference: np.ndarray) -> ControlOutput:
        t0 = time.perf_counter()
        N, p = self.horizon, self.params
        iterations = 0
        try:
            if getattr(self, "_forced_failure", False):
                raise ForcedFailure("forced solver failure (fault injection)")
            ref = np.asarray(reference, dtype=float)
            if ref.shape != (N + 1, 3):
                raise ValueError(f"reference shape {ref.shape}, expected {(N + 1, 3)}")
            eta = np.asarray(obs.eta, dtype=float)
            nu = np.asarray(obs.nu, dtype=float)
            if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu)) and np.all(np.isfinite(ref))):
                raise ValueError("non-finite observation or reference")
            nu_d = self.velocity_reference(eta, nu, ref)
            zeta_ref = nu_d @ self._zeta_ss.T  # input that holds nu_d: A nu_d + B zeta = 0
            q = 2.0 * (self._GtQ @ (self._Px @ nu - nu_d.ravel())
                       - self.settings.zeta_weight * zeta_ref.ravel())
            c_hat = _coriolis_times_nu(nu, p) + p.D @ nu
            off = self._Wc0 @ nu + np.tile(c_hat, N)
            lo, hi = self._lo_t - off, self._hi_t - off
            zeta = -self._P_inv @ q
            w = self._Ac @ zeta
            if np.all(w >= lo) and np.all(w <= hi):  # no wrench bound active: exact optimum
                status = "unconstrained_optimum"
                self._zeta, self._y = zeta, np.zeros_like(zeta)
            else:
                self._qp.update(q=q, l=lo, u=hi)
                if self._zeta is not None:
                    self._qp.warm_start(x=np.append(self._zeta[3:], self._zeta[-3:]),
                                        y=np.append(self._y[3:], self._y[-3:]))
                res = self._qp.solve(raise_error=False)
                iterations = int(res.info.iter)
                status = str(res.info.status)
                if res.info.status_val not in (1, 2) or not np.all(np.isfinite(res.x)):
                    return self._fallback(t0, f"qp: {status}", iterations)
                zeta = np.asarray(res.x).copy()
                self._zeta, self._y = zeta, np.asarray(res.y).copy()

            # wrench plan from law (25) along the prediction (exact at i = 0)
            Z = zeta.reshape(N, 3)
            NU = self._Phi[:N] @ nu + self._Gam[:N] @ zeta  # (N, 3): nu(k+i), i = 0..N-1
            tau_d = (NU @ self._A.T + Z @ self._B.T) @ p.M.T
            tau_d += _coriolis_times_nu(NU, p) + NU @ p.D.T
            tau_d = np.clip(tau_d, self._tau_lo, self._tau_hi)  # QP tolerance / C(nu) drift
            U, adiag = self.allocator.allocate(tau_d, self._u_prev)
        except Exception as exc:  # never raise to the caller
            return self._fallback(t0, f"exception: {type(exc).__name__}: {exc}", iterations)

        u = np.clip(U[0], p.u_min, p.u_max)
        self._u_prev = u
        self._plan_u, self._plan_age = U, 0
        # predicted poses: integrate eta_dot = R(psi) nu along the predicted velocities
        NUp = self._Phi @ nu + self._Gam @ zeta  # (N+1, 3)
        pred = _integrate_poses(eta, NUp, self.ts)
        failed = adiag.failed
        diag = Diagnostics(solve_time_s=time.perf_counter() - t0,
                           iterations=iterations + adiag.iterations,
                           status=f"qp: {status}; allocation: {adiag.status}",
                           fallback=adiag.fallback, failed=failed)
        return ControlOutput(u=u, diagnostics=diag, predicted_eta=pred)
