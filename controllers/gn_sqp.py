"""Gauss-Newton SQP for the NMPC's tracking problem, eq. (17)-(23), in single shooting.

The problem of ``controllers.nmpc`` with the predicted states eliminated by the RK4
rollout X(U) = (x_1 .. x_Np) of the design model from the measured state x_0::

    min_U  sum_i (eta_i(U) - eta_d,i)' Q_i (eta_i(U) - eta_d,i) + sum_i u_i' R u_i
    s.t.   u_min <= u_i <= u_max,   |nu_i(U)| <= nu_max     (i = 1..Np)

is the same optimisation problem as the multiple-shooting NLP (same cost, same
constraints, same minimisers); only the unknowns differ (4 Np inputs instead of
10 Np + 6 inputs and states). Its cost is a sum of squares r(U)' r(U), so the
Gauss-Newton model J_r' J_r of its Hessian is positive semidefinite (R > 0 makes it
definite), and each iteration solves the dense convex QP

    min_d  1/2 d' (2 J_r' J_r) d + (2 J_r' r)' d
    s.t.   u_min - U <= d <= u_max - U,  -nu_max - nu(U) <= J_nu d <= nu_max - nu(U)

with DAQP (a dual active-set solver for small dense QPs, through ``casadi.conic``). An
expanded SX function gives each stage's next state and Jacobians A = dF/dx, B = dF/du; an
MX graph condenses them into d(eta)/dU and d(nu)/dU, forms the QP data and calls DAQP, and
is evaluated through ``casadi.Function.buffer()`` on numpy arrays (no conversion: ~1 us per
call instead of ~40 us). The step is taken with a backtracking line search on the l1
merit function cost + mu * (velocity-bound violation), with a filter-type acceptance (less
cost, no more violation). The iteration stops when the largest input change of the step
just taken is below ``tol`` (N; that last small step is still applied, so a warm-started
loop keeps improving from one control period to the next), or after ``max_iter``
iterations. If the QP cannot meet the velocity bounds within the linearisation, the
thrust-bounds-only QP is used for that iteration (counted in ``SQPResult.relaxed``). A
start whose rollout diverges (RK4 at extreme rates) restarts from zero thrust; if that
diverges too the status is "rollout_diverged" (the NMPC then falls back).

Gauss-Newton drops the curvature of the dynamics, so convergence is linear rather than
quadratic: 2-5 iterations warm-started in tracking, up to the budget on the large-residual
steps of an avoidance manoeuvre or a far-off start (figures in ``controllers.nmpc``).

Solver code only: it knows nothing of vessels, references or MuJoCo.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass
class SQPResult:
    U: np.ndarray          # (Np, 4) inputs
    X: np.ndarray          # (Np + 1, 6) predicted states, X[0] = x0
    iterations: int
    success: bool
    status: str
    relaxed: int           # iterations whose QP dropped the velocity bounds


class GaussNewtonSQP:
    """Build once for (F, Np, weights, bounds); ``solve(x0, ref, U0)`` per control step."""

    def __init__(self, F, horizon: int, q_stage, r_diag, u_min, u_max, nu_max,
                 max_iter: int = 20, tol: float = 1e-4, viol_tol: float = 1e-3) -> None:
        import casadi as ca

        N = int(horizon)
        self.N = N
        nU = 4 * N
        q_stage = np.asarray(q_stage, dtype=float).reshape(N, 3)
        w_eta = ca.DM(q_stage.ravel())
        rU = ca.DM(np.tile(np.asarray(r_diag, dtype=float), N))
        self.u_min = np.tile(np.asarray(u_min, float), N)
        self.u_max = np.tile(np.asarray(u_max, float), N)
        self.nu_max = np.tile(np.asarray(nu_max, float), N)
        num = ca.DM(self.nu_max)

        # stage function (SX, expanded): next state and its Jacobians A = dF/dx, B = dF/du
        xs_ = ca.SX.sym("x", 6)
        us_ = ca.SX.sym("u", 4)
        xn = F(xs_, us_)
        stage = ca.Function("gn_stage", [xs_, us_],
                            [xn, ca.densify(ca.jacobian(xn, xs_)), ca.densify(ca.jacobian(xn, us_))]
                            ).expand()
        roll = ca.Function("gn_roll_stage", [xs_, us_], [xn]).expand()

        def rollout(x0, U, with_jac):
            """MX graph: states x_1..x_Np and, with_jac, condensed d(eta)/dU and d(nu)/dU."""
            xs, Ge, Gn = [], [], []
            x = x0
            G = None  # d x_i / d U[0:4i], 6 x 4i
            for i in range(N):
                ui = U[4 * i: 4 * i + 4]
                if with_jac:
                    x, A, B = stage(x, ui)
                    G = B if G is None else ca.horzcat(ca.mtimes(A, G), B)
                    Gf = ca.horzcat(G, ca.MX.zeros(6, nU - 4 * (i + 1)))
                    Ge.append(Gf[0:3, :])
                    Gn.append(Gf[3:6, :])
                else:
                    x = roll(x, ui)
                xs.append(x)
            return xs, (ca.vertcat(*Ge) if with_jac else None), (ca.vertcat(*Gn) if with_jac else None)

        def terms(xs, U, ref):
            eta = ca.vertcat(*[xi[0:3] for xi in xs])
            nu = ca.vertcat(*[xi[3:6] for xi in xs])
            e = eta - ref
            cost = ca.dot(w_eta * e, e) + ca.dot(rU * U, U)
            viol = ca.sum1(ca.fmax(ca.fabs(nu) - num, 0))
            return e, nu, cost, viol

        # every function takes U and P = [x0; ref] and returns one vector: one conversion each
        Um, Pm = ca.MX.sym("U", nU), ca.MX.sym("P", 6 + 3 * N)
        X0m, Rm = Pm[0:6], Pm[6:]
        xs, _, _ = rollout(X0m, Um, False)
        _, _, cm_, vm_ = terms(xs, Um, Rm)
        self._merit = ca.Function("gn_merit", [Um, Pm], [ca.vertcat(cm_, vm_)])
        self._states = ca.Function("gn_states", [Um, Pm], [ca.vertcat(*xs)])

        # the QP step inside one MX function, so no matrix crosses into Python
        opts = {"error_on_fail": False}
        hsp = ca.Sparsity.dense(nU, nU)
        qp = ca.conic("gn_qp", "daqp", {"h": hsp, "a": ca.Sparsity.dense(3 * N, nU)}, opts)
        qp_box = ca.conic("gn_qp_box", "daqp", {"h": hsp}, opts)
        X0, UU, RR = X0m, Um, Rm
        xs, Je, Jn = rollout(X0, UU, True)
        e, num_, cm, vm = terms(xs, UU, RR)
        WJe = ca.mtimes(ca.diag(w_eta), Je)
        Hm = 2 * ca.mtimes(Je.T, WJe) + 2 * ca.diag(rU)
        gm = 2 * ca.mtimes(WJe.T, e) + 2 * rU * UU
        Jm = Jn
        lbx, ubx = ca.DM(self.u_min) - UU, ca.DM(self.u_max) - UU
        s1 = qp(h=Hm, g=gm, a=Jm, lba=-num - num_, uba=num - num_, lbx=lbx, ubx=ubx)
        d1 = s1["x"]
        # how far the step leaves the linearised velocity bounds (> 0: the QP failed)
        lin_nu = num_ + ca.mtimes(Jm, d1)
        miss = ca.mmax(ca.fmax(ca.fabs(lin_nu) - num, 0))
        box_miss = ca.mmax(ca.fmax(lbx - d1, 0) + ca.fmax(d1 - ubx, 0))
        self._step = ca.Function("gn_step", [UU, Pm],
                                 [ca.vertcat(d1, ca.mmax(ca.fabs(s1["lam_a"])), ca.dot(gm, d1), cm, vm,
                                             ca.fmax(miss, box_miss))])
        s2 = qp_box(h=Hm, g=gm, lbx=lbx, ubx=ubx)
        self._step_box = ca.Function("gn_step_box", [UU, Pm],
                                     [ca.vertcat(s2["x"], ca.dot(gm, s2["x"]), cm, vm)])
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        # zero-copy evaluation (casadi FunctionBuffer): the functions read U and P from
        # these numpy arrays and write into theirs; a call costs ~1 us instead of ~40 us
        self._U = np.zeros(nU)
        self._P = np.zeros(6 + 3 * N)
        self._out_step = np.zeros(nU + 5)
        self._out_box = np.zeros(nU + 3)
        self._out_merit = np.zeros(2)
        self._out_states = np.zeros(6 * N)
        self._keep = []   # the buffers must outlive their use

        def bind(fun, out):
            buf, ev = fun.buffer()
            buf.set_arg(0, memoryview(self._U))
            buf.set_arg(1, memoryview(self._P))
            buf.set_res(0, memoryview(out))
            self._keep.append(buf)
            return ev

        self._ev_step = bind(self._step, self._out_step)
        self._ev_box = bind(self._step_box, self._out_box)
        self._ev_merit = bind(self._merit, self._out_merit)
        self._ev_states = bind(self._states, self._out_states)
        self.viol_tol = float(viol_tol)

    def solve(self, x0: np.ndarray, ref: np.ndarray, U0: np.ndarray) -> SQPResult:
        """ref: (Np, 3) eta_d(k+1..k+Np), heading already unwrapped; U0: (Np, 4) start."""
        x0 = np.asarray(x0, dtype=float)
        nU = 4 * self.N
        self._P[:6] = x0
        self._P[6:] = np.asarray(ref, dtype=float).ravel()
        U = np.clip(np.asarray(U0, dtype=float).ravel(), self.u_min, self.u_max)
        self._U[:] = U
        self._ev_merit()
        if not self._usable(*self._out_merit):
            # the start's rollout diverges (RK4 at extreme rates): restart from zero thrust
            U = np.zeros(nU)
            self._U[:] = U
            self._ev_merit()
            if not self._usable(*self._out_merit):
                return self._result(x0, U, 0, False, "rollout_diverged", 0)
        mu = 10.0
        relaxed = 0
        status, success = "max_iter", False
        it = 0
        for it in range(1, self.max_iter + 1):
            self._U[:] = U
            self._ev_step()
            out = self._out_step
            d = out[:nU].copy()
            lam, gd, c0, v0, miss = out[nU], out[nU + 1], out[nU + 2], out[nU + 3], out[nU + 4]
            if not (miss <= 1e-6 and np.isfinite(d).all()):
                # the velocity bounds cannot be met within the linearisation: box-only QP
                relaxed += 1
                self._ev_box()
                out = self._out_box
                d = out[:nU].copy()
                gd, c0, v0 = out[nU], out[nU + 1], out[nU + 2]
                lam = 0.0
                if not np.isfinite(d).all():
                    status = "qp_failed"
                    break
            step = float(np.max(np.abs(d)))
            mu = max(mu, 1.1 * lam)
            phi0 = c0 + mu * v0
            dphi = min(gd - mu * v0, 0.0)
            v_ok = max(v0, self.viol_tol)
            alpha, accepted = 1.0, False
            for _ in range(12):
                Ut = np.clip(U + alpha * d, self.u_min, self.u_max)
                self._U[:] = Ut
                self._ev_merit()
                c1, v1 = self._out_merit
                if self._usable(c1, v1):
                    armijo = c1 + mu * v1 <= phi0 + 1e-4 * alpha * dphi + 1e-12 * (1 + abs(phi0))
                    # filter-type acceptance: less cost and a violation of the velocity
                    # bounds no larger than before (or below viol_tol); avoids the step
                    # halving the merit function forces when the QP lands on a linearised
                    # bound that the nonlinear rollout then overshoots slightly
                    filt = c1 <= c0 + 1e-4 * alpha * dphi and v1 <= v_ok
                    if armijo or filt or step <= self.tol:
                        accepted = True
                        break
                alpha *= 0.5
            if not accepted:
                status = "line_search_failed"
                break
            U = Ut
            # converged when the step just taken was below tol; the small last step is still
            # applied, so a warm-started loop keeps improving from one period to the next
            if step <= self.tol:
                status, success = "converged", True
                break
        return self._result(x0, U, it, success, status, relaxed)

    @staticmethod
    def _usable(c: float, v: float) -> bool:
        """A rollout whose cost is finite and not astronomically large (RK4 blow-up)."""
        return bool(np.isfinite(c) and np.isfinite(v) and c < 1e12 and v < 1e6)

    def _result(self, x0, U, it, success, status, relaxed) -> SQPResult:
        self._U[:] = U
        self._ev_states()
        Xs = np.vstack([x0[None, :], self._out_states.reshape(self.N, 6)])
        return SQPResult(U.reshape(self.N, 4), Xs, it, success, status, relaxed)
