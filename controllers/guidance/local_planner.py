"""MILP local planner, eq. (8)-(13) of method.md 2b, solved with HiGHS (highspy).

Decision: the planned positions p(k+i), i = 1..Np (p(k) = measured position, eq. 9).

Formulation (all polygons use unit normals n_m = [cos th_m, sin th_m], th_m = 2 pi m / K):

* Objective (8): sum_i w_i ||p~(k+i) - p(k+i)||, the norm linearised as a polygon norm
  ``objective_norm``: "l1" (|dx| + |dy|), "inf" (max(|dx|, |dy|)) or "octagon" (default,
  max_m n_m . d over 8 directions; within 8 % of the Euclidean norm). One epigraph
  variable e_i >= n_m . (p~_i - p_i) per step.
* Speed upper bound (11): n_m . (p_i - p_{i-1}) <= v_max ts cos(pi / K_v) for K_v =
  ``speed_sides`` directions: a polygon *inscribed* in the circle of radius v_max ts, so the
  true speed never exceeds v_max (the price: down to cos(pi/K_v) v_max between vertices,
  0.98 v_max for the default 16). Convex, no binaries.
* Speed lower bound (11): non-convex; with ``v_min`` > 0 it is a big-M disjunction over
  ``speed_lower_sides`` directions, n_m . (p_i - p_{i-1}) >= v_min ts - M (1 - c_im),
  sum_m c_im >= 1, M = (v_min + v_max) ts, which guarantees ||p_i - p_{i-1}|| >= v_min ts.
  Default v_min = 0 (relaxed): an open route ends in a stop, a follower must be able to
  wait for its leader, and the binaries cost time; the paper gives no value.
* Separation (10): for every other vessel j (its shared prediction at the same time index
  k+i) and every static point mass q (obstacles, canal walls), a big-M disjunction over
  K_s = ``separation_sides`` directions n_m . (p_i - q) >= d_safe - M_m (1 - b_m),
  sum_m b_m >= 1. Satisfying one half-plane implies ||p_i - q|| >= n_m . (p_i - q) >= d_safe,
  so the true Euclidean distance >= d_safe is *guaranteed* at every sample time (the
  excluded region is the polygon circumscribing the d_safe circle; conservative by at most
  1/cos(pi/K_s) = 8 % for the default 8 directions). Between samples the straight segment
  may cut a corner of the circle by at most (v_max ts)^2 / (8 d_safe) (~2 cm for the
  defaults); add it to d_safe if needed. The constraint at i = 0 is not imposed (the
  measured position is data).
* Speed by formulation: the reachable set of p_i is the disc D_i of radius R_i = i v_max ts
  around p(k) (it contains the inscribed speed polygons). For each (i, point, direction):
  max over D_i of n_m . (p - q) = n_m . (p0 - q) + R_i, min = n_m . (p0 - q) - R_i.
  - a pair (i, q) for which some direction holds over the whole disc is dropped (no
    binaries: it cannot conflict);
  - a direction that cannot hold anywhere in D_i is dropped (its binary is fixed to 0);
  - a pair with no possible direction left makes the problem infeasible without calling
    the solver;
  - big-M per row is the tight M_m = d_safe - min_{D_i} n_m . (p - q) (> 0);
  - variable bounds are the box around D_i.
  Warm start: the shifted previous plan and the global reference rolled out under the speed
  limit are checked for feasibility in numpy; the best feasible one (with its binaries) is
  passed to HiGHS (setSolution). A time limit returns the best feasible plan found.
* Heading (12): psi_d(k+i) = atan2(dy, dx) of consecutive planned positions, i >= 1;
  when the step is shorter than ``heading_min_step`` the previous heading is held (seeded
  by the global reference heading psi~(k)); psi_d(k) = psi_d(k+1); the sequence is unwrapped.

Failure never raises. Without an incumbent (infeasible, time limit, solver error) the
``fallback`` setting decides: "previous_slow" (default: the previous plan shifted one step,
re-anchored at the measured position, its steps scaled by ``fallback_speed_factor``; "hold"
when there is no previous plan), "hold" (stay at the measured position) or "global_clipped"
(the global reference rolled out under the speed limit, ignoring obstacles). The Diagnostics
report status, fallback name and failed = True.

``points_from_polyline`` / ``points_from_polygon`` turn canal walls and large objects into
point masses at a spacing (default 1.0 m). With spacing s and safety distance d the
clearance kept from the wall between two points is sqrt(d^2 - (s/2)^2); s <= d keeps at
least 0.87 d. Polygons are represented by their boundary (the vessel cannot reach the interior
without crossing it at a sample time if s <= 2 v_max ts... keep s <= d).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from controllers.guidance._util import check_choice, coerce_float, coerce_int, unwrap_near
from controllers.protocol import Diagnostics

try:  # highspy is a hard dependency of the project; import lazily-safe anyway
    import highspy
except Exception:  # pragma: no cover
    highspy = None


@dataclasses.dataclass(frozen=True)
class LocalPlannerSettings:
    """Settings of the MILP local planner."""

    d_safe_vessel: float = 1.5
    """Safety distance to other vessels' predicted positions, m (> 0)."""
    d_safe_obstacle: float = 1.5
    """Safety distance to static point masses (obstacles, walls), m (> 0)."""
    v_max: float = 1.5
    """Upper speed bound of eq. (11), m/s (> 0)."""
    v_min: float = 0.0
    """Lower speed bound of eq. (11), m/s in [0, v_max); 0 = relaxed (no binaries)."""
    objective_norm: str = "octagon"
    """Linearised norm of eq. (8): "l1", "inf" or "octagon"."""
    separation_sides: int = 8
    """Directions of the separation disjunction (polygon circumscribing d_safe), in [4, 32]."""
    speed_sides: int = 16
    """Sides of the speed polygon inscribed in the v_max circle, in [4, 64]."""
    speed_lower_sides: int = 8
    """Directions of the v_min disjunction, in [4, 32] (used only when v_min > 0)."""
    time_limit: float = 0.15
    """HiGHS time limit, s (> 0); the best feasible plan found is returned."""
    mip_rel_gap: float = 0.01
    """Relative MIP gap at which HiGHS stops, in [0, 1)."""
    mip_abs_gap: float = 0.05
    """Absolute MIP gap at which HiGHS stops, m of summed tracking error (>= 0)."""
    warm_start: bool = True
    """Pass the best feasible of (shifted previous plan, clipped global reference) to HiGHS."""
    heading_min_step: float = 0.02
    """Planned steps shorter than this hold the previous heading, m (>= 0)."""
    fallback: str = "previous_slow"
    """Without a feasible plan: "previous_slow", "hold" or "global_clipped"."""
    fallback_speed_factor: float = 0.5
    """"previous_slow": scale of the previous plan's steps, in [0, 1]."""
    threads: int = 1
    """HiGHS threads, in [1, 64]."""
    terminal_weight: float = 1.0
    """Weight of the last step's tracking error relative to the others (>= 0)."""
    max_deviation: float = 4.0
    """Corridor: |p(k+i) - p~(k+i)| <= this per axis (inf-norm), m (> 0); widened per step
    to keep the measured position's reach nonempty. Bounds the reachable set for pruning."""

    def __post_init__(self) -> None:
        coerce_float(self, "d_safe_vessel", 0.0, None, lo_open=True)
        coerce_float(self, "d_safe_obstacle", 0.0, None, lo_open=True)
        coerce_float(self, "v_max", 0.0, None, lo_open=True)
        coerce_float(self, "v_min", 0.0, self.v_max, hi_open=True)
        check_choice(self, "objective_norm", ("l1", "inf", "octagon"))
        coerce_int(self, "separation_sides", 4, 32)
        coerce_int(self, "speed_sides", 4, 64)
        coerce_int(self, "speed_lower_sides", 4, 32)
        coerce_float(self, "time_limit", 0.0, None, lo_open=True)
        coerce_float(self, "mip_rel_gap", 0.0, 1.0, hi_open=True)
        coerce_float(self, "mip_abs_gap", 0.0)
        if not isinstance(self.warm_start, (bool, np.bool_)):
            raise ValueError(f"LocalPlannerSettings.warm_start = {self.warm_start!r}: must be true or false")
        coerce_float(self, "heading_min_step", 0.0)
        check_choice(self, "fallback", ("previous_slow", "hold", "global_clipped"))
        coerce_float(self, "fallback_speed_factor", 0.0, 1.0)
        coerce_int(self, "threads", 1, 64)
        coerce_float(self, "terminal_weight", 0.0)
        coerce_float(self, "max_deviation", 0.0, None, lo_open=True)


