"""NMPC of eq. (17)-(23): thrust allocation inside one nonlinear optimal-control problem.

Problem (multiple shooting, one RK4 step of the design model per ts, ``casadi_rk4``; the
default solver eliminates the states, see below)::

    min  sum_{i=1..Np} (eta_i - eta_d,i)' Q (eta_i - eta_d,i) + sum_{i=0..Np-1} u_i' R u_i
    s.t. x_0 = [eta_hat; nu_hat],  x_{i+1} = F(x_i, u_i),  u_min <= u_i <= u_max

with R 4x4 (the paper's 3x3 R cannot weigh 4 thrusters). The heading error is wrapped by
*unwrapping the reference before the solve*: psi_d(k) is moved by a multiple of 2 pi to
lie within pi of the measured heading, and every later psi_d(k+i) is made continuous with
the one before (``unwrap_heading_reference``). The cost then uses the plain difference
psi_i - psi_d,i, which is smooth (atan2(sin e, cos e) in the cost has a jump at e = +-pi
that a Newton-type solver handles badly) and equals the wrapped error as long as the
predicted heading stays within pi of the unwrapped reference, i.e. always in practice.
A heading step from 3.0 to -3.0 rad therefore becomes a step from 3.0 to 2 pi - 3.0 =
3.283 rad: the short way through pi.

Warm start: the previous solution shifted by one stage (last stage repeated), primal and
dual (lam_g, lam_x) where the solver accepts them.

Solver chosen by measurement (``NMPCSettings.solver``):

* ``gn_sqp`` (default, ``controllers.gn_sqp``): the same problem in single shooting (the
  states eliminated by the RK4 rollout, 4 Np unknowns), a Gauss-Newton SQP whose dense
  convex QPs DAQP solves, called through zero-copy CasADi function buffers. It reaches the
  multiple-shooting ipopt optimum to 3e-8 N with a tight tolerance and to 6e-4 N with the
  default one (``tests/test_nmpc.py::test_gn_sqp_reaches_the_ipopt_optimum``). Its
  iteration budget (30) is what makes its time bounded: when it is reached the iterate is
  applied (status "max_iter", 5 of 600 solves in the benchmark below).
* ``ipopt`` (mumps) and ``fatrop`` on the multiple-shooting NLP below; ``sqpmethod_*``.

``testbed bench controllers`` (3 vessels in formation, an object on the route, local
planner on all vessels, 200 steps = 600 solves; one run, the solvers side by side, on
the 2-core build machine while another job was running):

    solver      median    p99       failures   (far-off start, 8 m and 1.5 rad off, 160 steps)
    gn_sqp      1.10 ms   6.9 ms    0/600      0/160 fall back, settles in 5.5 s
    ipopt       3.81 ms   11.7 ms   0/600      0/160, settles in 6.0 s
    fatrop      2.08 ms   11.9 ms   3/600      6/160 fall back

The hard solves are in the avoidance manoeuvre, where the plan changes from one period to
the next. Gauss-Newton drops the curvature of the dynamics, so it converges linearly: a
far-off start with a budget of 20 iterations instead of 30 cascaded (plans applied
unconverged, then predictions diverging at high yaw rates: 8/160 fall back), so 30 it is.
Earlier measurements of the multiple-shooting solvers (circle, quiet machine): fatrop
1.32 / 1.53 ms, ipopt 1.98 / 2.63 ms median / p99; sqpmethod + qrqp or + osqp diverge
from far-off starts (160/160 fail). ipopt's time goes mostly into the exact Hessian of
the RK4 map (~25k SX instructions); JIT-compiling it took 27 s for ~15 % gain.
Reproduce the circle figures: ``.venv/bin/python tests/_closed_loop.py nmpc_all 400``.

The solver never raises to the caller: on a failed solve (or any exception) the shifted
previous plan's next input is returned, clipped to the thruster limits, with
``Diagnostics(failed=True, fallback="shifted_previous")``; without a previous plan zero
thrust with ``fallback="zero_thrust"``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from controllers.fossen import FossenParams, casadi_rk4, rk4_step, wrap_angle
from controllers.protocol import ForcedFailure
from controllers.protocol import ControlOutput, Diagnostics, Observation

_SOLVERS = ("gn_sqp", "fatrop", "ipopt", "sqpmethod_qrqp", "sqpmethod_osqp")


def check_vector(owner: str, name: str, value, n: int, allow_zero: bool) -> tuple:
    try:
        vals = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        vals = ()
    bound = ">= 0" if allow_zero else "> 0"
    ok = len(vals) == n and all(math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
                                for v in vals)
    if not ok:
        raise ValueError(f"{owner}.{name} = {value!r}: must be {n} finite numbers {bound}")
    return vals


def check_int(owner: str, name: str, value, lo: int, hi: int | None = None) -> None:
    ok = isinstance(value, int) and not isinstance(value, bool) and value >= lo
    ok = ok and (hi is None or value <= hi)
    if not ok:
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ValueError(f"{owner}.{name} = {value!r}: must be an integer {rng}")


def check_float(owner: str, name: str, value, lo: float, lo_open: bool = True,
                 hi: float | None = None) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > lo if lo_open else value >= lo) and (hi is None or value <= hi)
    if not ok:
        rng = (f"> {lo}" if lo_open else f">= {lo}") + ("" if hi is None else f" and <= {hi}")
        raise ValueError(f"{owner}.{name} = {value!r}: must be a finite number {rng}")



@dataclasses.dataclass(frozen=True)
class NMPCSettings:
    """Settings of the NMPC (eq. 17-23). Plain Python values so they can come from YAML."""

    horizon: int = 10
    """Prediction horizon Np in steps (integer >= 1); Np * ts = 5 s as in the paper."""
    ts: float = 0.5
    """Sampling time, s (> 0); the paper's loop ran at 2 Hz."""
    q_diag: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Diagonal of Q, weights on [x, y, psi] errors: 1/m^2, 1/m^2, 1/rad^2 (each >= 0)."""
    r_diag: tuple[float, float, float, float] = (1e-3, 1e-3, 1e-3, 1e-3)
    """Diagonal of the 4x4 R, weight per thruster force, 1/N^2 (each > 0)."""
    nu_max: tuple[float, float, float] = (2.0, 1.0, 1.0)
    """Bounds |u|, |v|, |r| on the predicted velocities of stages 1..Np: m/s, m/s, rad/s
    (each > 0). They keep the prediction where one RK4 step per ts is accurate
    (|r| ts <= 0.5 rad); without them, from a start 8 m off the path, fatrop found plans
    spinning at > 5 rad/s that exploit the RK4 error, then hung (measured). They are far
    above the tested operating speeds (0.5 m/s) and reachable from any practical state
    within one step (decelerations up to 3 m/s^2 and 20 rad/s^2 are available)."""
    terminal_weight: float = 1.0
    """Factor on Q for the last stage eta(k+Np) (>= 0); 1 = the paper's plain sum."""
    rk4_substeps: int = 1
    """RK4 substeps per ts inside the prediction model (integer >= 1)."""
    solver: str = "gn_sqp"
    """Solver: one of 'gn_sqp' (default: Gauss-Newton SQP in single shooting with DAQP,
    ``controllers.gn_sqp``), 'fatrop', 'ipopt', 'sqpmethod_qrqp', 'sqpmethod_osqp'
    (multiple shooting through ``casadi.nlpsol``)."""
    max_iter: int | None = None
    """Iteration limit (integer >= 1); None = the solver's default: 30 for gn_sqp, 200 for
    the others. gn_sqp: reaching it applies the current iterate (an iteration budget, as
    in real-time NMPC: the iterate meets the thrust bounds exactly and the velocity bounds
    to 1e-3; status "max_iter", not a failure). Others: reaching it is a failure.
    A cold start 8 m off the path needed 134 fatrop iterations (measured); warm 4-10."""
    tol: float | None = None
    """Tolerance (> 0); None = the solver's default. gn_sqp: 1e-2 N on the largest thrust
    change of an iteration (0.05 % of the 20 N range, below any thruster's resolution);
    others: 1e-6 (the NLP solver's own KKT tolerance)."""

    def __post_init__(self) -> None:
        own = "NMPCSettings"
        check_int(own, "horizon", self.horizon, 1)
        check_float(own, "ts", self.ts, 0.0)
        object.__setattr__(self, "q_diag", check_vector(own, "q_diag", self.q_diag, 3, True))
        object.__setattr__(self, "r_diag", check_vector(own, "r_diag", self.r_diag, 4, False))
        object.__setattr__(self, "nu_max", check_vector(own, "nu_max", self.nu_max, 3, False))
        check_float(own, "terminal_weight", self.terminal_weight, 0.0, lo_open=False)
        check_int(own, "rk4_substeps", self.rk4_substeps, 1)
        if self.solver not in _SOLVERS:
            raise ValueError(f"{own}.solver = {self.solver!r}: must be one of {list(_SOLVERS)}")
        gn = self.solver == "gn_sqp"
        if self.max_iter is None:
            object.__setattr__(self, "max_iter", 30 if gn else 200)
        if self.tol is None:
            object.__setattr__(self, "tol", 1e-2 if gn else 1e-6)
        check_int(own, "max_iter", self.max_iter, 1)
        check_float(own, "tol", self.tol, 0.0)


