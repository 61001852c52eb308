"""Thruster-fault accommodation: the wrench a controller asked for, re-allocated onto the
thrusters that still work.

Every controller here (and an outside one) plans with the design model's thrust map
tau = B u (eq. 32) and four working thrusters. When the vessel is told that a thruster
failed (``controllers.protocol.ThrusterStatus``: on a real vessel the motor driver's fault
flag or its RPM feedback; in the testbed the plant's fault, reported after the scenario's
``report_delay``), the agent keeps the controller as it is and changes only what reaches
the thrusters. With e_i the effectiveness of thruster i (0 dead or stuck, the reported gain,
1 working) and h_i the force a stuck thruster holds (0 otherwise), the command u' solves

    min_u'  || W^(1/2) (B (e o u' + h) - B u) ||^2 + eps ||u'||^2
    s.t.    u_min <= u' <= u_max,   u'_i = 0 where e_i = 0

a bounded least-squares problem in the working thrusters (scipy's BVLS). W = diag(1, 1, 4)
(1/N^2, 1/N^2, 1/(N m)^2) weighs yaw as the soft allocation does (moment arms of about
0.5 m); eps = 1e-10 only makes the answer unique where the working thrusters are more than
three. With one thruster out of four the remaining 3 x 3 map of eq. (32) is invertible
(a, b > 0), so every wrench inside the remaining thrusters' range is delivered exactly;
outside it the weighted error is the least possible. The residual (asked minus delivered
wrench) goes to the diagnostics.

The thrust the vessel then produces, e o u' + h, is what the agent's navigation filter is
told (``Navigator.commanded``), so the filter's prediction knows about the fault too.

With every thruster reported working, ``reallocate`` returns the controller's thrust
unchanged (bit for bit): a run without faults is not touched.

A controller may also be told (an optional ``thruster_status(status)`` method, see
``controllers.protocol.Controller``): it keeps returning thrust for the design model's map
of four working thrusters, and the agent still re-allocates it, but it can plan within what
the vessel can now produce. FL-MPC and PI do: their wrench box of eq. (30)
(``controllers.allocation.wrench_box``) is scaled per axis by ``reduced_box_scale``: the
largest scales lambda in [0, 1]^3 for which every corner of the scaled box is a wrench the
working thrusters produce within their limits (B (e o u' + h) = diag(lambda) c; two LPs:
the largest uniform scale t, then the largest sum with every axis >= t). With the default
yaw fraction 0.3 that is 1/3 on each axis with u1 or u2 dead, 2/3 with u3 or u4 dead, 0.77
with u4 at gain 0.3 (tests/test_fault_tolerance.py checks every corner and that 1 % more
is out of reach), so their predictions, which the other vessels plan around, are of a
vessel that can do what they say. With fewer than three working thrusters the map is
not of full rank, no box around zero is reachable, and the box is left as it is (the
least-squares re-allocation then does what it can).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog, lsq_linear

from controllers.fossen import FossenParams
from controllers.protocol import ThrusterStatus

WRENCH_WEIGHT = np.array([1.0, 1.0, 4.0])
"""W of the module docstring: surge, sway, yaw (1/N^2, 1/N^2, 1/(N m)^2)."""
EPS = 1e-10
"""Regulariser on the command, 1/N^2 (uniqueness only)."""


def healthy(status: ThrusterStatus | None) -> bool:
    """True when no thruster is reported failed (nothing to accommodate)."""
    return status is None or (bool(np.all(status.effectiveness == 1.0)) and not np.any(np.isfinite(status.held)))


def reallocate(params: FossenParams, u: np.ndarray, status: ThrusterStatus | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(command u' (4,) N, thrust then produced e o u' + h (4,) N, wrench residual (3,))
    for the controller's thrust ``u`` under ``status`` (module docstring)."""
    u = np.asarray(u, dtype=float).reshape(4)
    if healthy(status):
        return u, u, np.zeros(3)
    B = params.B
    e = np.asarray(status.effectiveness, dtype=float)
    h = np.nan_to_num(np.asarray(status.held, dtype=float), nan=0.0)
    target = B @ u - B @ h
    free = np.flatnonzero(e > 0.0)
    cmd = np.zeros(4)
    if free.size:
        sw = np.sqrt(WRENCH_WEIGHT)[:, None]
        A = np.vstack([sw * (B[:, free] * e[free]), np.sqrt(EPS) * np.eye(free.size)])
        b = np.concatenate([np.sqrt(WRENCH_WEIGHT) * target, np.zeros(free.size)])
        res = lsq_linear(A, b, bounds=(params.u_min[free], params.u_max[free]), method="bvls")
        cmd[free] = np.clip(res.x, params.u_min[free], params.u_max[free])
    produced = status.produced(cmd)
    return cmd, produced, B @ u - B @ produced


