"""The paper's KPIs, eq. (33)-(37), per vessel after the warm-up, plus safety figures.

Samples are taken at every control instant k (t_k = k * control_period) with t_k >= warm-up.
Definitions (the paper's p~, p_d, p_hat; our choices where it is silent):

* guidance RMSE (33): sqrt(mean_k ||p_d(k+1|k) - p~(k+1|k)||^2): the local planner's
  reference against the global planner's, one step ahead (at i = 0 both equal the
  measured position by eq. (9), so i = 1 is the first informative row);
* control RMSE (34): sqrt(mean_k ||p_hat(k+1) - p_d(k+1|k)||^2): where the vessel is one
  control period later against where the reference told it to be;
* heading RMSE (35): sqrt(mean_k wrap(psi_hat(k+1) - psi_d(k+1|k))^2);
* thrust effort (36): sqrt(sum_k ||u(k)||^2), N;
* thrust change (37): sqrt(sum_{k<N} ||u(k+1) - u(k)||^2), N.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclasses.dataclass
class VesselTrace:
    """Per control step k of one vessel: time, pose, thrust, references one step ahead."""

    t: list = dataclasses.field(default_factory=list)
    eta: list = dataclasses.field(default_factory=list)         # measured pose at t_k (NED)
    u: list = dataclasses.field(default_factory=list)           # thrust applied from t_k (N)
    ref_next: list = dataclasses.field(default_factory=list)    # p_d(k+1|k), psi_d(k+1|k)
    glob_next: list = dataclasses.field(default_factory=list)   # p~(k+1|k)

    def add(self, t, eta, u, ref_next, glob_next):
        self.t.append(float(t))
        self.eta.append(np.asarray(eta, dtype=float).copy())
        self.u.append(np.asarray(u, dtype=float).copy())
        self.ref_next.append(np.asarray(ref_next, dtype=float).copy())
        self.glob_next.append(np.asarray(glob_next, dtype=float).copy())


def vessel_kpis(tr: VesselTrace, warmup: float) -> dict[str, float]:
    t = np.asarray(tr.t)
    if len(t) < 3:
        return {k: float("nan") for k in ("guidance_rmse", "control_rmse", "heading_rmse",
                                           "thrust_effort", "thrust_change")}
    eta = np.asarray(tr.eta)
    u = np.asarray(tr.u)
    ref = np.asarray(tr.ref_next)
    glob = np.asarray(tr.glob_next)
    sel = np.nonzero(t >= warmup - 1e-9)[0]
    sel_pairs = sel[sel + 1 < len(t)]       # samples whose next pose exists
    g = ref[sel_pairs, :2] - glob[sel_pairs, :2]
    c = eta[sel_pairs + 1, :2] - ref[sel_pairs, :2]
    h = wrap(eta[sel_pairs + 1, 2] - ref[sel_pairs, 2])
    us = u[sel]
    du = np.diff(us, axis=0)
    return {
        "guidance_rmse": float(np.sqrt(np.mean(np.sum(g ** 2, axis=1)))) if len(g) else float("nan"),
        "control_rmse": float(np.sqrt(np.mean(np.sum(c ** 2, axis=1)))) if len(c) else float("nan"),
        "heading_rmse": float(np.sqrt(np.mean(h ** 2))) if len(h) else float("nan"),
        "thrust_effort": float(np.sqrt(np.sum(us ** 2))),
        "thrust_change": float(np.sqrt(np.sum(du ** 2))),
    }


def solver_stats(times_s: list[float], failures: int, fallbacks: int) -> dict[str, float]:
    arr = np.asarray(times_s, dtype=float) * 1e3
    return {"median_ms": float(np.median(arr)) if arr.size else 0.0,
            "p99_ms": float(np.percentile(arr, 99)) if arr.size else 0.0,
            "max_ms": float(arr.max()) if arr.size else 0.0,
            "total_ms": float(arr.sum()),          # wall time, like the other *_ms: not a result
            "calls": int(arr.size), "failures": int(failures), "fallbacks": int(fallbacks)}


KPI_NAMES = ("guidance_rmse", "control_rmse", "heading_rmse", "thrust_effort", "thrust_change")