def unwrap_heading_reference(psi_now: float, psi_ref: np.ndarray) -> np.ndarray:
    """Shift psi_ref by multiples of 2 pi: first entry within pi of psi_now, then continuous."""
    psi_ref = np.asarray(psi_ref, dtype=float)
    out = np.empty_like(psi_ref)
    out[0] = psi_now + wrap_angle(psi_ref[0] - psi_now)
    out[1:] = out[0] + np.cumsum(wrap_angle(np.diff(psi_ref)))
    return out


class NMPC:
    """Nonlinear MPC, eq. (17)-(23); implements ``controllers.protocol.Controller``."""

    name = "nmpc"

    def __init__(self, params: FossenParams, settings: NMPCSettings | None = None) -> None:
        self.params = params
        self.settings = settings if settings is not None else NMPCSettings()
        self.horizon = self.settings.horizon
        self.ts = self.settings.ts
        self._build()
        self.reset()

    # --- problem -------------------------------------------------------------------------
    def _build(self) -> None:
        import casadi as ca

        s, p, N = self.settings, self.params, self.settings.horizon
        F = casadi_rk4(p, s.ts, s.rk4_substeps)
        self._sqp = None
        if s.solver == "gn_sqp":
            from controllers.gn_sqp import GaussNewtonSQP

            q_stage = np.tile(np.asarray(s.q_diag, float), (N, 1))
            q_stage[-1] *= s.terminal_weight
            self._sqp = GaussNewtonSQP(F, N, q_stage, s.r_diag, p.u_min, p.u_max, s.nu_max,
                                       max_iter=s.max_iter, tol=s.tol)
            return

        Q = ca.DM(np.diag(s.q_diag))
        R = ca.DM(np.diag(s.r_diag))
        P = ca.SX.sym("p", 6 + 3 * N)  # [x_hat(6); eta_d(k+1..k+Np) row-major]
        xs = [ca.SX.sym(f"x{i}", 6) for i in range(N + 1)]
        us = [ca.SX.sym(f"u{i}", 4) for i in range(N)]
        w, g, J = [], [], 0
        for i in range(N):
            w += [xs[i], us[i]]
            if i == 0:
                g.append(xs[0] - P[0:6])
            g.append(xs[i + 1] - F(xs[i], us[i]))
            e = xs[i + 1][0:3] - P[6 + 3 * i: 9 + 3 * i]
            qi = Q * (s.terminal_weight if i == N - 1 else 1.0)
            J = J + ca.mtimes([e.T, qi, e]) + ca.mtimes([us[i].T, R, us[i]])
        w.append(xs[N])
        nlp = {"x": ca.vertcat(*w), "p": P, "f": J, "g": ca.vertcat(*g)}

        nw = 10 * N + 6
        lbw = np.full(nw, -np.inf)
        ubw = np.full(nw, np.inf)
        for i in range(N):
            lbw[10 * i + 6: 10 * i + 10] = p.u_min
            ubw[10 * i + 6: 10 * i + 10] = p.u_max
            lbw[10 * (i + 1) + 3: 10 * (i + 1) + 6] = -np.asarray(s.nu_max)
            ubw[10 * (i + 1) + 3: 10 * (i + 1) + 6] = np.asarray(s.nu_max)
        self._lbw, self._ubw = lbw, ubw
        self._ng = 6 * (N + 1)
        self._zeros_g = np.zeros(self._ng)


        if s.solver == "fatrop":
            opts = {"structure_detection": "auto", "equality": [True] * (6 * (N + 1)),
                    "expand": True, "print_time": False,
                    "fatrop": {"print_level": 0, "max_iter": s.max_iter, "tol": s.tol,
                               "mu_init": 1e-2}}
            self._solver = ca.nlpsol("nmpc", "fatrop", nlp, opts)
        elif s.solver == "ipopt":
            opts = {"expand": True, "print_time": False,
                    "ipopt": {"print_level": 0, "max_iter": s.max_iter, "tol": s.tol,
                              "sb": "yes", "warm_start_init_point": "yes",
                              "mu_init": 1e-3, "warm_start_bound_push": 1e-6,
                              "warm_start_mult_bound_push": 1e-6}}
            self._solver = ca.nlpsol("nmpc", "ipopt", nlp, opts)
        else:
            qp = s.solver.split("_", 1)[1]
            qp_opts = {"print_iter": False, "print_header": False, "error_on_fail": False} \
                if qp == "qrqp" else {"osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7,
                                               "polishing": True}, "error_on_fail": False}
            opts = {"expand": True, "print_time": False, "qpsol": qp, "qpsol_options": qp_opts,
                    "max_iter": s.max_iter, "tol_pr": s.tol, "tol_du": s.tol,
                    "print_header": False, "print_iteration": False, "print_status": False,
                    "error_on_fail": False}
            self._solver = ca.nlpsol("nmpc", "sqpmethod", nlp, opts)


    def reset(self) -> None:
        """Forget the previous plan (warm start and fallback)."""
        self._w: np.ndarray | None = None      # NLP solvers: shifted primal warm start
        self._u_warm: np.ndarray | None = None  # gn_sqp: shifted inputs (Np, 4)
        self._lam_g: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None
        self._plan_u: np.ndarray | None = None  # (Np, 4) last successful plan
        self._plan_age = 0  # control periods since that plan was computed

    # --- helpers -------------------------------------------------------------------------
    def _initial_guess(self, x0: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Without a previous solution: roll out zero thrust from x0 (cheap, consistent)."""
        N = self.horizon
        w = np.zeros(10 * N + 6)
        x = x0.copy()
        nu_max = np.asarray(self.settings.nu_max)
        for i in range(N):
            w[10 * i: 10 * i + 6] = x
            x = rk4_step(x, np.zeros(4), self.params, self.ts, substeps=4)
            x[3:] = np.clip(x[3:], -nu_max, nu_max)  # the guess within the state bounds
        w[10 * N:] = x
        return w

    def _fallback(self, t0: float, status: str, iterations: int = 0) -> ControlOutput:
        if self._plan_u is not None:
            self._plan_age += 1
            idx = min(self._plan_age, self.horizon - 1)
            u = np.clip(self._plan_u[idx], self.params.u_min, self.params.u_max)
            fb = "shifted_previous"
        else:
            u = np.zeros(4)
            fb = "zero_thrust"
        # next warm start from scratch: the failed iterate is not trusted
        self._w = self._lam_g = self._lam_x = self._u_warm = None
        diag = Diagnostics(solve_time_s=time.perf_counter() - t0, iterations=iterations,
                           status=status, fallback=fb, failed=True)
        return ControlOutput(u=u, diagnostics=diag, predicted_eta=None)

    # --- Controller protocol ---------------------------------------------------------------
    def inject_failure(self, active: bool) -> None:
        """Fault injection (testbed): while active, every solve fails and the documented
        fallback of this controller is used, exactly as for a real solver failure."""
        self._forced_failure = bool(active)

    def compute(self, obs: Observation, reference: np.ndarray) -> ControlOutput:
        t0 = time.perf_counter()
        N = self.horizon
        iterations = 0
        try:
            if getattr(self, "_forced_failure", False):
                raise ForcedFailure("forced solver failure (fault injection)")
            ref = np.asarray(reference, dtype=float)
            if ref.shape != (N + 1, 3):
                raise ValueError(f"reference shape {ref.shape}, expected {(N + 1, 3)}")
            x0 = np.concatenate([np.asarray(obs.eta, float), np.asarray(obs.nu, float)])
            if not (np.isfinite(x0).all() and np.isfinite(ref).all()):
                raise ValueError("non-finite observation or reference")
            ref = ref.copy()
            ref[:, 2] = unwrap_heading_reference(x0[2], ref[:, 2])

            if self._sqp is not None:
                U0 = self._u_warm if self._u_warm is not None else np.zeros((N, 4))
                res = self._sqp.solve(x0, ref[1:], U0)
                iterations, status = res.iterations, res.status
                ok = res.success or res.status == "max_iter"
                U, X = res.U, res.X
            else:
                if self._w is None:
                    w0 = self._initial_guess(x0, ref)
                    lam_g0, lam_x0 = self._zeros_g, np.zeros_like(w0)
                else:
                    w0 = self._w.copy()
                    # the stored heading may be off by 2 pi from this solve's unwrapped frame
                    k2pi = 2 * math.pi * round((x0[2] - w0[2]) / (2 * math.pi))
                    if k2pi:
                        w0[2::10] += k2pi
                    w0[0:6] = x0
                    lam_g0, lam_x0 = self._lam_g, self._lam_x
                pvec = np.concatenate([x0, ref[1:].ravel()])
                sol = self._solver(x0=w0, p=pvec, lbx=self._lbw, ubx=self._ubw,
                                   lbg=self._zeros_g, ubg=self._zeros_g,
                                   lam_g0=lam_g0, lam_x0=lam_x0)
                stats = self._solver.stats()
                iterations = int(stats.get("iter_count", 0) or 0)
                status = str(stats.get("return_status", "unknown"))
                w = np.asarray(sol["x"]).ravel()
                ok = bool(stats.get("success", False))
                U = np.stack([w[10 * i + 6: 10 * i + 10] for i in range(N)])
                X = np.stack([w[10 * i: 10 * i + 6] for i in range(N + 1)])
            if not ok or not (np.isfinite(U).all() and np.isfinite(X).all()):
                return self._fallback(t0, status, iterations)
        except Exception as exc:  # the controller never raises to the caller
            return self._fallback(t0, f"exception: {type(exc).__name__}: {exc}", iterations)

        # shifted warm start for the next call (the last input repeated)
        if self._sqp is not None:
            self._u_warm = np.vstack([U[1:], U[-1:]])
        else:
            ws = np.empty_like(w)
            for i in range(N):
                j = min(i + 1, N - 1)
                ws[10 * i: 10 * i + 6] = X[i + 1]
                ws[10 * i + 6: 10 * i + 10] = U[j]
            ws[10 * N:] = X[N]
            lam_g = np.asarray(sol["lam_g"]).ravel()
            lam_x = np.asarray(sol["lam_x"]).ravel()
            lg = lam_g.reshape(N + 1, 6)  # [x0 constraint, gap 0..N-1]
            self._lam_g = np.concatenate([lg[1:].ravel(), lg[-1]])
            self._lam_x = np.concatenate([lam_x[10:10 * N], lam_x[10 * N - 10:10 * N], np.zeros(6)])
            self._w = ws
        self._plan_u = U
        self._plan_age = 0

        u = np.clip(U[0], self.params.u_min, self.params.u_max)
        pred = X[:, 0:3].copy()
        pred[:, 2] = wrap_angle(pred[:, 2])
        diag = Diagnostics(solve_time_s=time.perf_counter() - t0, iterations=iterations,
                           status=status, fallback=None, failed=False)
        return ControlOutput(u=u, diagnostics=diag, predicted_eta=pred)