def reduced_box_scale(params: FossenParams, status: ThrusterStatus | None, hi: np.ndarray) -> np.ndarray:
    """Per axis (surge, sway, yaw) the scale lambda in [0, 1] of the wrench box [-hi, hi]
    (3,) whose every corner the working thrusters produce within their limits (module
    docstring): first the largest uniform scale t, then, keeping every axis at least t, the
    largest sum of the three. All ones when every thruster works, and when fewer than three
    work or no such box exists (box unchanged)."""
    ones = np.ones(3)
    if healthy(status):
        return ones
    B = params.B
    e = np.asarray(status.effectiveness, dtype=float)
    h = np.nan_to_num(np.asarray(status.held, dtype=float), nan=0.0)
    free = np.flatnonzero(e > 0.0)
    Be = B[:, free] * e[free]
    if free.size < 3 or np.linalg.matrix_rank(Be) < 3:
        return ones
    signs = np.array([[sx, sy, sn] for sx in (-1, 1) for sy in (-1, 1) for sn in (-1, 1)], dtype=float)
    nf, nc = free.size, len(signs)
    nv = 3 + nc * nf                                  # [lambda (3), u' of each corner]
    A_eq = np.zeros((3 * nc, nv))
    b_eq = np.tile(-(B @ h), nc)
    for j, sg in enumerate(signs):
        A_eq[3 * j:3 * j + 3, 0:3] = -np.diag(sg * np.asarray(hi, float))
        A_eq[3 * j:3 * j + 3, 3 + j * nf:3 + (j + 1) * nf] = Be
    ubox = [(params.u_min[i], params.u_max[i]) for i in free] * nc
    # stage 1: the uniform scale t (lambda_x = lambda_y = lambda_n = t)
    A1 = np.hstack([A_eq[:, :3].sum(axis=1, keepdims=True), A_eq[:, 3:]])
    c1 = np.zeros(nv - 2)
    c1[0] = -1.0
    r1 = linprog(c1, A_eq=A1, b_eq=b_eq, bounds=[(0.0, 1.0)] + ubox, method="highs")
    if r1.status != 0:
        return ones
    t = float(r1.x[0]) * (1.0 - 1e-9)
    # stage 2: each axis at least t, the largest sum
    c2 = np.zeros(nv)
    c2[:3] = -1.0
    r2 = linprog(c2, A_eq=A_eq, b_eq=b_eq, bounds=[(t, 1.0)] * 3 + ubox, method="highs")
    if r2.status != 0:
        return np.full(3, max(t, 0.0))
    return np.clip(r2.x[:3], 0.0, 1.0)


def reduced_wrench_box(params: FossenParams, yaw_fraction: float, status: ThrusterStatus | None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``controllers.allocation.wrench_box`` scaled per axis by ``reduced_box_scale``: the
    box FL-MPC and PI keep their wrench demand in under a thruster report (the full box
    when ``status`` is None or all work)."""
    from controllers.allocation import wrench_box

    lo, hi = wrench_box(params, yaw_fraction)
    k = reduced_box_scale(params, status, hi)
    return k * lo, k * hi