@dataclasses.dataclass
class LocalPlan:
    """Output of the local planner."""

    positions: np.ndarray
    """Planned positions p(k+i), i = 0..Np, (Np+1, 2), m; row 0 = measured position."""
    eta_d: np.ndarray
    """Reference eta_d(k+i) = [x_d, y_d, psi_d] of eq. (13), (Np+1, 3)."""
    diagnostics: Diagnostics
    """status: "optimal", "time_limit" (best incumbent), "infeasible", "fallback:..." etc."""
    n_binaries: int = 0
    """Number of binary variables in the MILP after pruning."""
    n_pairs: int = 0
    """Number of (step, point) separation pairs kept after pruning."""


# --- point masses from shapes ------------------------------------------------------------------

def points_from_polyline(vertices, spacing: float = 1.0) -> np.ndarray:
    """Point masses along a polyline (a canal wall): every vertex plus points at most
    ``spacing`` m apart along each segment (evenly spread). Returns (P, 2)."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if spacing <= 0:
        raise ValueError(f"spacing = {spacing!r}: must be > 0")
    if len(v) == 1:
        return v.copy()
    out = [v[:1]]
    for a, b in zip(v[:-1], v[1:]):
        L = float(np.linalg.norm(b - a))
        n = max(int(math.ceil(L / spacing - 1e-9)), 1)
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a + f * (b - a))
    return np.vstack(out)


def points_from_polygon(vertices, spacing: float = 1.0) -> np.ndarray:
    """Point masses on the boundary of a closed polygon (a large object), spacing as above."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(v) >= 2 and np.linalg.norm(v[0] - v[-1]) > 1e-9:
        v = np.vstack([v, v[:1]])
    return points_from_polyline(v, spacing)[:-1] if len(v) > 2 else v.copy()


