"""Closed-loop harness shared by the controller tests: reference paths and a simulation loop
on the design model (``controllers.fossen.rk4_step``, thrust held over the control period).

Run as a script to print solve-time statistics of the controllers on a curved route::

    .venv/bin/python tests/_closed_loop.py [nmpc|nmpc_all|flmpc|pi] [steps]
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from controllers.fossen import FossenParams, rk4_step, wrap_angle  # noqa: E402
from controllers.protocol import Observation  # noqa: E402

PARAMS_PATH = ROOT / "models/roboat/params.yaml"
SPEED = 0.5  # m/s, test speed along the paths
RADIUS = 10.0  # m, circle radius


def load_params() -> FossenParams:
    return FossenParams.from_yaml(PARAMS_PATH)


# --- paths: t -> (position (2,), heading from atan2 of the tangent) ----------------------
Path_ = Callable[[float], tuple[np.ndarray, float]]


def straight_line(t: float) -> tuple[np.ndarray, float]:
    """North along x = 0.5 t, y = 0 (heading 0)."""
    return np.array([SPEED * t, 0.0]), math.atan2(0.0, SPEED)


def circle(t: float) -> tuple[np.ndarray, float]:
    """Clockwise (starboard) circle of radius 10 m through the origin, start heading north."""
    w = SPEED / RADIUS
    th = w * t
    pos = np.array([RADIUS * math.sin(th), RADIUS - RADIUS * math.cos(th)])
    vel = np.array([RADIUS * w * math.cos(th), RADIUS * w * math.sin(th)])
    return pos, math.atan2(vel[1], vel[0])


def hold_pose(psi: float) -> Path_:
    """Stay at the origin with heading psi (a heading step when started elsewhere)."""
    def path(t: float) -> tuple[np.ndarray, float]:
        return np.zeros(2), float(psi)
    return path


def reference(path: Path_, t: float, horizon: int, ts: float) -> np.ndarray:
    """eta_d(k+i), i = 0..horizon, as (horizon + 1, 3) with headings wrapped to (-pi, pi]."""
    rows = []
    for i in range(horizon + 1):
        p, psi = path(t + i * ts)
        rows.append([p[0], p[1], wrap_angle(psi)])
    return np.array(rows)


@dataclasses.dataclass
class Run:
    t: np.ndarray  # (K,)
    eta: np.ndarray  # (K, 3) pose at t (before the input of step k)
    eta_d: np.ndarray  # (K, 3) reference row 0 at t
    u: np.ndarray  # (K, 4)
    solve_time: np.ndarray  # (K,) Diagnostics.solve_time_s (wall clock, perf_counter)
    cpu_time: np.ndarray  # (K,) CPU time of the compute call (thread_time; robust to load)
    failed: np.ndarray  # (K,) bool
    psi_unwrapped: np.ndarray  # (K,) continuous heading

    def position_rmse(self, t_from: float) -> float:
        m = self.t >= t_from
        e = self.eta[m, :2] - self.eta_d[m, :2]
        return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))

    def heading_rmse(self, t_from: float) -> float:
        m = self.t >= t_from
        return float(np.sqrt(np.mean(wrap_angle(self.eta[m, 2] - self.eta_d[m, 2]) ** 2)))


def simulate(controller, params: FossenParams, path: Path_, steps: int,
             x0: np.ndarray, substeps: int = 10, pin_row0: bool = False) -> Run:
    """Closed loop: controller every ts, design model integrated with `substeps` RK4 steps.
    ``pin_row0``: row 0 of every reference is the measured position, as the local planner
    gives it (eq. 9); ``Run.eta_d`` keeps the path's pose at t."""
    ts, N = controller.ts, controller.horizon
    x = np.asarray(x0, dtype=float).copy()
    controller.reset()
    T, E, ED, U, ST, CT, FL, PU = [], [], [], [], [], [], [], []
    psi_cont = x[2]
    for k in range(steps):
        t = k * ts
        ref = reference(path, t, N, ts)
        ref_path0 = ref[0].copy()
        if pin_row0:
            ref[0, :2] = x[:2]
        c0 = time.thread_time()
        out = controller.compute(Observation(t=t, eta=x[:3].copy(), nu=x[3:].copy()), ref)
        CT.append(time.thread_time() - c0)
        T.append(t)
        E.append(x[:3].copy())
        ED.append(ref_path0)
        U.append(np.asarray(out.u, dtype=float).copy())
        ST.append(out.diagnostics.solve_time_s)
        FL.append(out.diagnostics.failed)
        PU.append(psi_cont)
        x_new = rk4_step(x, out.u, params, ts, substeps=substeps)
        psi_cont += wrap_angle(x_new[2] - x[2])
        x_new[2] = wrap_angle(x_new[2])
        x = x_new
    return Run(np.array(T), np.array(E), np.array(ED), np.array(U), np.array(ST),
               np.array(CT), np.array(FL), np.array(PU))


def start_on(path: Path_, offset_east: float = 0.0) -> np.ndarray:
    p, psi = path(0.0)
    return np.array([p[0], p[1] + offset_east, psi, 0.0, 0.0, 0.0])


def _bench(which: str, steps: int) -> None:
    params = load_params()
    if which.startswith("nmpc"):
        from controllers.nmpc import NMPC, NMPCSettings
        solvers = ["fatrop", "ipopt", "sqpmethod_qrqp", "sqpmethod_osqp"] \
            if which == "nmpc_all" else ["fatrop"]
        ctrls = [(s, NMPC(params, NMPCSettings(solver=s))) for s in solvers]
    elif which == "flmpc":
        from controllers.flmpc import FLMPC, FLMPCSettings
        ctrls = [("flmpc+alloc", FLMPC(params, FLMPCSettings()))]
    else:
        from controllers.pi import PIController, PISettings
        ctrls = [("pi", PIController(params, PISettings()))]
    for name, c in ctrls:
        run = simulate(c, params, circle, steps, start_on(circle, 1.0))
        st, ct = run.solve_time * 1e3, run.cpu_time * 1e3
        print(f"{name:16s} steps {steps}  wall median {np.median(st):.3f} p99 "
              f"{np.percentile(st, 99):.3f} max {st.max():.3f} ms | cpu median "
              f"{np.median(ct):.3f} p99 {np.percentile(ct, 99):.3f} max {ct.max():.3f} ms | "
              f"failed {int(run.failed.sum())}  rmse(t>30s) {run.position_rmse(30.0):.4f} m")


if __name__ == "__main__":
    _bench(sys.argv[1] if len(sys.argv) > 1 else "nmpc",
           int(sys.argv[2]) if len(sys.argv) > 2 else 400)