def point_masses(walls=(), obstacles=(), points=(), spacing: float = 1.0) -> np.ndarray:
    """All static point masses: walls (polylines), obstacles (polygons), extra single points."""
    parts = [points_from_polyline(w, spacing) for w in walls]
    parts += [points_from_polygon(o, spacing) for o in obstacles]
    if len(points):
        parts.append(np.asarray(points, dtype=float).reshape(-1, 2))
    return np.vstack(parts) if parts else np.zeros((0, 2))


def _dirs(k: int, offset: float = 0.0) -> np.ndarray:
    th = offset + 2 * np.pi * np.arange(k) / k
    return np.column_stack([np.cos(th), np.sin(th)])


def _norm_dirs(name: str) -> np.ndarray:
    if name == "l1":
        return np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])
    if name == "inf":
        return np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    return _dirs(8)


def headings_from_positions(pos: np.ndarray, psi_seed: float, min_step: float) -> np.ndarray:
    """Eq. (12) with the tiny-step hold; psi(0) = psi(1); unwrapped near psi_seed."""
    n = len(pos)
    psi = np.empty(n)
    prev = psi_seed
    d = np.diff(pos, axis=0)
    for i in range(1, n):
        if math.hypot(d[i - 1, 0], d[i - 1, 1]) > max(min_step, 1e-9):
            prev = math.atan2(d[i - 1, 1], d[i - 1, 0])
        psi[i] = prev
    psi[0] = psi[1] if n > 1 else psi_seed
    return unwrap_near(psi, psi_seed)


class LocalPlanner:
    """Collision-free local reference by the MILP of eq. (8)-(12) (module docstring)."""

    def __init__(self, settings: LocalPlannerSettings | None = None) -> None:
        self.settings = settings or LocalPlannerSettings()
        self._prev: np.ndarray | None = None
        self._h = None
        self.extra_options: dict = {}
        """Extra HiGHS options (name -> value), applied when the solver is created."""
        self.last_timing: dict = {}

    def reset(self) -> None:
        self._prev = None

    def _highs(self):
        if self._h is None:
            st = self.settings
            h = highspy.Highs()
            h.setOptionValue("output_flag", False)
            h.setOptionValue("log_to_console", False)
            h.setOptionValue("threads", st.threads)
            h.setOptionValue("mip_rel_gap", st.mip_rel_gap)
            h.setOptionValue("mip_abs_gap", st.mip_abs_gap)
            for k, v in self.extra_options.items():
                h.setOptionValue(k, v)
            self._h = h
        return self._h

    # --- public ---------------------------------------------------------------------------
    def plan(self, p0, global_ref: np.ndarray, ts: float, others=(), static_points=None) -> LocalPlan:
        """Plan p(k..k+Np).

        p0: measured position (2,) (or a pose; only x, y are used).
        global_ref: p~(k+i), i = 0..Np, (Np+1, 2 or 3) (psi column used to seed the heading).
        others: other vessels' predicted positions on this planner's time grid, each
            (Np+1, 2) (row i at t + i ts; shorter arrays hold their last row).
        static_points: (P, 2) point masses (obstacles, walls).
        """
        t0 = time.perf_counter()
        st = self.settings
        ref = np.asarray(global_ref, dtype=float)
        N = len(ref) - 1
        p0 = np.asarray(p0, dtype=float)[:2]
        psi_seed = float(ref[0, 2]) if ref.shape[1] > 2 else 0.0
        if N < 1:
            pos = p0[None, :].copy()
            return self._finish(pos, psi_seed, Diagnostics(status="empty_horizon"), t0, 0, 0)
        try:
            pos, diag, nb, npairs = self._solve(p0, ref[:, :2], ts, others, static_points)
        except Exception as exc:  # never raise to the caller
            pos, diag, nb, npairs = None, Diagnostics(status=f"error: {exc!r}", failed=True), 0, 0
        if pos is None:
            pos, name = self._fallback(p0, ref[:, :2], ts)
            diag.fallback = name
            diag.failed = True
        return self._finish(pos, psi_seed, diag, t0, nb, npairs)

    # --- internals ------------------------------------------------------------------------------
    def _finish(self, pos, psi_seed, diag, t0, nb, npairs) -> LocalPlan:
        psi = headings_from_positions(pos, psi_seed, self.settings.heading_min_step)
        self._prev = pos.copy()
        diag.solve_time_s = time.perf_counter() - t0
        return LocalPlan(pos, np.column_stack([pos, psi]), diag, nb, npairs)

    def _clipped_rollout(self, p0, ref, ts, step_max):
        out = np.empty((len(ref), 2))
        out[0] = p0
        for i in range(1, len(ref)):
            d = ref[i] - out[i - 1]
            n = math.hypot(d[0], d[1])
            out[i] = out[i - 1] + (d if n <= step_max else d * (step_max / n))
        return out

    def _fallback(self, p0, ref, ts):
        st = self.settings
        N = len(ref) - 1
        name = st.fallback
        if name == "previous_slow" and self._prev is not None and len(self._prev) >= 2:
            prev = self._prev
            steps = np.diff(prev, axis=0)[1:]
            if len(steps) == 0:
                steps = np.zeros((1, 2))
            steps = np.vstack([steps, np.repeat(steps[-1:], max(N - len(steps), 0), axis=0)])[:N]
            pos = np.vstack([p0, p0 + np.cumsum(steps * st.fallback_speed_factor, axis=0)])
            return pos, "previous_slow"
        if name == "global_clipped":
            return self._clipped_rollout(p0, ref, ts, st.v_max * ts), "global_clipped"
        return np.tile(p0, (N + 1, 1)), "hold"

    def _boxes(self, p0, ref, ts):
        """Reach of p_i: disc(p0, R_i) intersected with the corridor box around p~_i."""
        st = self.settings
        N = len(ref) - 1
        R = st.v_max * ts * np.arange(N + 1)
        gap = np.max(np.abs(ref - p0), axis=1) - R
        dev = st.max_deviation + np.maximum(gap, 0.0)
        lo = np.maximum(p0 - R[:, None], ref - dev[:, None])
        hi = np.minimum(p0 + R[:, None], ref + dev[:, None])
        lo[0] = hi[0] = p0
        return R, lo, hi

    def _pairs(self, p0, R, lo, hi, others, static_points):
        """Candidate separation pairs (i, q, d) before the direction pruning."""
        st = self.settings
        N = len(R) - 1
        items_i, items_q, items_d = [], [], []
        if static_points is not None and len(static_points):
            P = np.asarray(static_points, dtype=float).reshape(-1, 2)
            ii = np.repeat(np.arange(1, N + 1), len(P))
            qq = np.tile(P, (N, 1))
            items_i.append(ii); items_q.append(qq); items_d.append(np.full(len(ii), st.d_safe_obstacle))
        for o in others:
            o = np.asarray(o, dtype=float).reshape(-1, 2)
            if len(o) == 0:
                continue
            idx = np.minimum(np.arange(1, N + 1), len(o) - 1)
            items_i.append(np.arange(1, N + 1)); items_q.append(o[idx])
            items_d.append(np.full(N, st.d_safe_vessel))
        if not items_i:
            return np.zeros(0, int), np.zeros((0, 2)), np.zeros(0)
        ii = np.concatenate(items_i); qq = np.vstack(items_q); dd = np.concatenate(items_d)
        # radial prune: farther than d/cos(pi/K) from the reach -> some direction always holds
        lim = dd / math.cos(math.pi / st.separation_sides) + 1e-9
        dist_disc = np.linalg.norm(p0 - qq, axis=1) - R[ii]
        dist_box = np.linalg.norm(np.maximum(np.maximum(lo[ii] - qq, qq - hi[ii]), 0.0), axis=1)
        keep = (dist_disc < lim) & (dist_box < lim)
        return ii[keep], qq[keep], dd[keep]

    def _solve(self, p0, ref, ts, others, static_points):
        st = self.settings
        N = len(ref) - 1
        R, blo, bhi = self._boxes(p0, ref, ts)
        ii, qq, dd = self._pairs(p0, R, blo, bhi, others, static_points)
        S = _dirs(st.separation_sides)
        # per pair and direction: range of n . (p - q) over the reach of p_i
        nq = qq @ S.T
        Ri = R[ii][:, None]
        np0 = (p0 @ S.T)[None, :]
        box_max = np.maximum(S[:, 0] * blo[ii, :1], S[:, 0] * bhi[ii, :1]) + \
            np.maximum(S[:, 1] * blo[ii, 1:], S[:, 1] * bhi[ii, 1:])
        box_min = np.minimum(S[:, 0] * blo[ii, :1], S[:, 0] * bhi[ii, :1]) + \
            np.minimum(S[:, 1] * blo[ii, 1:], S[:, 1] * bhi[ii, 1:])
        gmax = np.minimum(np0 + Ri, box_max) - nq
        gmin = np.maximum(np0 - Ri, box_min) - nq
        always = (gmin >= dd[:, None] - 1e-9).any(axis=1)
        ii, qq, dd, gmax, gmin = ii[~always], qq[~always], dd[~always], gmax[~always], gmin[~always]
        possible = gmax >= dd[:, None] + 1e-9
        if possible.size and not possible.any(axis=1).all():
            return None, Diagnostics(status="infeasible (separation unreachable)", failed=True), 0, int(len(ii))
        bigM = dd[:, None] - gmin  # > 0 where not always satisfied

        # --- columns ---------------------------------------------------------------------------
        nx = 2 * N
        col_lo = blo[1:].ravel().copy(); col_hi = bhi[1:].ravel().copy()
        e0 = nx
        ncols = nx + N
        pair_cols = []
        nb = 0
        for k in range(len(ii)):
            ms = np.nonzero(possible[k])[0]
            pair_cols.append((ncols + nb, ms))
            nb += len(ms)
        lowc0 = ncols + nb
        use_vmin = st.v_min > 0
        Kl = st.speed_lower_sides if use_vmin else 0
        nb_low = N * Kl
        ntot = ncols + nb + nb_low
        cost = np.zeros(ntot)
        w = np.ones(N); w[-1] = st.terminal_weight
        cost[e0:e0 + N] = w
        lo = np.concatenate([col_lo, np.zeros(N), np.zeros(nb + nb_low)])
        hi = np.concatenate([col_hi, np.full(N, np.inf), np.ones(nb + nb_low)])
        integ = np.zeros(ntot, dtype=np.int32)
        integ[ncols:] = 1

        rows_idx, rows_val, rlo, rhi = [], [], [], []

        def add(idx, val, l, u):
            rows_idx.append(idx); rows_val.append(val); rlo.append(l); rhi.append(u)

        # objective epigraph: e_i - n.(p~_i - p_i) >= 0  ->  e_i + n.p_i >= n.p~_i
        ND = _norm_dirs(st.objective_norm)
        for i in range(1, N + 1):
            cx, cy, ce = 2 * (i - 1), 2 * (i - 1) + 1, e0 + i - 1
            rhs = ND @ ref[i]
            for m in range(len(ND)):
                add([cx, cy, ce], [ND[m, 0], ND[m, 1], 1.0], rhs[m], np.inf)
        # speed upper bound (inscribed polygon)
        V = _dirs(st.speed_sides)
        vcap = st.v_max * ts * math.cos(math.pi / st.speed_sides)
        for i in range(1, N + 1):
            cx, cy = 2 * (i - 1), 2 * (i - 1) + 1
            for m in range(len(V)):
                if i == 1:
                    add([cx, cy], [V[m, 0], V[m, 1]], -np.inf, vcap + V[m] @ p0)
                else:
                    add([cx, cy, cx - 2, cy - 2], [V[m, 0], V[m, 1], -V[m, 0], -V[m, 1]], -np.inf, vcap)
        # speed lower bound (disjunction)
        if use_vmin:
            Lq = _dirs(Kl, math.pi / Kl)
            Mv = (st.v_min + st.v_max) * ts
            for i in range(1, N + 1):
                cx, cy = 2 * (i - 1), 2 * (i - 1) + 1
                cb = [lowc0 + (i - 1) * Kl + m for m in range(Kl)]
                for m in range(Kl):
                    # n.(p_i - p_{i-1}) - M c >= v_min ts - M
                    if i == 1:
                        add([cx, cy, cb[m]], [Lq[m, 0], Lq[m, 1], -Mv], st.v_min * ts - Mv + Lq[m] @ p0, np.inf)
                    else:
                        add([cx, cy, cx - 2, cy - 2, cb[m]], [Lq[m, 0], Lq[m, 1], -Lq[m, 0], -Lq[m, 1], -Mv],
                            st.v_min * ts - Mv, np.inf)
                add(cb, [1.0] * Kl, 1.0, np.inf)
        # separation disjunctions: n.p_i - M b >= d + n.q - M
        for k, (c0, ms) in enumerate(pair_cols):
            i = int(ii[k])
            cx, cy = 2 * (i - 1), 2 * (i - 1) + 1
            for j, m in enumerate(ms):
                M = float(bigM[k, m])
                add([cx, cy, c0 + j], [S[m, 0], S[m, 1], -M], dd[k] + S[m] @ qq[k] - M, np.inf)
            add([c0 + j for j in range(len(ms))], [1.0] * len(ms), 1.0, np.inf)

        # --- CSR ----------------------------------------------------------------------------------
        starts = np.zeros(len(rows_idx) + 1, dtype=np.int32)
        starts[1:] = np.cumsum([len(r) for r in rows_idx])
        a_index = np.fromiter((c for r in rows_idx for c in r), np.int32, int(starts[-1]))
        a_value = np.fromiter((v for r in rows_val for v in r), float, int(starts[-1]))
        h = self._highs()
        h.clearModel()
        h.setOptionValue("time_limit", float(st.time_limit))
        inf = highspy.kHighsInf
        rlo_a = np.array(rlo, dtype=float); rhi_a = np.array(rhi, dtype=float)
        rlo_a[~np.isfinite(rlo_a)] = -inf; rhi_a[~np.isfinite(rhi_a)] = inf
        hi[~np.isfinite(hi)] = inf
        nrows = len(rows_idx)
        status = h.passModel(ntot, nrows, int(starts[-1]), 2, 1, 0.0, cost, lo, hi, rlo_a, rhi_a,
                             starts[:-1].copy(), a_index, a_value, integ)
        if status == highspy.HighsStatus.kError:
            return None, Diagnostics(status="error: passModel", failed=True), nb, len(ii)

        # --- warm start ---------------------------------------------------------------------------
        if st.warm_start and nb + nb_low > 0:
            sol = self._warm_start(p0, ref, ts, ii, qq, dd, S, possible, pair_cols, ntot, ncols, lowc0, Kl, vcap, V)
            if sol is not None:
                h.setSolution(ntot, np.arange(ntot, dtype=np.int32), sol)

        t_run = time.perf_counter()
        h.run()
        self.last_timing = {"run_s": time.perf_counter() - t_run}
        ms = h.getModelStatus()
        info = h.getInfo()
        ms_str = h.modelStatusToString(ms)
        iters = int(max(info.simplex_iteration_count, 0))
        feasible = info.primal_solution_status == 2
        if ms == highspy.HighsModelStatus.kOptimal and feasible:
            x = np.asarray(h.getSolution().col_value)
            status_s = "optimal"
        elif feasible and ms in (highspy.HighsModelStatus.kTimeLimit, highspy.HighsModelStatus.kInterrupt,
                                 highspy.HighsModelStatus.kSolutionLimit,
                                 highspy.HighsModelStatus.kIterationLimit):
            x = np.asarray(h.getSolution().col_value)
            status_s = "time_limit"
        else:
            return None, Diagnostics(status=ms_str.lower(), iterations=iters, failed=True), nb + nb_low, len(ii)
        pos = np.vstack([p0, x[:nx].reshape(N, 2)])
        return pos, Diagnostics(status=status_s, iterations=iters), nb + nb_low, len(ii)

    def _warm_start(self, p0, ref, ts, ii, qq, dd, S, possible, pair_cols, ntot, ncols, lowc0, Kl, vcap, V):
        st = self.settings
        N = len(ref) - 1
        cands = []
        if self._prev is not None and len(self._prev) == N + 1:
            prev = self._prev
            shifted = np.vstack([p0, prev[2:], prev[-1:] + (prev[-1:] - prev[-2:-1])])
            cands.append(shifted)
        cands.append(self._clipped_rollout(p0, ref, ts, vcap))
        _, blo, bhi = self._boxes(p0, ref, ts)
        ND = _norm_dirs(st.objective_norm)
        best, best_cost = None, np.inf
        for c in cands:
            steps = np.diff(c, axis=0)
            if np.max(steps @ V.T) > vcap + 1e-7:
                continue
            if np.any(c < blo - 1e-7) or np.any(c > bhi + 1e-7):
                continue
            if st.v_min > 0 and np.min(np.linalg.norm(steps, axis=1)) < st.v_min * ts + 1e-7:
                continue
            if len(ii):
                sep = (c[ii] - qq) @ S.T  # (npair, K)
                ok = (sep >= dd[:, None] + 1e-7) & possible
                if not ok.any(axis=1).all():
                    continue
            err = np.max((ref[1:] - c[1:]) @ ND.T, axis=1)
            w = np.ones(N); w[-1] = st.terminal_weight
            cost = float(w @ err)
            if cost < best_cost:
                best, best_cost = c, cost
        if best is None:
            return None
        x = np.zeros(ntot)
        x[:2 * N] = best[1:].ravel()
        x[2 * N:2 * N + N] = np.max((ref[1:] - best[1:]) @ ND.T, axis=1)
        if len(ii):
            sep = (best[ii] - qq) @ S.T
            for k, (c0, ms) in enumerate(pair_cols):
                vals = np.where(possible[k, ms], sep[k, ms], -np.inf)
                x[c0 + int(np.argmax(vals))] = 1.0
        if Kl:
            Lq = _dirs(Kl, math.pi / Kl)
            steps = np.diff(best, axis=0)
            for i in range(N):
                x[lowc0 + i * Kl + int(np.argmax(Lq @ steps[i]))] = 1.0
        return x
